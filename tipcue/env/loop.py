"""The one episode loop: a policy plays an env that follows tipcue's asynchronous contract.

The contract (the PettingZoo parallel API plus two info keys): every step's ``infos[agent]`` holds
``needs_action`` (the agent must be given an action this step) and ``t`` (the simulation time [s]);
observations are dicts with ``"observation"`` and ``"action_mask"``. Busy agents get no action.

The policy protocol, the only one (every policy of :mod:`tipcue.policies`, trained ones included)::

    policy(observation [M, D], {"action_mask": [M, A]}) -> actions [M] (ints)

called once per step with the M agents that decide at that step, batched (a network does one
forward pass). The rollout command, the benchmark runner, the render commands, the RL evaluation
and the demo all play their episodes through :func:`play_episode`.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable

import numpy as np

#: ``policy(observation [M, D], {"action_mask": [M, A]}) -> actions [M]``.
Policy = Callable[[np.ndarray, dict], np.ndarray]


@dataclasses.dataclass(frozen=True)
class EpisodePlay:
    """What one :func:`play_episode` call did (the env holds the episode's own metrics)."""

    steps: int  # env.step calls
    decisions: int  # agent decisions (actions given)
    reward: float  # the sum of every agent's rewards
    t_s: float  # simulation time at the end [s]
    n_agents: int
    terminated: bool  # some agent terminated (tipcue's episodes end by truncation)
    finished: bool  # the episode ended (False when stopped by ``stop_at_t_s``)
    reset_wall_s: float
    wall_s: float  # reset included


def decide(policy: Policy, obs: dict, infos: dict, agents) -> dict:
    """The actions of those of ``agents`` that need one, from one batched ``policy`` call."""
    need = [a for a in agents if infos[a]["needs_action"]]
    if not need:
        return {}
    acts = np.asarray(policy(np.stack([obs[a]["observation"] for a in need]),
                             {"action_mask": np.stack([obs[a]["action_mask"] for a in need])}))
    _check_batch(acts, len(need))
    return {a: int(x) for a, x in zip(need, acts)}


def _check_batch(acts: np.ndarray, n_deciding: int) -> None:
    if acts.shape != (n_deciding,):
        raise ValueError(f"the policy must return one action per deciding agent: shape ({n_deciding},), got {acts.shape}")


def play_episode(env, policy: Policy, seed: int | None = None, *, stop_at_t_s: float | None = None,
                 on_step: Callable[[dict], None] | None = None) -> EpisodePlay:
    """Reset ``env`` with ``seed`` and play ``policy`` until the episode ends (or, with ``stop_at_t_s``,
    until the simulation time reaches it); ``on_step(infos)`` after every step.

    tipcue's own env (without ``on_step``) is played through its array step (``reset_arrays`` /
    ``step_arrays``: the policy gets the same batches, the env the same actions), any other through
    the PettingZoo dicts."""
    from .parallel import has_array_step

    driver = _ArraySteps(env, policy) if on_step is None and has_array_step(env) else _DictSteps(env, policy, on_step)
    t0 = time.perf_counter()
    driver.reset(seed)
    reset_wall_s = time.perf_counter() - t0
    steps = decisions = 0
    reward = t_s = 0.0
    terminated = finished = False
    while env.agents:
        if stop_at_t_s is not None and t_s >= stop_at_t_s:
            break
        n_decided, step_reward, t_s, ended, terminated = driver.step()
        decisions += n_decided
        steps += 1
        reward += step_reward
        if ended:
            finished = True
            break
    else:
        finished = True
    return EpisodePlay(steps=steps, decisions=decisions, reward=reward, t_s=t_s, n_agents=len(env.possible_agents),
                       terminated=terminated, finished=finished, reset_wall_s=reset_wall_s,
                       wall_s=time.perf_counter() - t0)


class _DictSteps:
    """:func:`play_episode`'s steps through the PettingZoo dicts."""

    def __init__(self, env, policy: Policy, on_step):
        self.env, self.policy, self.on_step = env, policy, on_step
        self.agents = list(env.possible_agents)

    def reset(self, seed) -> None:
        self.obs, self.infos = self.env.reset(seed=seed)

    def step(self) -> tuple[int, float, float, bool, bool]:
        """``(decisions, reward, t_s, ended, terminated)`` of one step."""
        actions = decide(self.policy, self.obs, self.infos, self.agents)
        self.obs, rew, term, trunc, infos = self.env.step(actions)
        self.infos = infos
        t_s = max(float(infos[a]["t"]) for a in infos)
        if self.on_step is not None:
            self.on_step(infos)
        terminated = any(term.values())
        return len(actions), float(sum(rew.values())), t_s, terminated or any(trunc.values()), terminated


class _ArraySteps:
    """:func:`play_episode`'s steps through ``reset_arrays`` / ``step_arrays`` (tipcue's env)."""

    def __init__(self, env, policy: Policy):
        self.env, self.policy = env, policy
        self.actions = np.zeros(len(env.possible_agents), dtype=np.int64)

    def reset(self, seed) -> None:
        self.out = self.env.reset_arrays(seed=seed)

    def step(self) -> tuple[int, float, float, bool, bool]:
        out = self.out
        need = out.needs_action.nonzero()[0]
        if need.size:
            acts = np.asarray(self.policy(out.observation[need], {"action_mask": out.action_mask[need]}))
            _check_batch(acts, need.size)
            self.actions[need] = acts
        out = self.out = self.env.step_arrays(self.actions)
        return int(need.size), float(sum(out.reward.tolist())), out.t_s, bool(out.truncated), False
