"""The policy nets' numpy copy (tipcue.rl.models.NumpyPolicyLogits), which the shipped policies and
deterministic checkpoints act with, against the torch forward it copies."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import tipcue
from tipcue.env.observation import ObsLayout
from tipcue.policies import make_policy
from tipcue.rl.models import NumpyPolicyLogits, PolicyNet, SlotPolicyNet, masked_dist


def _scrambled(net: torch.nn.Module, seed: int) -> torch.nn.Module:
    """``net`` with random O(1) weights (the init's near-uniform heads would make every logit tiny)."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in net.parameters():
            p.copy_(torch.randn(p.shape, generator=g) * 0.5)
    return net.eval()


def _observations(layout: ObsLayout, rows: int, seed: int) -> np.ndarray:
    """Random observations whose slots are real, padded (all zeros) or, in the last row, all padded."""
    rng = np.random.default_rng(seed)
    obs = rng.normal(size=(rows, layout.size)).astype(np.float32)
    cols = layout.slot_columns  # [N, F]
    close = layout.window_close.start
    for r in range(rows):
        n_real = rng.integers(0, layout.n_targets + 1) if r < rows - 1 else 0
        for n in range(layout.n_targets):
            if n < n_real:
                obs[r, close + n] = abs(obs[r, close + n]) + 0.1  # a real slot: its window closes later
            else:
                obs[r, cols[n]] = 0.0
    return obs


@pytest.mark.parametrize("variant", ["paper", "plus"])
def test_slot_net_logits_and_modes_match_torch(variant):
    layout = ObsLayout(8, variant)
    net = _scrambled(SlotPolicyNet(layout.size, 9, (16, 12)), seed=1)
    obs = _observations(layout, 40, seed=2)
    with torch.no_grad():
        expect = net(torch.from_numpy(obs)).numpy()
    got = NumpyPolicyLogits(net)(obs)
    np.testing.assert_allclose(got, expect, rtol=1e-5, atol=1e-5)
    mask = np.random.default_rng(3).random((40, 9)) < 0.6
    mask[:, -1] = True  # scan is always legal
    with torch.no_grad():
        mode = masked_dist(torch.from_numpy(expect), torch.from_numpy(mask)).mode.numpy()
    np.testing.assert_array_equal(NumpyPolicyLogits(net).mode(obs, mask), mode)


@pytest.mark.parametrize("activation", ["tanh", "relu", "elu", "silu"])
def test_mlp_logits_match_torch(activation):
    net = _scrambled(PolicyNet(23, 6, (32, 16), activation), seed=4)
    obs = np.random.default_rng(5).normal(size=(50, 23)).astype(np.float32) * 2
    with torch.no_grad():
        expect = net(torch.from_numpy(obs)).numpy()
    np.testing.assert_allclose(NumpyPolicyLogits(net)(obs), expect, rtol=1e-5, atol=1e-5)


def test_a_shipped_policy_picks_the_torch_nets_action_at_every_decision_of_an_episode():
    """On a real episode: at each decision the numpy copy's action is the torch masked categorical's
    mode (so the shipped cards' episodes, played with torch, are the same episodes)."""
    policy = make_policy("general", 32)
    env = tipcue.parallel_env(tipcue.EnvConfig(constellation="string", n_satellites=6, target_rate_per_hour=1000.0,
                                               episode_orbits=0.6))
    obs, infos = env.reset(seed=11)
    decisions = 0
    while env.agents:
        deciding = [a for a in env.agents if infos[a]["needs_action"]]
        actions = {}
        if deciding:
            o = np.stack([obs[a]["observation"] for a in deciding])
            m = np.stack([obs[a]["action_mask"] for a in deciding]).astype(bool)
            with torch.no_grad():
                expect = masked_dist(policy.net(torch.from_numpy(o)), torch.from_numpy(m)).mode.numpy()
            got = policy(o, {"action_mask": m})
            np.testing.assert_array_equal(got, expect)
            actions = dict(zip(deciding, got.tolist()))
            decisions += len(deciding)
        obs, _, _, _, infos = env.step(actions)
    env.close()
    assert decisions > 100


def test_an_unknown_module_is_refused():
    with pytest.raises(TypeError, match="PolicyNet or SlotPolicyNet"):
        NumpyPolicyLogits(torch.nn.Linear(3, 2))
    net = PolicyNet(4, 2, (3,))
    net.net[1] = torch.nn.Softplus()
    with pytest.raises(TypeError, match="no step for Softplus"):
        NumpyPolicyLogits(net)


def test_the_argmax_actor_gives_the_same_actions_on_either_side_of_its_threshold():
    from tipcue.rl.models import ArgmaxActor

    layout = ObsLayout(8)
    net = _scrambled(SlotPolicyNet(layout.size, 9, (16, 12)), seed=7)
    actor = ArgmaxActor(net)
    obs = _observations(layout, 3 * actor.NUMPY_MAX_ROWS, seed=8)
    mask = np.random.default_rng(9).random((obs.shape[0], 9)) < 0.5
    mask[:, -1] = True
    together = actor(obs, mask)  # one torch pass (more rows than the numpy copy takes)
    alone = np.concatenate([actor(obs[i : i + 1], mask[i : i + 1]) for i in range(obs.shape[0])])  # numpy
    np.testing.assert_array_equal(together, alone)
    np.testing.assert_array_equal(together, NumpyPolicyLogits(net).mode(obs, mask))
