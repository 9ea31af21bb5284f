"""The flight-software profiles and the env's attitude settings.

``"bsk-rl-defaults"`` (with drag off and fixed geometry) replays the episodes recorded before the
paper profile existed (tests/data/golden_eventlogs_bsk_rl_defaults.json) bit for bit.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from eventlog_cases import CASES, play

GOLDEN = Path(__file__).parent / "data" / "golden_eventlogs_bsk_rl_defaults.json"
BSK_RL_TODAY = dict(attitude_profile="bsk-rl-defaults", drag=None, randomize_geometry=False)


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bsk_rl_defaults_profile_replays_the_recorded_episodes(case):
    name, fields, policy, seed = case
    expected = json.loads(GOLDEN.read_text())[name]
    got = json.loads(json.dumps(play(fields, policy, seed, **BSK_RL_TODAY)))
    for table in ("decisions", "images", "failures", "scans"):
        assert got[table] == expected[table], f"{name}: {table} differ"


# ---------------------------------------------------------------------------- env attitude settings
import argparse  # noqa: E402
import math  # noqa: E402

import numpy as np  # noqa: E402

import tipcue  # noqa: E402
from tipcue import orbit  # noqa: E402
from tipcue.argtypes import add_env_arguments, env_overrides  # noqa: E402
from tipcue.attitude import ATTITUDE_FIELDS, attitude_config  # noqa: E402


def test_env_defaults_are_the_paper_profile_with_drag_and_randomisation():
    cfg = tipcue.EnvConfig()
    assert cfg.attitude_profile == "paper" and cfg.randomize_geometry
    assert isinstance(cfg.drag, orbit.DragModel) and cfg.drag.rho0_kg_m3 == 1.22 and cfg.drag.cd == 2.2
    att = cfg.attitude_config
    assert (att.wheel_max_torque_N_m, att.gains.omega_max_rad_s, att.gains.P, att.gains.Ki) == (0.4, 0.087, 30.0, 5.0)
    assert (att.settle_tolerance_mrp, att.settle_rate_tolerance_rad_s) == (0.01, 0.01)
    env = tipcue.parallel_env(n_satellites=2, episode_orbits=0.05)
    assert env.sim.attitude.config == att
    np.testing.assert_array_equal(env.sim.attitude.model.actuator_ctrlrange, np.tile([-0.4, 0.4], (6, 1)))


def test_every_attitude_field_reaches_the_simulation():
    values = dict(control_period_s=0.5, physics_step_s=0.25, settle_tolerance_mrp=0.02, settle_rate_tolerance_rad_s=0.005,
                  wheel_max_torque_N_m=0.3, wheel_max_speed_rpm=5000.0, fsw_inertia_B_kg_m2=(80.0, 90.0, 100.0),
                  attitude_backend="numba", steering_K1=0.3, steering_K3=2.0, steering_omega_max_rad_s=0.05,
                  servo_P=40.0, servo_Ki=4.0, servo_integral_limit=0.03, steering_feedforward=False,
                  shard_satellites=2, physics_threads=2)
    assert set(values) == set(ATTITUDE_FIELDS)
    env = tipcue.parallel_env(n_satellites=3, episode_orbits=0.02, **values)
    c = env.sim.attitude.config
    assert (c.control_period_s, c.physics_step_s, c.settle_tolerance_mrp, c.settle_rate_tolerance_rad_s) == (0.5, 0.25, 0.02, 0.005)
    assert (c.wheel_max_torque_N_m, c.wheel_max_speed_rpm, c.fsw_inertia_B_kg_m2, c.backend) == (0.3, 5000.0, (80.0, 90.0, 100.0), "numba")
    g = c.gains
    assert (g.K1, g.K3, g.omega_max_rad_s, g.P, g.Ki, g.integral_limit, g.feedforward) == (0.3, 2.0, 0.05, 40.0, 4.0, 0.03, False)
    assert (c.shard_satellites, c.physics_threads) == (2, 2)
    assert env.sim.attitude.shard_plan.first == (0, 2, 3) and env.sim.attitude.shard_plan.groups == (0, 1, 2)
    assert [sh.model.opt.timestep for sh in env.sim.attitude.shards] == [0.25, 0.25]
    assert env.sim.control_period_s == 0.5


def test_profile_overrides_and_bsk_rl_integral_limit():
    bsk = attitude_config("bsk-rl-defaults")
    assert (bsk.gains.P, bsk.wheel_max_torque_N_m, bsk.settle_rate_tolerance_rad_s) == (150.0, 0.2, math.inf)
    assert bsk.gains.omega_max_rad_s == math.radians(3.0)
    assert attitude_config(servo_Ki=2.0).gains.integral_limit == 2.0 / 2.0 * 0.1  # BSK-RL: 2 / Ki * 0.1
    assert tipcue.EnvConfig.from_options(attitude_profile="bsk-rl-defaults", servo_P=100.0).attitude_config.gains.P == 100.0


@pytest.mark.parametrize("fields, match", [
    (dict(attitude_profile="bsk"), "attitude_profile"),
    (dict(servo_P=-1.0), "servo_P"),
    (dict(settle_rate_tolerance_rad_s=0.0), "settle_rate_tolerance_rad_s"),
    (dict(control_period_s=2.0), "scan_warmup_s = 45.0 s must be a multiple of the control period 2.0"),
    (dict(control_period_s=1.0, physics_step_s=0.3), "integer multiple"),
    (dict(randomize_geometry=1), "randomize_geometry"),
    (dict(steering_feedforward="yes"), "feedforward"),
])
def test_bad_attitude_settings_raise(fields, match):
    with pytest.raises(ValueError, match=match):
        tipcue.EnvConfig.from_options(**fields)


def test_the_attitude_settings_are_one_nested_field_and_still_flat_on_the_command_line():
    from tipcue.attitude import AttitudeSettings

    nested = tipcue.EnvConfig(attitude=AttitudeSettings(profile="bsk-rl-defaults", servo_P=100.0))
    flat = tipcue.EnvConfig.from_options(attitude_profile="bsk-rl-defaults", servo_P=100.0)
    assert nested == flat and nested.attitude_config.gains.P == 100.0 and nested.attitude_profile == "bsk-rl-defaults"
    assert flat.replace(servo_Ki=4.0).attitude == AttitudeSettings(profile="bsk-rl-defaults", servo_P=100.0, servo_Ki=4.0)
    with pytest.raises(TypeError):
        tipcue.EnvConfig(servo_P=100.0)  # no flat field on the dataclass itself
    with pytest.raises(ValueError, match="EnvConfig.attitude must be a tipcue.attitude.AttitudeSettings"):
        tipcue.EnvConfig(attitude={"servo_P": 100.0})


def test_unstable_rate_loop_is_refused_by_the_env():
    with pytest.raises(ValueError, match="unstable"):
        tipcue.parallel_env(servo_P=150.0, control_period_s=1.5, physics_step_s=0.5, comm_period_s=51.0)
    tipcue.parallel_env(servo_P=30.0, control_period_s=1.5, physics_step_s=0.5, comm_period_s=51.0, episode_orbits=0.05)


def test_command_line_env_options():
    p = argparse.ArgumentParser()
    add_env_arguments(p)
    args = p.parse_args(["--attitude-profile", "bsk-rl-defaults", "--env-option", "servo_P=100",
                         "--env-option", "settle_rate_tolerance_rad_s=inf", "--env-option", "randomize_geometry=False"])
    assert env_overrides(args) == dict(attitude_profile="bsk-rl-defaults", servo_P=100,
                                       settle_rate_tolerance_rad_s=math.inf, randomize_geometry=False)
    with pytest.raises(ValueError, match="servo_Q"):
        env_overrides(p.parse_args(["--env-option", "servo_Q=1"]))


# ---------------------------------------------------------------------------- per-episode randomisation
def _start(env, seed):
    env.reset(seed=seed)
    sim = env.sim
    return sim.epoch_utc, sim.raan_offset_rad, sim.arg_lat_offset_rad, sim.ephemeris.r_eci_m[0].copy()


def test_randomised_geometry_is_seeded_and_varies():
    env = tipcue.parallel_env(n_satellites=3, episode_orbits=0.1)
    a, b, c = _start(env, 5), _start(env, 5), _start(env, 6)
    assert a[0] == b[0] and a[1:3] == b[1:3]
    np.testing.assert_array_equal(a[3], b[3])
    assert a[0] != c[0] and a[1] != c[1] and a[2] != c[2]
    assert 2000 <= a[0].year <= 2021 and a[0].day <= 27
    assert not np.allclose(a[3], c[3])
    # the same seed replays the same episode bit for bit
    e1 = play(dict(n_satellites=3, episode_orbits=0.3, target_rate_per_hour=1000.0), "greedy", 11)
    e2 = play(dict(n_satellites=3, episode_orbits=0.3, target_rate_per_hour=1000.0), "greedy", 11)
    assert e1 == e2 and len(e1["decisions"]) > 3
    # consecutive resets continue one stream: different episodes
    env.reset(seed=1)
    first = env.sim.epoch_utc
    env.reset()
    assert env.sim.epoch_utc != first


def test_fixed_geometry_uses_the_configured_epoch():
    env = tipcue.parallel_env(n_satellites=2, episode_orbits=0.1, randomize_geometry=False)
    for seed in (0, 1):
        env.reset(seed=seed)
        assert env.sim.epoch_utc == orbit.DEFAULT_EPOCH_UTC
        assert (env.sim.raan_offset_rad, env.sim.arg_lat_offset_rad) == (0.0, 0.0)
        np.testing.assert_array_equal(env.sim.ephemeris.r_eci_m[0], np.asarray(orbit.ring(2).initial_state_eci()[0]))


@pytest.mark.parametrize("kind", ["ring", "string"])
def test_randomisation_keeps_the_relative_geometry(kind):
    """The satellites' initial states differ from the base constellation by one rotation of the whole:
    pairwise angles, inclinations and radii are unchanged, the ascending nodes all moved by the same
    angle, and the arguments of latitude by the same angle."""
    n = 6
    env = tipcue.parallel_env(constellation=kind, n_satellites=n, episode_orbits=0.1)
    base_r, base_v = (np.asarray(x) for x in env.config.build_constellation().initial_state_eci())
    for seed in (0, 1, 2):
        env.reset(seed=seed)
        r, v = env.sim.ephemeris.r_eci_m[0], env.sim.ephemeris.v_eci_m_s[0]
        u_b, u = base_r / np.linalg.norm(base_r, axis=1, keepdims=True), r / np.linalg.norm(r, axis=1, keepdims=True)
        np.testing.assert_allclose(u @ u.T, u_b @ u_b.T, atol=1e-12)  # pairwise angles
        np.testing.assert_allclose(np.linalg.norm(r, axis=1), np.linalg.norm(base_r, axis=1), rtol=1e-12)
        h, h_b = np.cross(r, v), np.cross(base_r, base_v)
        inc = np.arccos(h[:, 2] / np.linalg.norm(h, axis=1))
        np.testing.assert_allclose(inc, np.arccos(h_b[:, 2] / np.linalg.norm(h_b, axis=1)), atol=1e-12)
        node, node_b = np.arctan2(h[:, 0], -h[:, 1]), np.arctan2(h_b[:, 0], -h_b[:, 1])
        d_node = np.mod(node - node_b, 2 * math.pi)
        np.testing.assert_allclose(d_node, env.sim.raan_offset_rad, atol=1e-9)
        # argument of latitude: angle from the node line to r, in the orbit plane
        def arg_lat(r_, h_, nd):
            n_hat = np.stack([np.cos(nd), np.sin(nd), np.zeros_like(nd)], axis=1)
            m_hat = np.cross(h_ / np.linalg.norm(h_, axis=1, keepdims=True), n_hat)
            return np.arctan2(np.sum(r_ * m_hat, axis=1), np.sum(r_ * n_hat, axis=1))
        d_u = arg_lat(r, h, node) - arg_lat(base_r, h_b, node_b)
        np.testing.assert_allclose(np.angle(np.exp(1j * (d_u - env.sim.arg_lat_offset_rad))), 0.0, atol=1e-9)
