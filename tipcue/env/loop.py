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
    until the simulation time reaches it); ``on_step(infos)`` after every step."""
    from .parallel import has_array_step

    if on_step is None and has_array_step(env):
        return _play_arrays(env, policy, seed, stop_at_t_s)
    t0 = time.perf_counter()
    obs, infos = env.reset(seed=seed)
    reset_wall_s = time.perf_counter() - t0
    agents = list(env.possible_agents)
    steps = decisions = 0
    reward = t_s = 0.0
    terminated = finished = False
    while env.agents:
        if stop_at_t_s is not None and t_s >= stop_at_t_s:
            break
        actions = decide(policy, obs, infos, agents)
        decisions += len(actions)
        obs, rew, term, trunc, infos = env.step(actions)
        steps += 1
        reward += float(sum(rew.values()))
        t_s = max(float(infos[a]["t"]) for a in infos)
        if on_step is not None:
            on_step(infos)
        if any(term.values()) or any(trunc.values()):
            terminated = any(term.values())
            finished = True
            break
    else:
        finished = True
    return EpisodePlay(steps=steps, decisions=decisions, reward=reward, t_s=t_s, n_agents=len(agents),
                       terminated=terminated, finished=finished, reset_wall_s=reset_wall_s,
                       wall_s=time.perf_counter() - t0)


def _play_arrays(env, policy: Policy, seed, stop_at_t_s) -> EpisodePlay:
    """:func:`play_episode` through ``reset_arrays`` / ``step_arrays``: the policy gets the same
    batches (the deciding agents' rows, agent order), the env the same actions."""
    t0 = time.perf_counter()
    out = env.reset_arrays(seed=seed)
    reset_wall_s = time.perf_counter() - t0
    n_agents = len(env.possible_agents)
    actions = np.zeros(n_agents, dtype=np.int64)
    steps = decisions = 0
    reward = t_s = 0.0
    finished = False
    while env.agents:
        if stop_at_t_s is not None and t_s >= stop_at_t_s:
            break
        need = out.needs_action.nonzero()[0]
        if need.size:
            acts = np.asarray(policy(out.observation[need], {"action_mask": out.action_mask[need]}))
            _check_batch(acts, need.size)
            actions[need] = acts
            decisions += need.size
        out = env.step_arrays(actions)
        steps += 1
        reward += float(sum(out.reward.tolist()))
        t_s = out.t_s
        if out.truncated:
            finished = True
            break
    else:
        finished = True
    return EpisodePlay(steps=steps, decisions=decisions, reward=reward, t_s=t_s, n_agents=n_agents,
                       terminated=False, finished=finished, reset_wall_s=reset_wall_s,
                       wall_s=time.perf_counter() - t0)
