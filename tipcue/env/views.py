"""Views of the parallel env for clients that want plain arrays (SuperSuit, vector-env helpers)."""

from __future__ import annotations

import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper

from .parallel import TipCueParallelEnv


class ObservationOnlyParallelEnv(BaseParallelWrapper):
    """The parallel env with each agent's observation as the flat ``Box`` of 12 + 7N floats (no
    ``Dict``); the action mask moves to ``infos[agent]["action_mask"]``. Everything else (agents,
    rewards, the async contract: ``infos[agent]["needs_action"]``, busy agents' actions ignored) is
    the wrapped env's. For SuperSuit's ``pettingzoo_env_to_vec_env_v1`` and similar helpers, which
    need array observations.

        env = ObservationOnlyParallelEnv(tipcue.parallel_env(n_satellites=6))
    """

    def __init__(self, env: TipCueParallelEnv):
        if not isinstance(env, TipCueParallelEnv):
            raise ValueError(f"env must be a tipcue parallel env, got {type(env).__name__}")
        super().__init__(env)
        agent = env.possible_agents[0]
        self._box = env.observation_space(agent)["observation"]

    def observation_space(self, agent):
        self.env.observation_space(agent)  # checks the name
        return self._box

    def reset(self, seed=None, options=None):
        obs, infos = self.env.reset(seed=seed, options=options)
        return self._split(obs, infos)

    def step(self, actions):
        obs, rew, term, trunc, infos = self.env.step(actions)
        obs, infos = self._split(obs, infos)
        return obs, rew, term, trunc, infos

    def metrics(self) -> dict:
        return self.env.metrics()

    @staticmethod
    def _split(obs: dict, infos: dict):
        flat = {a: o["observation"] for a, o in obs.items()}
        out_infos = {a: {**infos[a], "action_mask": np.asarray(o["action_mask"])} for a, o in obs.items()}
        return flat, out_infos
