"""Physics in shards (``tipcue.attitude.shards``): the satellites stepped as several MuJoCo models, on
one or several threads, give the episode of one model bit for bit; the plan covers the satellites
as its docstring says; a sharded simulation pickles, resets and reports divergence as one model."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import tipcue
from tipcue.attitude import AttitudeConfig, AttitudeSim
from tipcue.attitude.shards import DEFAULT_SHARD_SATELLITES, PARALLEL_MIN_SATELLITES, available_threads, plan_shards
from tipcue.attitude.stepping import AttitudeDivergenceError
from tipcue.orbit import Ephemeris, ring
from tipcue.policies import make_policy
from tipcue.rollout import run_episode


@pytest.mark.parametrize("n, size, threads", [(1, None, None), (6, None, None), (250, None, 1), (251, None, 1),
                                              (400, None, None), (1000, None, 2), (10_000, None, 2), (13, 5, 3),
                                              (7, 1, 2), (3, 2, 8)])  # fmt: skip
def test_plan_covers_the_satellites_in_near_equal_contiguous_shards(n, size, threads):
    plan = plan_shards(n, size, threads)
    sizes = np.diff(plan.first)
    assert plan.first[0] == 0 and plan.first[-1] == n and (sizes >= 1).all()
    assert sizes.max() <= (size or DEFAULT_SHARD_SATELLITES) and sizes.max() - sizes.min() <= 1
    if threads is not None:
        assert plan.threads == min(threads, n)
    else:
        assert plan.threads == (min(available_threads(), n) if n >= PARALLEL_MIN_SATELLITES else 1)
    if plan.threads > 1:
        assert plan.n_shards >= plan.threads
    groups = np.diff(plan.groups)
    assert plan.groups[0] == 0 and plan.groups[-1] == plan.n_shards and (groups >= 1).all()
    if plan.threads > 1 and plan.n_shards % plan.threads == 0:
        assert groups.min() == groups.max()  # each thread steps as many shards


def test_default_is_one_model_and_one_thread_for_small_constellations():
    plan = plan_shards(36)
    assert (plan.n_shards, plan.threads) == (1, 1)
    assert plan_shards(PARALLEL_MIN_SATELLITES - 1).threads == 1


def _nadir_and_target_run(config: AttitudeConfig, n: int = 9):
    """Random initial states, nadir pointing for some satellites and a ground target for the others,
    recorded until the last satellite settles (or 120 steps)."""
    r0, v0 = ring(n, alt_km=500.0, inclination_deg=45.0).initial_state_eci()
    sim = AttitudeSim(n, config, ephemeris=Ephemeris.compute(r0, v0, 400.0))
    sim.reset_random(np.random.default_rng(4))
    sim.point_nadir(np.arange(0, n, 2))
    sim.point_at(np.arange(1, n, 2), np.tile([6378e3, 0.0, 0.0], (n // 2, 1)))
    rec = sim.advance_recorded(120, stop_when_settled=[n - 1], stop_on="any", stop_from_step=1)
    return sim, rec


@pytest.mark.parametrize("size, threads", [(4, 1), (4, 2), (2, 3), (1, 2)])
def test_sharded_physics_is_one_models_bit_for_bit(size, threads):
    one, rec_one = _nadir_and_target_run(AttitudeConfig())
    sharded, rec = _nadir_and_target_run(AttitudeConfig(shard_satellites=size, physics_threads=threads))
    assert sharded.shard_plan.n_shards > 1 and len(sharded.shards) == sharded.shard_plan.n_shards
    assert sharded.model is None and one.model is not None
    assert rec_one.t_s.shape == rec.t_s.shape
    for name in ("sigma_BN", "omega_BN_B", "wheel_speed_rad_s", "wheel_torque_N_m", "sigma_BR", "rate_error_B_rad_s",
                 "boresight_eci"):
        np.testing.assert_array_equal(getattr(rec, name), getattr(rec_one, name), err_msg=name)
    np.testing.assert_array_equal(sharded.omega_BN_B, one.omega_BN_B)
    # each shard's MuJoCo data holds its satellites' state
    for sh in sharded.shards:
        np.testing.assert_array_equal(sh.data.qvel, one.data.qvel[6 * sh.first : 6 * (sh.first + sh.count)])


def test_sharded_simulation_pickles_resets_and_reports_divergence():
    sim = AttitudeSim(5, AttitudeConfig(shard_satellites=2, physics_threads=2))
    sim.reset_random(np.random.default_rng(2))
    sim.advance(7)
    copy = pickle.loads(pickle.dumps(sim))
    sim.advance(11)
    copy.advance(11)
    np.testing.assert_array_equal(copy.omega_BN_B, sim.omega_BN_B)
    np.testing.assert_array_equal(copy.sigma_BN, sim.sigma_BN)
    assert copy.t_s == sim.t_s and all(sh.data.time == sim.t_s for sh in copy.shards)
    sim._qvel[6 * 3 + 1] = np.nan  # satellite 3 (in the second shard) blows up
    with pytest.raises(AttitudeDivergenceError, match="satellite 3 diverged"):
        sim.advance(2)
    sim.reset(np.zeros((5, 3)), np.zeros((5, 3)), np.zeros((5, 3)))
    assert sim.advance(3) == 3
    np.testing.assert_array_equal(sim.omega_BN_B, np.zeros((5, 3)))  # at rest in HOLD of the identity


def _episode(n: int, orbits: float, **attitude):
    env = tipcue.parallel_env(constellation="walker", n_satellites=n, walker_planes=10, walker_phasing=1,
                              alt_km=550.0, inclination_deg=53.0, target_rate_per_hour=10.0 * n,
                              episode_orbits=orbits, **attitude)  # fmt: skip
    metrics = run_episode(env, make_policy("greedy", seed=3), seed=21)
    return env, metrics


@pytest.mark.slow  # two 400-satellite episodes
def test_a_large_sharded_episode_is_the_unsharded_episode():
    """400 satellites for 0.05 orbit: sharded on two threads (the default there) against one model on
    one thread: the same event log, rewards and final physical state."""
    sharded, m_sharded = _episode(400, 0.05)
    assert sharded.sim.attitude.shard_plan.n_shards >= 2
    one, m_one = _episode(400, 0.05, shard_satellites=400, physics_threads=1)
    assert one.sim.attitude.shard_plan.n_shards == 1
    assert m_one["decisions"] > 400 and m_one["total_images"] > 0
    for key in ("decisions", "total_images", "unique_images", "scans", "total_reward", "images_per_satellite"):
        assert m_sharded[key] == m_one[key], key
    tables_one, tables_sharded = one.event_log.tables(), sharded.event_log.tables()
    for table in tables_one:
        np.testing.assert_array_equal(tables_sharded[table], tables_one[table], err_msg=table)
    np.testing.assert_array_equal(sharded.sim.attitude._qpos, one.sim.attitude._qpos)
    np.testing.assert_array_equal(sharded.sim.attitude._qvel, one.sim.attitude._qvel)


def test_shard_settings_are_checked():
    with pytest.raises(ValueError, match="shard_satellites"):
        AttitudeConfig(shard_satellites=0)
    with pytest.raises(ValueError, match="physics_threads"):
        AttitudeConfig(physics_threads=0)
    with pytest.raises(ValueError, match="n_satellites"):
        AttitudeSim(10_001)


@pytest.mark.slow  # a 250-satellite episode to its first news
def test_the_broadcast_by_receiver_is_the_serial_delivery():
    """From 200 satellites a broadcast delivers and updates the upcoming lists receiver by receiver on
    numba's threads (``_instants._deliver_by_receiver``): on the pending news of a 250-satellite
    episode, the same sets, learned times and lists as the serial delivery (``comm._deliver``, then
    ``upcoming._apply_news``) on a copy."""
    import copy

    from tipcue.env import _instants
    from tipcue.mission.comm import _deliver
    from tipcue.mission.upcoming import _apply_news

    env = tipcue.parallel_env(constellation="walker", n_satellites=250, walker_planes=10, walker_phasing=1,
                              alt_km=550.0, inclination_deg=53.0, target_rate_per_hour=5000.0, episode_orbits=0.2,
                              comm_period_s=300.0, log_knowledge=True)  # fmt: skip
    policy = make_policy("greedy", seed=3)
    obs, infos = env.reset(seed=5)
    sim = env.sim
    while sim.knowledge.n_pending("known") < 50 or sim.knowledge.n_pending("imaged") < 1:
        deciding = [a for a in env.agents if infos[a]["needs_action"]]
        acts = policy(np.stack([obs[a]["observation"] for a in deciding]),
                      {"action_mask": np.stack([obs[a]["action_mask"] for a in deciding])})  # fmt: skip
        obs, _, _, _, infos = env.step(dict(zip(deciding, acts.tolist())))
    t = sim.t_s
    links = sim._link_plan[0]
    serial = copy.deepcopy(sim)
    kn, nk, ni = sim.knowledge, sim.knowledge.n_pending("known"), sim.knowledge.n_pending("imaged")
    sim.upcoming.reserve(nk)
    _instants._deliver_by_receiver(links, kn.kernel_rows(), ni, nk, sim.upcoming.kernel_rows(), t)
    skn, sup = serial.knowledge, serial.upcoming
    sup.reserve(nk)
    rows = skn.kernel_rows()
    learning = (rows.learned_s, t)
    img = _deliver(links, rows.known, rows.imaged, rows.imaged_sender[:ni], rows.imaged_target[:ni], True, learning)
    kno = _deliver(links, rows.known, rows.imaged, rows.known_sender[:nk], rows.known_target[:nk], False, learning)
    assert _apply_news(sup.kernel_rows(), *img, *kno, t) == 0
    assert kno[1].size > 250  # news reached many receivers
    np.testing.assert_array_equal(kn.known, skn.known)
    np.testing.assert_array_equal(kn.imaged, skn.imaged)
    np.testing.assert_array_equal(kn.learned_s, skn.learned_s)
    for name in ("_rows", "_n", "_row_of", "_next_close_s"):
        np.testing.assert_array_equal(getattr(sim.upcoming, name), getattr(sup, name), err_msg=name)
