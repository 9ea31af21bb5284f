"""Semi-MDP GAE (tipcue.rl.gae) against a plain-Python reference loop."""

from __future__ import annotations

import math
import random

import pytest
import torch

from tipcue.rl.gae import semi_mdp_gae


def reference_gae(lanes, gamma, lmbda, reward_at_end):
    """Plain Python: one list of decision dicts per lane, walked backwards."""
    out = []
    for seq in lanes:
        adv = [0.0] * len(seq)
        nxt = 0.0
        for k in reversed(range(len(seq))):
            d = seq[k]
            g = gamma ** d["dt"]
            r = g * d["R"] if reward_at_end else d["R"]
            boot = 0.0 if d["term"] else d["nv"]
            delta = r + g * boot - d["v"]
            chain = 0.0 if (d["done"] or d["term"]) else nxt
            adv[k] = delta + lmbda * g * chain
            nxt = adv[k]
        out.append(adv)
    return out


def random_lanes(seed, n_lanes=7, max_len=40):
    rng = random.Random(seed)
    lanes = []
    for lane in range(n_lanes):
        n = rng.randint(0, max_len) if lane else max_len  # lane 0 is the longest, one may be empty
        seq = []
        for k in range(n):
            term = rng.random() < 0.05
            trunc = (not term) and rng.random() < 0.08
            seq.append(
                dict(
                    R=rng.choice([0.0, rng.uniform(0, 2)]),
                    v=rng.uniform(-1, 3),
                    nv=rng.uniform(-1, 3),
                    dt=rng.expovariate(1 / 37.0) + 0.013,  # non-integer seconds
                    term=term,
                    done=term or trunc or k == n - 1,  # batch boundary at the lane end
                )
            )
        lanes.append(seq)
    return lanes


def to_padded(lanes, dtype=torch.float64):
    L, K = len(lanes), max(len(s) for s in lanes)
    t = {k: torch.zeros(L, K, dtype=dtype) for k in ("R", "v", "nv", "dt")}
    b = {k: torch.zeros(L, K, dtype=torch.bool) for k in ("term", "done", "valid")}
    for i, seq in enumerate(lanes):
        for k, d in enumerate(seq):
            for key in ("R", "v", "nv", "dt"):
                t[key][i, k] = d[key]
            b["term"][i, k] = d["term"]
            b["done"][i, k] = d["done"]
            b["valid"][i, k] = True
    # garbage in the padding must not matter
    pad = ~b["valid"]
    t["R"][pad] = 123.0
    t["v"][pad] = -7.0
    t["nv"][pad] = 9.0
    t["dt"][pad] = 5.5
    return t, b


@pytest.mark.parametrize("reward_at_end", [False, True])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_matches_plain_python_loop(seed, reward_at_end):
    gamma, lmbda = 0.995, 0.9
    lanes = random_lanes(seed)
    t, b = to_padded(lanes)
    adv, target = semi_mdp_gae(
        t["R"], t["v"], t["nv"], t["dt"], b["term"], b["done"],
        gamma=gamma, lmbda=lmbda, reward_at_end=reward_at_end, valid=b["valid"],
    )
    ref = reference_gae(lanes, gamma, lmbda, reward_at_end)
    n_checked = 0
    for i, seq in enumerate(lanes):
        for k, d in enumerate(seq):
            assert adv[i, k].item() == pytest.approx(ref[i][k], abs=1e-6, rel=1e-9)
            assert target[i, k].item() == pytest.approx(ref[i][k] + d["v"], abs=1e-6, rel=1e-9)
            n_checked += 1
    assert n_checked > 100
    assert (adv[~b["valid"]] == 0).all()
    # the sample really contains terminations, truncations and padding
    assert b["term"][b["valid"]].any() and (b["done"] & ~b["term"] & b["valid"]).any()
    assert (~b["valid"]).any()


def test_padding_does_not_leak_between_lanes():
    lanes = random_lanes(5)
    t, b = to_padded(lanes)
    kw = dict(gamma=0.99, lmbda=0.95)
    adv, _ = semi_mdp_gae(t["R"], t["v"], t["nv"], t["dt"], b["term"], b["done"], valid=b["valid"], **kw)
    for i, seq in enumerate(lanes):
        if not seq:
            continue
        n = len(seq)
        a1, _ = semi_mdp_gae(
            t["R"][i, :n], t["v"][i, :n], t["nv"][i, :n], t["dt"][i, :n], b["term"][i, :n],
            b["done"][i, :n], **kw,
        )
        torch.testing.assert_close(adv[i, :n], a1, rtol=0, atol=1e-12)


def test_hand_computed_two_decisions():
    # decision 0: 2.5 s, R=1; decision 1: 0.5 s, R=2, truncated (bootstrap from V=4)
    g = 0.9
    R = torch.tensor([1.0, 2.0], dtype=torch.float64)
    V = torch.tensor([3.0, 1.0], dtype=torch.float64)
    NV = torch.tensor([1.0, 4.0], dtype=torch.float64)
    dt = torch.tensor([2.5, 0.5], dtype=torch.float64)
    term = torch.tensor([False, False])
    done = torch.tensor([False, True])
    adv, _ = semi_mdp_gae(R, V, NV, dt, term, done, gamma=g, lmbda=0.5, reward_at_end=False)
    d1 = 2.0 + g**0.5 * 4.0 - 1.0
    d0 = 1.0 + g**2.5 * 1.0 - 3.0
    assert adv[1].item() == pytest.approx(d1, abs=1e-12)
    assert adv[0].item() == pytest.approx(d0 + 0.5 * g**2.5 * d1, abs=1e-12)
    # reward at the end (the default, the paper's eq. 7): R discounted by its delay too
    adv_e, _ = semi_mdp_gae(R, V, NV, dt, term, done, gamma=g, lmbda=0.5)
    e1 = g**0.5 * 2.0 + g**0.5 * 4.0 - 1.0
    assert adv_e[1].item() == pytest.approx(e1, abs=1e-12)
    # termination: no bootstrap
    adv_t, _ = semi_mdp_gae(R, V, NV, dt, torch.tensor([False, True]), done, gamma=g, lmbda=0.5,
                            reward_at_end=False)
    assert adv_t[1].item() == pytest.approx(2.0 - 1.0, abs=1e-12)


def test_negative_control_ignoring_dt_changes_the_result():
    gamma, lmbda = 0.995, 0.95
    lanes = random_lanes(3)
    t, b = to_padded(lanes)
    args = (t["R"], t["v"], t["nv"])
    kw = dict(gamma=gamma, lmbda=lmbda, valid=b["valid"], reward_at_end=False)
    adv, _ = semi_mdp_gae(*args, t["dt"], b["term"], b["done"], **kw)
    ones = torch.ones_like(t["dt"])
    adv_step, _ = semi_mdp_gae(*args, ones, b["term"], b["done"], **kw)
    assert (adv - adv_step).abs().max().item() > 0.1
    # and the reference agrees that it should differ
    flat = [dict(d, dt=1.0) for seq in lanes for d in seq]
    assert flat  # non-trivial
    ref_step = reference_gae([[dict(d, dt=1.0) for d in seq] for seq in lanes], gamma, lmbda, False)
    assert adv_step[0, 0].item() == pytest.approx(ref_step[0][0], abs=1e-6)


def test_float32_values_and_reward_at_end_differs():
    lanes = random_lanes(4)
    t, b = to_padded(lanes)
    v32, nv32 = t["v"].float(), t["nv"].float()
    a0, tg0 = semi_mdp_gae(t["R"], v32, nv32, t["dt"], b["term"], b["done"], gamma=0.995, lmbda=1.0, valid=b["valid"],
                           reward_at_end=False)
    a1, _ = semi_mdp_gae(t["R"], v32, nv32, t["dt"], b["term"], b["done"], gamma=0.995, lmbda=1.0, valid=b["valid"])
    assert a0.dtype == torch.float32 and tg0.dtype == torch.float32
    assert (a0 - a1).abs().max().item() > 1e-3
    ref = reference_gae([[dict(d, v=float(torch.tensor(d["v"]).float()), nv=float(torch.tensor(d["nv"]).float())) for d in s] for s in lanes], 0.995, 1.0, False)
    assert a0[0, 0].item() == pytest.approx(ref[0][0], abs=1e-4)
    assert math.isfinite(a0.sum().item())
