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
        got = sim._obs_rows[s][sim._obs_rows[s] >= 0].tolist()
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
        rows = sim._obs_rows[s]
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
