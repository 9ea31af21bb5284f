"""A single-agent Gymnasium view: one learning satellite, its peers driven by a given policy."""

from __future__ import annotations

import numbers

import gymnasium
import numpy as np
from gymnasium import spaces

from .config import EnvConfig
from .loop import decide
from .parallel import TipCueParallelEnv, agent_name


class TipCueGymEnv(gymnasium.Env):
    """Satellite ``learner`` is the agent; the others act by ``peer_policy(obs [M, D], info) -> [M]``
    (see :mod:`tipcue.policies`). ``step`` returns when the learner must decide again (or at the
    end of the episode); its reward sums what the learner received meanwhile, ``info["dt"]`` is the
    simulated time the action took and ``info["action_mask"]`` (also ``action_masks()``) the mask of
    the new observation; the last step's info also holds ``episode_metrics`` (as :meth:`metrics`).
    Observations are the flat 12 + 7N floats of the parallel env, in its bounded Box.

    Through Gymnasium wrappers (``gymnasium.make`` adds some), reach the mask with
    ``env.get_wrapper_attr("action_masks")()`` or ``env.unwrapped.action_masks()``.
    """

    metadata = {k: TipCueParallelEnv.metadata[k] for k in ("render_modes", "render_fps")}

    def __init__(self, config: EnvConfig | None = None, *, learner: int = 0, peer_policy=None, **overrides):
        self.parallel = TipCueParallelEnv(config, **overrides)
        n = len(self.parallel.possible_agents)
        if isinstance(learner, bool) or not isinstance(learner, numbers.Integral) or not 0 <= learner < n:
            raise ValueError(f"learner must be a satellite index in [0, {n - 1}], got {learner!r}")
        if n > 1 and peer_policy is None:
            raise ValueError("peer_policy is required when there is more than one satellite (see tipcue.policies)")
        if peer_policy is not None and not callable(peer_policy):
            raise ValueError(f"peer_policy must be callable as policy(obs, info) -> actions, got {peer_policy!r}")
        self.learner = int(learner)
        self.render_mode = self.parallel.render_mode
        self.metadata = {**self.metadata, "render_modes": self.parallel.metadata["render_modes"]}  # drawable here
        self.parallel.render_options.setdefault("sat", self.learner)  # frames centred on the learner
        self.peer_policy = peer_policy
        self._agent = agent_name(self.learner)
        cfg = self.parallel.config
        self.observation_space = self.parallel.observation_space(self._agent)["observation"]
        self.action_space = spaces.Discrete(cfg.n_obs_targets + 1)
        self._mask = None
        self._obs = None
        self._infos = None

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        # Every satellite decides at t = 0; the peers' first actions go with the learner's.
        self._obs, self._infos = self.parallel.reset(seed=seed, options=options)
        return self._learner_view()

    def step(self, action):
        if self._obs is None:
            raise RuntimeError("call reset() first")
        actions = {self._agent: action}
        actions.update(self._peer_actions())
        obs, rew, term, trunc, infos = self.parallel.step(actions)
        self._obs, self._infos = obs, infos
        reward = rew[self._agent]
        done = trunc[self._agent]
        if not done:
            more, done = self._advance_peers()
            reward += more
        obs_l, info_l = self._learner_view()
        if done:
            info_l["episode_metrics"] = self.parallel.metrics().as_dict()
        return obs_l, reward, False, done, info_l

    def render(self):
        """The parallel env's frame (``"rgb_array"``), frames at a steady simulated rate since the
        last call (``"rgb_array_list"``) or its window (``"human"``), centred on the learner by default."""
        return self.parallel.render()

    def close(self):
        self.parallel.close()

    def metrics(self):
        """The episode's metrics so far (the whole constellation's; see ``TipCueParallelEnv.metrics``)."""
        return self.parallel.metrics()

    def action_masks(self) -> np.ndarray:
        """Boolean mask of the learner's legal-and-useful actions (maskable-PPO convention)."""
        return self._mask.astype(bool)

    # ------------------------------------------------------------------ helpers
    def _peer_actions(self) -> dict:
        peers = [a for a in self.parallel.possible_agents if a != self._agent]
        return decide(self.peer_policy, self._obs, self._infos, peers)

    def _advance_peers(self):
        """Step with peers' actions until the learner must decide; returns (learner reward, done)."""
        reward = 0.0
        while not self._infos[self._agent]["needs_action"]:
            obs, rew, term, trunc, infos = self.parallel.step(self._peer_actions())
            self._obs, self._infos = obs, infos
            reward += rew[self._agent]
            if trunc[self._agent]:
                return reward, True
        return reward, False

    def _learner_view(self):
        o = self._obs[self._agent]
        self._mask = o["action_mask"]
        info = dict(self._infos[self._agent])
        info["action_mask"] = self._mask
        return o["observation"], info
