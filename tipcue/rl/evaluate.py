"""Run policies on any env following the contract with a plain PettingZoo loop.

``act_fn(observation [n, D], action_mask [n, A]) -> actions [n]`` is called once per step with
the agents that must decide (batched), so a network policy does one forward pass per step.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ["run_episodes", "random_act_fn", "model_act_fn"]

ActFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


def random_act_fn(seed: int | None = None) -> ActFn:
    """Uniformly random legal actions."""
    rng = np.random.default_rng(seed)

    def act(observation: np.ndarray, action_mask: np.ndarray) -> np.ndarray:
        m = np.asarray(action_mask).astype(bool)
        u = rng.random(m.shape)
        return np.where(m, u, -1.0).argmax(axis=1)

    return act


def model_act_fn(model, deterministic: bool = True) -> ActFn:
    """Actions of an :class:`~tipcue.rl.models.ActorCritic` (argmax by default)."""
    import torch

    def act(observation: np.ndarray, action_mask: np.ndarray) -> np.ndarray:
        obs = torch.as_tensor(np.asarray(observation, np.float32))
        mask = torch.as_tensor(np.asarray(action_mask)).bool()
        return model.act(obs, mask, deterministic).numpy()

    return act


def run_episodes(env, act_fn: ActFn, n_episodes: int, seed: int | None = None) -> list[dict]:
    """Play ``n_episodes`` (seeded ``seed, seed + 1, ...``) and return per-episode summaries:
    ``reward`` (sum over agents), ``decisions``, ``sim_time`` (s), ``agent_seconds``,
    ``reward_rate`` (reward per agent-second), ``terminated``."""
    out = []
    for ep in range(n_episodes):
        obs, infos = env.reset(seed=None if seed is None else seed + ep)
        agents = list(env.possible_agents)
        total, decisions, t = 0.0, 0, 0.0
        terminated = False
        while True:
            deciding = [a for a in agents if infos[a]["needs_action"]]
            actions = {}
            if deciding:
                o = np.stack([obs[a]["observation"] for a in deciding])
                m = np.stack([obs[a]["action_mask"] for a in deciding])
                acts = act_fn(o, m)
                actions = {a: int(x) for a, x in zip(deciding, acts)}
                decisions += len(deciding)
            obs, rew, term, trunc, infos = env.step(actions)
            total += float(sum(rew.values()))
            t = max(float(infos[a]["t"]) for a in agents)
            if any(term.values()) or any(trunc.values()):
                terminated = any(term.values())
                break
        out.append(
            dict(
                reward=total,
                decisions=decisions,
                sim_time=t,
                agent_seconds=t * len(agents),
                reward_rate=total / max(t * len(agents), 1e-12),
                terminated=terminated,
            )
        )
    return out
