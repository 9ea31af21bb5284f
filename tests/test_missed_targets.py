"""bench/missed_targets.py: the scan overlap against a plain loop, and the outcomes partition the targets."""

from __future__ import annotations

import numpy as np

import tipcue

from scripts import load_script


def _module():
    return load_script("bench/missed_targets.py")


def test_scan_overlap_against_a_plain_loop():
    scans = np.array([(0.0, 100.0, 0), (150.0, 300.0, 0), (50.0, 80.0, 1)],
                     dtype=[("t_start_s", "f8"), ("t_end_s", "f8"), ("sat", "i4")])
    sat, t0, t1 = np.array([0, 0, 1, 1]), np.array([90.0, 120.0, 0.0, 90.0]), np.array([200.0, 140.0, 60.0, 95.0])
    got = _module().scan_overlap_s(scans, sat, t0, t1)
    expect = [sum(max(0.0, min(e, b) - max(s, a)) for s, e, q in scans.tolist() if q == k)
              for k, a, b in zip(sat, t0, t1)]
    np.testing.assert_allclose(got, expect)  # [10 + 50, 0, 10, 0]


def test_outcomes_partition_the_imageable_targets():
    from tipcue.env.loop import play_episode
    from tipcue.policies import make_policy

    env = tipcue.parallel_env(tipcue.EnvConfig(constellation="string", n_satellites=3, target_rate_per_hour=800.0,
                                               episode_orbits=0.5))
    play_episode(env, make_policy("greedy", 32), seed=3)
    r = _module().missed_causes(env.sim)
    assert r["imaged"] + r["never_known"] + r["known_missed"] == r["targets_with_opportunity"] > 0
    assert r["known_missed_no_window_after_reveal"] + r["known_missed_with_windows"] == r["known_missed"]
    assert r["imaged"] == int(env.sim.target_outcomes().imaged[env.sim.target_outcomes().has_opportunity].sum())
    assert 0.0 <= r["scan_fraction"] <= 1.0
