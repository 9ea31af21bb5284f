"""The one event loop (``tipcue.env._instants``, compiled): its buffers' regrowth changes nothing,
it makes the broadcasts itself or leaves them to Python with the same episode, its fused
observations are :meth:`TipCueSimulation.observe`'s, and the same source runs as Python under
``NUMBA_DISABLE_JIT=1`` (the debugging path) with the compiled run's episode.

The recorded episodes of every mode (``tests/test_eventlog_identity.py``) are the reference of
what the loop does; these tests hold the paths through it to one another.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import tipcue
from tipcue.env.events import FAILED_ALREADY_IMAGED
from tipcue.policies import make_policy
from tipcue.rollout import run_episode


def _play(fields: dict, policy: str, seed: int = 11):
    env = tipcue.parallel_env(**fields)
    run_episode(env, make_policy(policy, seed=5), seed=seed)
    sim = env.sim
    state = {
        "known": sim.knowledge.known,
        "imaged": sim.knowledge.imaged,
        "first_image_time_s": sim.ledger.first_image_time_s,
        "image_count": sim.ledger.image_count,
        "first_imager": sim.first_imager,
        "first_reveal_s": sim.first_reveal_s,
        "qpos": sim.attitude.data.qpos.copy(),
    }
    return env.event_log.tables(), state, sim


def _assert_same_episode(a, b, what):
    (tables_a, state_a), (tables_b, state_b) = a[:2], b[:2]
    for table in tables_a:
        assert tables_a[table].shape == tables_b[table].shape, (what, table)
        assert (tables_a[table] == tables_b[table]).all(), (what, table)
    for key in state_a:
        np.testing.assert_array_equal(state_a[key], state_b[key], err_msg=f"{what}: {key}")


@pytest.mark.slow
def test_buffer_regrowth_changes_nothing(monkeypatch):
    """Every buffer the loop writes starts at one row (the log's tables, the news, the upcoming
    lists), so that each regrows many times mid-episode: the episode is the default buffers'."""
    from tipcue.env import events
    from tipcue.mission import comm, upcoming

    fields = dict(constellation="ring", n_satellites=6, comm="free", target_rate_per_hour=1000.0, episode_orbits=3.0)
    reference = _play(fields, "greedy")
    assert reference[2].log.count("images") > 256  # past the log's first 256 rows anyway
    monkeypatch.setattr(upcoming, "_INITIAL_CAPACITY", 1)
    monkeypatch.setattr(events, "_INITIAL_ROWS", 1)
    monkeypatch.setattr(comm, "_INITIAL_NEWS", 1)
    small = _play(fields, "greedy")
    assert small[2].upcoming.kernel_rows().rows.shape[1] > 8
    _assert_same_episode(reference, small, "one-row buffers")


def test_event_log_rows_tables_and_copies():
    import pickle

    from tipcue.env.events import EventLog

    log = EventLog(3)
    for i in range(300):  # past the buffers' first 256 rows
        log.decision(float(i), i % 3, 32, -1)
    log.image(5.0, 1, 17, 0.75, True)
    log.image(5.0, 2, 18, 0.0, False)
    log.failure(6.0, 0, 9, "window_closed")
    log.scan(1.0, 181.0, 2, 90, 4, 3)
    assert log.count("decisions") == 300 and log.decisions[299] == (299.0, 2, 32, -1)
    assert log.images == [(5.0, 1, 17, 0.75, True), (5.0, 2, 18, 0.0, False)]
    assert log.failures == [(6.0, 0, 9, "window_closed")] and log.scans == [(1.0, 181.0, 2, 90, 4, 3, True)]
    assert log.images_at(5.0) == {1: 17, 2: 18} and log.images_at(4.0) == {}
    assert log.tables()["failures"]["reason"].tolist() == ["window_closed"]
    with pytest.raises(ValueError, match="unknown event table 'image'"):
        log.table("image")
    # A copy keeps each table's rows and its fill count in the log's one counts array.
    loaded = pickle.loads(pickle.dumps(log))
    for name in ("decisions", "images", "failures", "scans"):
        assert getattr(loaded, name) == getattr(log, name)
    loaded.decision(400.0, 0, 1, 5)
    assert loaded.counts[0] == 301 and loaded.count("decisions") == 301 and log.count("decisions") == 300


def test_scan_ground_track_is_the_ephemeris_rotated_to_earth_fixed():
    from tipcue.env import _instants
    from tipcue.orbit import eci_to_ecef
    from tipcue.orbit.constants import OMEGA_EARTH_RAD_S

    env = tipcue.parallel_env(constellation="ring", n_satellites=4, target_rate_per_hour=100.0, episode_orbits=1.0)
    env.reset(seed=3)
    sim = env.sim
    eph = sim.ephemeris
    t = np.sort(np.random.default_rng(1).uniform(0.0, eph.duration_s, 500))
    for s in range(4):
        r_eci, _ = eph.states_at(t, np.full(t.size, s))
        want = eci_to_ecef(r_eci.T, sim.theta0_rad + OMEGA_EARTH_RAD_S * t)
        got = np.empty((t.size, 3))
        _instants.scan_ground_track(eph.grid, eph.step_s, t, s, sim.theta0_rad, got)
        np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-6)  # metres; bit for bit where libm is numpy's


def test_broadcasts_in_the_loop_or_in_python_give_the_same_episode(monkeypatch):
    """The loop makes a broadcast itself, after the instant's scan completions; where the upcoming
    lists might lack room for the news or a scan's reveal (an initial capacity of 1 makes that
    frequent), Python grows them and calls the same compiled broadcast and scan completion. Either
    way, the same episode, with every broadcast made once and the give-ups of a string's colliding
    choices."""
    from tipcue.env.core import TipCueSimulation
    from tipcue.mission import upcoming

    in_python = []
    original = TipCueSimulation._broadcast
    monkeypatch.setattr(TipCueSimulation, "_broadcast", lambda self, t: (in_python.append(t), original(self, t)))
    fields = dict(constellation="string", n_satellites=6, comm="free", target_rate_per_hour=1000.0, episode_orbits=2.0)
    runs, in_python_by_capacity = {}, {}
    for capacity in (upcoming._INITIAL_CAPACITY, 1):
        monkeypatch.setattr(upcoming, "_INITIAL_CAPACITY", capacity)
        in_python.clear()
        runs[capacity] = _play(fields, "greedy-priority")
        sim = runs[capacity][2]
        assert sim.knowledge.broadcasts == sim.k_final // sim._k_comm
        in_python_by_capacity[capacity] = len(in_python)
    _assert_same_episode(runs[64], runs[1], "capacity 1")
    assert (runs[64][0]["failures"]["reason"] == FAILED_ALREADY_IMAGED).sum() > 20  # give-ups happened
    # most in the loop; more in Python where room lacks
    n = runs[64][2].knowledge.broadcasts
    assert in_python_by_capacity[64] < n / 2
    assert in_python_by_capacity[1] > in_python_by_capacity[64]


def test_the_loops_fused_observations_are_observes(monkeypatch):
    """Every step's observations, masks, rewards and clocks, the loop observing the deciding
    satellites itself or TipCueSimulation.observe after it."""
    from tipcue.env.core import TipCueSimulation

    fields = dict(constellation="ring", n_satellites=6, target_rate_per_hour=900.0, episode_orbits=1.0)

    def steps():
        env = tipcue.parallel_env(**fields)
        pol = make_policy("greedy", seed=2)
        out = env.reset_arrays(seed=8)
        actions = np.zeros(6, dtype=np.int64)
        seen = []
        while not out.truncated:
            need = out.needs_action.nonzero()[0]
            actions[need] = pol(out.observation[need], {"action_mask": out.action_mask[need]})
            out = env.step_arrays(actions)
            seen.append(out)
        return seen

    fused = steps()
    monkeypatch.setattr(TipCueSimulation, "run_and_observe", lambda self, obs, mask: (self.run(), False))
    separate = steps()
    assert len(fused) == len(separate) > 100
    for a, b in zip(fused, separate):
        for field in ("observation", "action_mask", "reward", "needs_action", "dt_s"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
        assert a.t_s == b.t_s


_INTERPRETED_EPISODE = """
import json, sys
import numpy as np
import tipcue
from tipcue.policies import make_policy
from tipcue.rollout import run_episode
env = tipcue.parallel_env(constellation="ring", n_satellites=3, comm="free", target_rate_per_hour=5000.0,
                          episode_orbits=0.4)
run_episode(env, make_policy("greedy", seed=1), seed=4)
sim = env.sim
tables = {k: [list(map(str, row.tolist())) for row in v] for k, v in env.event_log.tables().items()}
json.dump({"tables": tables, "qpos": sim.attitude.data.qpos.tolist(), "known": sim.knowledge.known.tolist(),
           "jit": __import__("numba").config.DISABLE_JIT}, sys.stdout)
"""


@pytest.mark.slow
def test_the_same_source_runs_as_python_under_numba_disable_jit():
    """NUMBA_DISABLE_JIT=1 runs the event loop, the flight software and the mission kernels as
    Python (MuJoCo's C mj_step through ctypes): a short episode with scans, images and broadcasts
    comes out as the compiled run's, bit for bit."""

    def run(disable_jit: str):
        env = dict(os.environ, NUMBA_DISABLE_JIT=disable_jit)
        out = subprocess.run([sys.executable, "-c", _INTERPRETED_EPISODE], env=env, capture_output=True, text=True,
                             timeout=600, check=True)  # fmt: skip
        return json.loads(out.stdout)

    interpreted, compiled = run("1"), run("0")
    assert interpreted["jit"] and not compiled["jit"]
    assert len(compiled["tables"]["scans"]) >= 10 and len(compiled["tables"]["images"]) >= 10
    assert interpreted == {**compiled, "jit": interpreted["jit"]}


def test_simulation_apply_checks_the_satellite_and_action():
    env = tipcue.parallel_env(constellation="ring", n_satellites=2, target_rate_per_hour=100.0, episode_orbits=0.2)
    env.reset(seed=0)
    sim = env.sim
    with pytest.raises(ValueError, match=r"action must be an int in \[0, 32\]"):
        sim.apply(0, 33)
    with pytest.raises(ValueError, match="sat must be a deciding satellite"):
        sim.apply(5, 1)
    sim.apply(0, 32)  # scan
    assert sim.actions.kind[0] == 1 and not sim.deciding[0] and sim.log.decisions == [(0.0, 0, 32, -1)]
    with pytest.raises(ValueError, match=r"deciding satellite \(now \[1\]\)"):
        sim.apply(0, 32)
