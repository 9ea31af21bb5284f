"""The observation (Table 1) and the upcoming-target list against independent numpy / plain-Python
references built from the orbit layer's frame functions."""

import math

import numpy as np
import references
import pytest

import tipcue
from tipcue.attitude import quat_to_dcm_NB
from tipcue.env.observation import ObsLayout
from tipcue.orbit import OMEGA_EARTH_RAD_S, ecef_to_eci, eci_to_ecef, hill_dcm
from tipcue.policies import GreedyPolicy

N = 32


@pytest.fixture(scope="module")
def mid_episode():
    """A ring-3 episode at 3000/h, played by the greedy policy for 40 minutes."""
    env = tipcue.parallel_env(n_satellites=3, target_rate_per_hour=3000.0, episode_orbits=1.0, observe_all=True)
    obs, infos = env.reset(seed=21)
    policy = GreedyPolicy()
    while env.sim.t_s < 2400.0:
        need = [a for a in env.agents if infos[a]["needs_action"]]
        acts = policy(np.stack([obs[a]["observation"] for a in need]), {"action_mask": np.stack([obs[a]["action_mask"] for a in need])}) if need else []
        obs, rew, term, trunc, infos = env.step(dict(zip(need, (int(x) for x in acts))))
    return env, obs


def _reference_upcoming(sim, s):
    return references.upcoming_rows(sim, s, N)


def test_upcoming_targets_match_a_plain_loop(mid_episode):
    env, obs = mid_episode
    sim = env.sim
    assert sim.knowledge.known.sum() > 50
    for s in range(3):
        expected = _reference_upcoming(sim, s)
        got = sim.observed_rows(s)[sim.observed_rows(s) >= 0].tolist()
        assert got == expected
        assert obs[f"sat_{s}"]["action_mask"].tolist() == [1] * len(expected) + [0] * (N - len(expected)) + [1]


def test_observation_matches_the_frame_functions(mid_episode):
    env, obs = mid_episode
    sim = env.sim
    lay = ObsLayout(N)
    t = sim.t_s
    theta = sim.theta0_rad + OMEGA_EARTH_RAD_S * t
    r, v = sim.ephemeris.at(t)
    nb = quat_to_dcm_NB(sim.attitude.quat_BN)
    hn = hill_dcm(r, v)
    r_e, v_e = eci_to_ecef(r, theta, v)
    for s in range(3):
        o = obs[f"sat_{s}"]["observation"].astype(float)
        assert o.shape == (12 + 7 * N,) and obs[f"sat_{s}"]["observation"].dtype == np.float32
        w_n = nb[s] @ sim.attitude.omega_BN_B[s] - np.array([0.0, 0.0, OMEGA_EARTH_RAD_S])
        np.testing.assert_allclose(o[lay.omega], hn[s] @ w_n / math.radians(3.0), atol=1e-5)
        np.testing.assert_allclose(o[lay.boresight], hn[s] @ nb[s][:, 2], atol=1e-6)
        np.testing.assert_allclose(o[lay.r_ecef], r_e[s] / 6378136.6, rtol=1e-6)
        np.testing.assert_allclose(o[lay.v_ecef], v_e[s] / 7500.0, rtol=1e-5, atol=1e-6)
        rows = sim.observed_rows(s)
        n_valid = int((rows >= 0).sum())
        assert n_valid > 0
        tg = sim.windows.target[rows[:n_valid]]
        rel = ecef_to_eci(sim.targets.r_ecef_m[tg], theta) - r[s]
        np.testing.assert_allclose(o[lay.priority][:n_valid], sim.targets.priority[tg], rtol=1e-6)
        np.testing.assert_allclose(o[lay.target_hill].reshape(N, 3)[:n_valid], rel @ hn[s].T / 1e6, rtol=1e-5, atol=1e-6)
        ang = np.arccos(np.clip(rel @ nb[s][:, 2] / np.linalg.norm(rel, axis=1), -1, 1))
        np.testing.assert_allclose(o[lay.pointing_error][:n_valid], ang / math.pi, atol=1e-6)
        np.testing.assert_allclose(o[lay.window_open][:n_valid], (sim.windows.t_open_s[rows[:n_valid]] - t) / 1000.0, atol=1e-5)
        np.testing.assert_allclose(o[lay.window_close][:n_valid], (sim.windows.t_close_s[rows[:n_valid]] - t) / 1000.0, atol=1e-5)
        # Padded slots are zeros.
        for sl in (lay.priority, lay.pointing_error, lay.window_open, lay.window_close):
            assert np.all(o[sl][n_valid:] == 0.0)
        # decode() inverts the scaling.
        q = lay.decode(o)
        np.testing.assert_allclose(q["window_close_in_s"][:n_valid], sim.windows.t_close_s[rows[:n_valid]] - t, atol=1e-2)


def test_busy_agents_keep_their_last_observation_unless_observe_all():
    env = tipcue.parallel_env(n_satellites=2, target_rate_per_hour=500.0, episode_orbits=0.2)
    obs0, infos = env.reset(seed=0)
    obs1, *_ , infos = env.step({"sat_0": N, "sat_1": 0})  # sat_1's masked action ends after 1 s
    assert infos["sat_1"]["needs_action"] and not infos["sat_0"]["needs_action"]
    np.testing.assert_array_equal(obs1["sat_0"]["observation"], obs0["sat_0"]["observation"])
    assert not np.array_equal(obs1["sat_1"]["observation"], obs0["sat_1"]["observation"])
    env2 = tipcue.parallel_env(n_satellites=2, target_rate_per_hour=500.0, episode_orbits=0.2, observe_all=True)
    o0, _ = env2.reset(seed=0)
    o1, *_ = env2.step({"sat_0": N, "sat_1": 0})
    assert not np.array_equal(o1["sat_0"]["observation"], o0["sat_0"]["observation"])


# ---------------------------------------------------------------------- the opt-in "plus" observation
def _play_until(env, policy_for, t_stop, check=None):
    obs, infos = env.reset(seed=7)
    while env.agents and env.sim.t_s < t_stop:
        need = [a for a in env.agents if infos[a]["needs_action"]]
        if check is not None:
            check(env, obs, need)
        obs, _, _, _, infos = env.step({a: policy_for(env, a, obs[a]) for a in need})
    return obs


def test_plus_observation_keeps_table_1_and_matches_plain_loops():
    N = 8  # a short list, so that the uncapped count shows
    cfg = dict(n_satellites=3, target_rate_per_hour=3000.0, episode_orbits=1.0, n_obs_targets=N)
    env = tipcue.parallel_env(**cfg, observation="plus")
    plain = tipcue.parallel_env(**cfg)
    lay = ObsLayout(N, "plus")
    assert lay.size == 12 + 7 * N + 4 + N == env.observation_space("sat_0")["observation"].shape[0]
    greedy = GreedyPolicy(N)
    checked = []

    def act(env, agent, o):
        return int(greedy(o["observation"][None], {"action_mask": o["action_mask"][None]})[0])

    def check(env, obs, need):
        sim, t = env.sim, env.sim.t_s
        w = sim.windows
        scans = env.event_log.tables()["scans"]
        for a in need:
            s = env.possible_agents.index(a)
            o = obs[a]["observation"].astype(float)
            q = lay.decode(o)
            rows = references.upcoming_rows(sim, s, 10**6)  # all of them, not capped at N
            assert q["known_count"] == pytest.approx(len(rows), abs=1e-4)
            ended = [row[1] for row in scans if row[2] == s and row[1] <= t]
            assert q["since_scan_s"] == pytest.approx(min(t - max(ended, default=0.0), 1e4), abs=1e-2)
            assert q["time_left_s"] == pytest.approx(sim.k_final * 1.0 - t, rel=1e-6)
            for n, row in enumerate(rows[:N]):  # each slot: the other satellites' next windows, by a loop
                j = int(w.target[row])
                opens = [w.t_open_s[i] for i in range(w.n_windows)
                         if w.target[i] == j and w.sat[i] != s and w.t_close_s[i] > t]
                expected = min(max(min(opens) - t, 0.0), 1e4) if opens else 1e4
                assert q["other_open_in_s"][n] == pytest.approx(expected, abs=0.05)
            assert np.all(q["other_open_in_s"][len(rows[:N]):] == 0.0)
            checked.append(len(rows))
        # Table 1 is untouched: the same episode played without the plus block gives the same prefix.

    _play_until(env, act, 2400.0, check)
    assert len(checked) > 20 and max(checked) > N  # the uncapped count was exercised
    obs_plus = _play_until(env, act, 1200.0)
    obs_plain = _play_until(plain, act, 1200.0)
    for a in env.possible_agents:
        assert np.array_equal(obs_plus[a]["observation"][: 12 + 7 * N], obs_plain[a]["observation"])


@pytest.mark.parametrize("comm", ["free", "none"])
def test_plus_coverage_age_sees_the_leaders_scans_only_when_told(comm):
    """String-2: sat_1 trails sat_0 by 10 deg (~160 s) on the same track. sat_0 always scans, sat_1
    never does. With free comm sat_1's look-ahead points are where sat_0 just scanned; with none it
    knows no scan at all, so the age is the time since t = 0."""
    env = tipcue.parallel_env(constellation="string", n_satellites=2, target_rate_per_hour=100.0,
                              episode_orbits=0.5, observation="plus", comm=comm, initial_attitude="nadir")
    lay = ObsLayout(N, "plus")
    ages = []

    def act(env, agent, o):
        return N if agent == "sat_0" else 0  # sat_1: image slot 0 (a masked slot ends after 1 s)

    def check(env, obs, need):
        if "sat_1" in need:
            ages.append((env.sim.t_s, lay.decode(obs["sat_1"]["observation"].astype(float))["coverage_age_s"]))

    _play_until(env, act, 2000.0, check)
    t, age = np.array(ages).T
    late = t > 400.0  # after sat_0's first scans and a broadcast
    if comm == "none":
        assert np.allclose(age, np.minimum(t, 1e4), atol=0.1)
    else:  # sat_0 scans 90 s of every 180 s of its track: about half of sat_1's look-aheads are fresh
        assert np.mean(age[late] < 0.5 * t[late]) > 0.3 and age[late].min() < 300.0


def test_the_plus_observation_changes_nothing_else():
    """Greedy reads only Table 1: the same episode, event for event, with either variant."""
    from tipcue.policies import make_policy
    from tipcue.rollout import run_episode

    logs = []
    for variant in ("paper", "plus"):
        env = tipcue.parallel_env(n_satellites=4, target_rate_per_hour=1500.0, episode_orbits=0.4, observation=variant)
        run_episode(env, make_policy("greedy"), seed=11)
        logs.append(env.event_log.tables())
    assert logs[0]["images"].size > 5
    assert all(np.array_equal(logs[0][k], logs[1][k]) for k in logs[0])
