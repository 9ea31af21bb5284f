"""The compiled event loop (``tipcue.env._instants``, the ``"numba"`` attitude back-end) plays the same
episodes as the Python loop (``TipCueSimulation._run_python``, back-end ``"numba-pyloop"``: the same
flight software stepped by ``mujoco.mj_step`` from Python, every instant handled in Python).

The episodes are long enough for every buffer the compiled loop writes to grow mid-episode (the
event log's 256 rows, the pending news, the upcoming lists' 64 slots), in every knowledge and
communication mode and with the plus observation.
"""

from __future__ import annotations

import numpy as np
import pytest

import tipcue
from tipcue.env.events import FAILED_ALREADY_IMAGED
from tipcue.policies import make_policy
from tipcue.rollout import run_episode

CASES = {
    "ring6-free": dict(constellation="ring", n_satellites=6, comm="free", target_rate_per_hour=1000.0, episode_orbits=5.0),
    "string3-none": dict(constellation="string", n_satellites=3, comm="none", target_rate_per_hour=900.0,
                         episode_orbits=6.0),
    "ring12-range": dict(constellation="ring", n_satellites=12, comm="range", comm_range_km=6000.0,
                         target_rate_per_hour=800.0, episode_orbits=1.0),
    "ring6-oracle": dict(constellation="ring", n_satellites=6, knowledge="oracle", target_rate_per_hour=700.0,
                         episode_orbits=1.5),
    "ring6-plus": dict(constellation="ring", n_satellites=6, observation="plus", target_rate_per_hour=800.0,
                       episode_orbits=3.0),
}


def _play(fields: dict, backend: str, policy: str):
    env = tipcue.parallel_env(**fields, attitude_backend=backend)
    run_episode(env, make_policy(policy, seed=5), seed=11)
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


# The long episodes (3-6 orbits: the buffers' regrowth) are slow; the short ones stay in the fast tier.
LONG = {"ring6-free", "string3-none", "ring6-plus"}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in LONG else n for n in sorted(CASES)])
def test_compiled_loop_plays_the_python_loops_episode(name):
    policy = "greedy" if name != "ring6-oracle" else "scan-when-few"
    tables_py, state_py, _ = _play(CASES[name], "numba-pyloop", policy)
    tables_c, state_c, sim = _play(CASES[name], "numba", policy)
    assert sim.attitude.backend == "numba"
    for table in tables_py:
        assert tables_c[table].shape == tables_py[table].shape, table
        assert (tables_c[table] == tables_py[table]).all(), table
    for key in state_py:
        np.testing.assert_array_equal(state_c[key], state_py[key], err_msg=key)
    if name in LONG:  # long enough for the log's regrowth
        assert sim.log.count("images") > 256
    if name == "ring6-free":  # and for the upcoming lists'
        assert sim.upcoming.kernel_arrays()[0].shape[1] > 64


def test_event_log_rows_tables_and_old_saved_layout():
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
    # A log pickled before the buffers (one list of tuples per table) loads with the same rows.
    old = EventLog.__new__(EventLog)
    old.__dict__.update(n_satellites=3, t_end_s=None, decisions=log.decisions, images=log.images,
                        failures=log.failures, scans=log.scans)
    state = dict(old.__dict__)
    loaded = pickle.loads(pickle.dumps(log))
    restored = EventLog.__new__(EventLog)
    restored.__setstate__(state)
    for name in ("decisions", "images", "failures", "scans"):
        assert getattr(restored, name) == getattr(log, name) == getattr(loaded, name)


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


def test_free_communication_broadcasts_in_the_compiled_loop(monkeypatch):
    """With free communication the compiled loop makes the broadcasts itself (news, upcoming lists,
    give-ups) and runs on; where the upcoming lists might lack room for the news (an initial
    capacity of 1 makes that frequent) it leaves the broadcast to Python. Either way the episode is
    the Python loop's."""
    from tipcue.env.core import TipCueSimulation
    from tipcue.mission import upcoming

    in_python = []
    original = TipCueSimulation._broadcast
    monkeypatch.setattr(TipCueSimulation, "_broadcast", lambda self, t: (in_python.append(t), original(self, t)))
    # a string's neighbours share targets: greedy-priority's choices collide, and the late ones give up
    fields = dict(constellation="string", n_satellites=6, comm="free", target_rate_per_hour=1000.0, episode_orbits=2.0)
    tables_py, state_py, sim_py = _play(fields, "numba-pyloop", "greedy-priority")
    n_py = len(in_python)
    assert n_py == sim_py.knowledge.broadcasts == sim_py.k_final // sim_py._k_comm
    assert (tables_py["failures"]["reason"] == FAILED_ALREADY_IMAGED).sum() > 20  # give-ups happened
    in_python_by_capacity = {}
    for capacity in (upcoming._INITIAL_CAPACITY, 1):
        monkeypatch.setattr(upcoming, "_INITIAL_CAPACITY", capacity)
        in_python.clear()
        tables_c, state_c, sim = _play(fields, "numba", "greedy-priority")
        for table in tables_py:
            assert (tables_c[table] == tables_py[table]).all(), (capacity, table)
        for key in state_py:
            np.testing.assert_array_equal(state_c[key], state_py[key], err_msg=f"{capacity}: {key}")
        assert sim.knowledge.broadcasts == n_py
        in_python_by_capacity[capacity] = len(in_python)
    # most in the loop (those at a scan's completion are Python's); more in Python where room lacks
    assert 0 < in_python_by_capacity[64] < n_py / 2
    assert in_python_by_capacity[1] > in_python_by_capacity[64]


def test_the_compiled_loops_observations_are_the_python_loops():
    """Every step's observations, masks, rewards and clocks, the loop observing the deciding
    satellites itself (the compiled back-end) or through TipCueSimulation.observe (the Python one)."""
    fields = dict(constellation="ring", n_satellites=6, target_rate_per_hour=900.0, episode_orbits=1.0)

    def steps(backend):
        env = tipcue.parallel_env(**fields, attitude_backend=backend)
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

    compiled, python = steps("numba"), steps("numba-pyloop")
    assert len(compiled) == len(python) > 100
    for a, b in zip(compiled, python):
        for field in ("observation", "action_mask", "reward", "needs_action", "dt_s"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
        assert a.t_s == b.t_s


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
