"""Run policies on any env following the contract (:func:`tipcue.env.loop.play_episode`).

The policies here follow the one protocol, ``policy(observation [n, D], {"action_mask": [n, A]})
-> actions [n]``, called once per step with the agents that must decide (batched), so a network
policy does one forward pass per step.
"""

from __future__ import annotations

import numpy as np

from ..env.loop import Policy, play_episode

__all__ = ["run_episodes", "random_act_fn", "model_act_fn"]


def random_act_fn(seed: int | None = None) -> Policy:
    """Uniformly random legal actions."""
    rng = np.random.default_rng(seed)

    def act(observation: np.ndarray, info: dict) -> np.ndarray:
        m = np.asarray(info["action_mask"]).astype(bool)
        u = rng.random(m.shape)
        return np.where(m, u, -1.0).argmax(axis=1)

    return act


def model_act_fn(model, deterministic: bool = True) -> Policy:
    """Actions of an :class:`~tipcue.rl.models.ActorCritic` (argmax by default)."""
    import torch

    def act(observation: np.ndarray, info: dict) -> np.ndarray:
        obs = torch.as_tensor(np.asarray(observation, np.float32))
        mask = torch.as_tensor(np.asarray(info["action_mask"])).bool()
        return model.act(obs, mask, deterministic).numpy()

    return act


def run_episodes(env, policy: Policy, n_episodes: int, seed: int | None = None) -> list[dict]:
    """Play ``n_episodes`` (seeded ``seed, seed + 1, ...``) and return per-episode summaries:
    ``reward`` (sum over agents), ``decisions``, ``sim_time`` (s), ``agent_seconds``,
    ``reward_rate`` (reward per agent-second), ``terminated``."""
    out = []
    for ep in range(n_episodes):
        p = play_episode(env, policy, None if seed is None else seed + ep)
        agent_s = p.t_s * p.n_agents
        out.append(dict(reward=p.reward, decisions=p.decisions, sim_time=p.t_s, agent_seconds=agent_s,
                        reward_rate=p.reward / max(agent_s, 1e-12), terminated=p.terminated))
    return out
