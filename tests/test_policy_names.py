"""Every policy offered by name plays a short fixed-seed episode through the plain PettingZoo loop.

The loop here is written in the test (not ``tipcue.env.loop.play_episode``): it reads each deciding
satellite's ``action_mask`` from the env's own observation and checks the policy's choice against it,
so a policy whose mask is bypassed (a trained net whose masking was lost, say) fails here even though
the env accepts a masked action (it ends after 1 s, unpaid). Each trained policy must also earn more
than uniformly random legal actions on the same episode.
"""

from __future__ import annotations

import numpy as np
import pytest

import tipcue
from tipcue.policies import available_policies, config_for, make_policy
from tipcue.policies.registry import shipped_policies

# A short, dense Ring-6 episode: enough decisions (dozens to hundreds) that a policy picking masked slots,
# or one no better than chance, shows.
EPISODE = dict(constellation="ring", n_satellites=6, target_rate_per_hour=1000.0, episode_orbits=0.4)
SEED = 20261222


def _play(name: str) -> tuple[float, int, list[str]]:
    """(total reward, decisions, violations) of ``name`` on the fixed episode."""
    config = config_for(name, tipcue.EnvConfig(**EPISODE))
    env = tipcue.parallel_env(config)
    policy = make_policy(name, config.n_obs_targets, seed=0)
    obs, infos = env.reset(seed=SEED)
    total = 0.0
    decisions = 0
    violations: list[str] = []
    while env.agents:
        deciding = [a for a in env.agents if infos[a]["needs_action"]]
        actions = {}
        if deciding:
            o = np.stack([obs[a]["observation"] for a in deciding])
            m = np.stack([obs[a]["action_mask"] for a in deciding]).astype(bool)
            chosen = np.asarray(policy(o, {"action_mask": m}))
            assert chosen.shape == (len(deciding),), f"{name}: {chosen.shape} actions for {len(deciding)} deciders"
            for a, row, action in zip(deciding, m, chosen):
                if not (0 <= int(action) < row.size and row[int(action)]):
                    violations.append(f"{a} at t={infos[a]['t']:.0f} s chose {int(action)}, legal {np.flatnonzero(row).tolist()}")
                actions[a] = int(action)
            decisions += len(deciding)
        obs, rewards, terms, truncs, infos = env.step(actions)
        total += float(sum(rewards.values()))
    env.close()
    return total, decisions, violations


@pytest.fixture(scope="module")
def random_reward() -> float:
    reward, decisions, violations = _play("random")
    assert decisions > 30 and not violations
    return reward


@pytest.mark.slow
@pytest.mark.parametrize("name", available_policies())
def test_every_named_policy_keeps_to_the_mask(name, random_reward):
    reward, decisions, violations = _play(name)
    assert decisions > 0
    assert not violations, f"{name} chose masked actions: {violations[:5]} ({len(violations)} in all)"
    if name in shipped_policies():
        assert reward > random_reward, f"trained policy {name} earned {reward:.2f}, random {random_reward:.2f}"


def test_the_named_list_includes_every_shipped_policy():
    shipped = shipped_policies()
    assert {"ring6", "ring12", "string3", "string6", "general"} <= set(shipped)
    assert set(shipped) <= set(available_policies())
