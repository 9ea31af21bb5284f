"""The environment: API conformance, async contract, determinism, errors, and the mission physics
(scan, image, communication, reward conservation) against brute-force references."""

import json
import math

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

import tipcue
from tipcue.env import EnvConfig, TipCueParallelEnv
from tipcue.env.core import TipCueSimulation
from tipcue.orbit import OMEGA_EARTH_RAD_S, R_EARTH_M, eci_to_ecef
from tipcue.policies import GreedyPolicy, RandomPolicy

N = 32
SCAN = N


def _act(env, obs, infos, policy):
    need = [a for a in env.agents if infos[a]["needs_action"]]
    if not need:
        return {}
    acts = policy(np.stack([obs[a]["observation"] for a in need]), {"action_mask": np.stack([obs[a]["action_mask"] for a in need])})
    return dict(zip(need, (int(x) for x in acts)))


def _run_episode(env, policy, seed):
    obs, infos = env.reset(seed=seed)
    trace = []
    while env.agents:
        actions = _act(env, obs, infos, policy)
        obs, rew, term, trunc, infos = env.step(actions)
        trace.append((actions, rew, {a: (i["needs_action"], i["dt"], i["t"]) for a, i in infos.items()},
                      np.stack([o["observation"] for o in obs.values()])))
    return trace, infos


def test_the_episode_loop_plays_as_a_plain_loop():
    """tipcue.env.loop.play_episode against this file's plain loop: same steps, decisions, summed
    rewards and end time; stop_at_t_s stops at the first step that reaches the time."""
    from tipcue.env.loop import play_episode

    cfg = dict(n_satellites=3, episode_orbits=0.3, target_rate_per_hour=900.0)
    trace, infos = _run_episode(tipcue.parallel_env(**cfg), RandomPolicy(seed=2), seed=3)
    played = play_episode(tipcue.parallel_env(**cfg), RandomPolicy(seed=2), seed=3)
    assert played.finished and not played.terminated and played.n_agents == 3
    assert played.steps == len(trace)
    assert played.decisions == sum(len(actions) for actions, *_ in trace)
    assert played.reward == sum(sum(rew.values()) for _, rew, *_ in trace)
    assert played.t_s == max(i["t"] for i in infos.values())
    half = 0.5 * played.t_s
    part = play_episode(tipcue.parallel_env(**cfg), RandomPolicy(seed=2), seed=3, stop_at_t_s=half)
    times = [max(t for *_, t in step[2].values()) for step in trace]
    first = next(i for i, t in enumerate(times) if t >= half)
    assert not part.finished and part.steps == first + 1 and part.t_s == times[first]


@pytest.mark.parametrize("policy", ["greedy", "random"])
def test_the_episode_loop_plays_the_same_episode_through_arrays_and_dicts(policy):
    """play_episode drives tipcue's env through step_arrays (no per-agent dicts) unless it must
    hand out infos (on_step); both paths play the same episode: same counts, the same summed
    rewards to the bit, the same event log row for row."""
    from tipcue.env.loop import play_episode
    from tipcue.policies import make_policy

    cfg = dict(n_satellites=4, episode_orbits=0.4, target_rate_per_hour=900.0)
    plays, logs = [], []
    for on_step in (None, lambda infos: None):
        env = tipcue.parallel_env(**cfg)
        plays.append(play_episode(env, make_policy(policy, seed=5), seed=8, on_step=on_step))
        logs.append(env.event_log.tables())
    arrays, dicts = plays
    assert arrays.decisions > 20
    for field in ("steps", "decisions", "reward", "t_s", "n_agents", "terminated", "finished"):
        assert getattr(arrays, field) == getattr(dicts, field), field
    for name, table in logs[0].items():
        assert np.array_equal(table, logs[1][name]), name


def test_the_episode_loop_rejects_a_policy_that_skips_an_agent():
    from tipcue.env.loop import play_episode

    def one_action_only(obs, info):
        return np.full(1, SCAN)

    for on_step in (None, lambda infos: None):  # the array path and the dict path
        with pytest.raises(ValueError, match="one action per deciding agent"):
            play_episode(tipcue.parallel_env(n_satellites=3, episode_orbits=0.1), one_action_only, seed=0, on_step=on_step)


# ----------------------------------------------------------------------------- API conformance
def test_pettingzoo_parallel_api():
    env = tipcue.parallel_env(n_satellites=3, episode_orbits=0.3, target_rate_per_hour=800.0, seed=1)
    parallel_api_test(env, num_cycles=300)


def test_gymnasium_view_passes_the_env_checker():
    env = gymnasium.make("tipcue/TipCue-v0", n_satellites=3, episode_orbits=0.2, target_rate_per_hour=800.0)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=4)
    assert obs.shape == (12 + 7 * N,) and obs.dtype == np.float32
    assert info["action_mask"].shape == (N + 1,) and env.unwrapped.action_masks().dtype == bool
    obs, reward, terminated, truncated, info = env.step(SCAN)
    assert info["dt"] == pytest.approx(180.0) and not terminated


def test_single_satellite_gym_env_needs_no_peers():
    env = tipcue.make_gym_env(n_satellites=1, episode_orbits=0.1, target_rate_per_hour=500.0)
    obs, info = env.reset(seed=0)
    done = False
    while not done:
        obs, r, term, done, info = env.step(SCAN)
    assert info["t"] == pytest.approx(env.parallel.sim.k_final * 1.0)


def test_spaces_and_initial_step():
    env = tipcue.parallel_env(n_satellites=4, episode_orbits=0.2, target_rate_per_hour=500.0)
    obs, infos = env.reset(seed=0)
    assert env.agents == [f"sat_{i}" for i in range(4)]
    for a in env.agents:
        assert env.observation_space(a).contains(obs[a])
        assert env.action_space(a).n == N + 1
        assert infos[a]["needs_action"] and infos[a]["dt"] == 0.0 and infos[a]["t"] == 0.0
        # Nothing is known at t = 0: only scan is unmasked.
        assert obs[a]["action_mask"].tolist() == [0] * N + [1]
    with pytest.raises(ValueError, match="unknown agent"):
        env.observation_space("sat_9")


# ----------------------------------------------------------------------------- async contract
def test_async_contract_dt_and_ignored_actions():
    env = tipcue.parallel_env(n_satellites=2, episode_orbits=0.2, target_rate_per_hour=500.0)
    obs, infos = env.reset(seed=2)
    # Satellite 0 scans (180 s); satellite 1 takes a masked image action (fails after 1 s).
    obs, rew, term, trunc, infos = env.step({"sat_0": SCAN, "sat_1": 0})
    assert infos["sat_1"]["needs_action"] and not infos["sat_0"]["needs_action"]
    assert infos["sat_1"]["dt"] == pytest.approx(1.0) and infos["sat_0"]["dt"] == pytest.approx(1.0)
    assert env.event_log.failures == [(0.0, 1, -1, "masked")]
    # Actions for busy agents are ignored; satellite 1 now scans too.
    t = infos["sat_0"]["t"]
    obs, rew, term, trunc, infos = env.step({"sat_0": 3, "sat_1": SCAN})
    assert infos["sat_0"]["needs_action"] and infos["sat_0"]["t"] == pytest.approx(180.0)
    assert infos["sat_0"]["dt"] == pytest.approx(180.0)
    assert infos["sat_1"]["dt"] == pytest.approx(180.0 - t)
    assert not infos["sat_1"]["needs_action"]


def test_episode_truncates_every_agent_with_metrics():
    env = tipcue.parallel_env(n_satellites=2, episode_orbits=0.1, target_rate_per_hour=300.0)
    trace, infos = _run_episode(env, RandomPolicy(seed=1), seed=0)
    assert env.agents == []
    assert all(not i["needs_action"] for i in infos.values())
    m = env.metrics()
    assert m["t_s"] == pytest.approx(env.sim.k_final * 1.0)
    # One typed definition, read as attributes or as a mapping; its dict survives JSON exactly.
    assert m.total_reward == m["total_reward"] and dict(m) == m.as_dict() == m and len(m) == len(m.as_dict())
    assert json.loads(json.dumps(m.as_dict())) == m.as_dict()
    assert m.decisions == len(env.event_log.decisions) and sum(m.failed_actions.values()) == len(env.event_log.failures)
    with pytest.raises(KeyError):
        m["no_such_metric"]
    # The final infos have the same numeric keys as every other step (no nested dicts).
    assert all(set(i) == {"needs_action", "dt", "t"} for i in infos.values())
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


def test_same_seed_same_episode_bit_for_bit():
    cfg = EnvConfig(n_satellites=3, episode_orbits=0.3, seed=11)  # rate drawn U[100, 1000]
    t1, _ = _run_episode(TipCueParallelEnv(cfg), RandomPolicy(seed=5), seed=11)
    t2, _ = _run_episode(TipCueParallelEnv(cfg), RandomPolicy(seed=5), seed=11)
    assert len(t1) == len(t2)
    for (a1, r1, i1, o1), (a2, r2, i2, o2) in zip(t1, t2):
        assert a1 == a2 and r1 == r2 and i1 == i2
        np.testing.assert_array_equal(o1, o2)
    # A different seed gives a different episode.
    t3, _ = _run_episode(TipCueParallelEnv(cfg), RandomPolicy(seed=5), seed=12)
    assert len(t3) != len(t1) or any(x[1] != y[1] for x, y in zip(t1, t3)) or not np.array_equal(t1[-1][3], t3[-1][3])


def test_rate_is_drawn_per_episode_when_not_given():
    env = tipcue.parallel_env(n_satellites=1, episode_orbits=0.05, seed=0)
    rates = []
    for _ in range(6):
        env.reset()
        rates.append(env.sim.rate_per_hour)
    assert len(set(rates)) == 6 and all(100.0 <= r <= 1000.0 for r in rates)
    env.reset(seed=3)
    r3 = env.sim.rate_per_hour
    env.reset(seed=3)
    assert env.sim.rate_per_hour == r3


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "bad, match",
    [
        (1.0, "must be an int"),
        (float("nan"), "must be an int"),
        ("3", "must be an int"),
        (True, "must be an int"),
        (-1, r"must be in \[0, 32\]"),
        (33, r"must be in \[0, 32\]"),
    ],
)
def test_bad_actions_raise(bad, match):
    env = tipcue.parallel_env(n_satellites=2, episode_orbits=0.05, target_rate_per_hour=100.0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step({"sat_0": SCAN, "sat_1": bad})


def test_missing_action_and_unknown_agent_raise():
    env = tipcue.parallel_env(n_satellites=2, episode_orbits=0.05, target_rate_per_hour=100.0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="'sat_1' must decide now"):
        env.step({"sat_0": SCAN})
    with pytest.raises(ValueError, match="unknown agent"):
        env.step({"sat_0": SCAN, "sat_1": SCAN, "sat_7": 0})
    with pytest.raises(ValueError, match="dict"):
        env.step([SCAN, SCAN])
    # numpy integers are fine.
    env.step({"sat_0": np.int64(SCAN), "sat_1": np.array(SCAN)})


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(n_satellites=0), "n_satellites"),
        (dict(n_satellites=2.0), "n_satellites"),
        (dict(constellation="torus"), "constellation"),
        (dict(constellation="string", n_satellites=37), "wrap past 360"),
        (dict(target_rate_per_hour=0.0), "target_rate_per_hour"),
        (dict(target_rate_per_hour=float("nan")), "target_rate_per_hour"),
        (dict(comm="radio"), "comm"),
        (dict(comm="range"), "range_km"),
        (dict(episode_orbits=-1.0), "episode_orbits"),
        (dict(n_obs_targets=0), "n_obs_targets"),
        (dict(min_elevation_deg=95.0), "min_elevation_deg"),
        (dict(alt_km=150.0), "alt_km"),
        (dict(seed=-2), "seed"),
        (dict(render_mode="ansi"), "render_mode"),  # "human" is accepted (tests/test_client_conventions.py)
        (dict(knowledge="psychic"), "knowledge"),
        (dict(walker_planes=0, constellation="walker"), "walker_planes"),
    ],
)
def test_bad_config_raises(kwargs, match):
    with pytest.raises(ValueError, match=match):
        EnvConfig(**kwargs)


def test_scan_phases_must_fit_the_control_period():
    with pytest.raises(ValueError, match="multiple of the control period"):
        TipCueParallelEnv(EnvConfig(n_satellites=1, scan_warmup_s=45.5))


# ----------------------------------------------------------------------------- scanning
def _attitude_replay(cfg, seed, scans):
    """Replay the attitude of satellite 0 through consecutive scan actions (no mission logic)."""
    sim = TipCueSimulation(cfg)
    (episode,) = np.random.SeedSequence(seed).spawn(1)
    sim.reset(episode)
    trajs = []
    for _ in range(scans):
        sim.attitude.point_nadir([0])
        trajs.append(sim.attitude.advance_recorded(180))
    return sim, trajs


def test_scan_reveals_exactly_the_brute_force_set():
    cfg = EnvConfig(n_satellites=1, target_rate_per_hour=1e5, episode_orbits=0.1, comm="none")
    env = TipCueParallelEnv(cfg)
    env.reset(seed=3)
    env.step({"sat_0": SCAN})  # the first scan slews to nadir from the random initial attitude
    known_1 = env.sim.knowledge.known[0].copy()
    obs, rew, term, trunc, infos = env.step({"sat_0": SCAN})
    known_2 = env.sim.knowledge.known[0].copy()
    assert infos["sat_0"]["t"] == pytest.approx(360.0)

    replay, trajs = _attitude_replay(cfg, 3, 2)
    traj = trajs[1]  # instants 180 ... 360
    tol = math.tan(math.radians(cfg.scan_nadir_tolerance_deg) / 4.0)
    t = traj.t_s
    scanned = (t >= 180 + 45) & (t < 180 + 135) & (traj.attitude_error_norm[:, 0] <= tol)
    assert scanned.sum() >= 80  # settled on nadir: nearly the whole active part counts
    t_seen = t[scanned]
    r_eci, _ = replay.ephemeris.at_time_major(t_seen)
    r_ecef = eci_to_ecef(r_eci[:, 0], replay.theta0_rad + OMEGA_EARTH_RAD_S * t_seen)
    sub = r_ecef / np.linalg.norm(r_ecef, axis=1, keepdims=True)
    tg = env.sim.targets
    # Brute force: every (instant, target) pair, great-circle distance and appearance.
    ang = np.arccos(np.clip(sub @ tg.u_ecef.T, -1.0, 1.0))  # [K, T]
    seen = (ang * R_EARTH_M <= 500e3) & (tg.appear_time_s[None, :] <= t_seen[:, None])
    brute = seen.any(axis=0)
    assert brute.sum() > 10
    np.testing.assert_array_equal(known_2, known_1 | brute)
    scans = env.event_log.tables()["scans"]
    assert scans["revealed"][1] == brute.sum() and scans["scanned_instants"][1] == scanned.sum()
    # Nothing outside 500 km of the track at a scanned instant, and nothing before it appeared.
    revealed = np.flatnonzero(known_2 & ~known_1)
    assert np.all(ang[:, revealed].min(axis=0) * R_EARTH_M <= 500e3)


# ----------------------------------------------------------------------------- imaging and rewards
def test_image_pays_once_and_a_later_image_is_a_duplicate():
    # Two satellites on one track without communication: both scan until they know a common target
    # that both will see later; each then images it. The first image pays, the second is a duplicate.
    cfg = EnvConfig(constellation="string", n_satellites=2, target_rate_per_hour=3000.0, episode_orbits=1.5, comm="none")
    env = TipCueParallelEnv(cfg)
    obs, infos = env.reset(seed=7)
    sim, w = env.sim, env.sim.windows
    chosen, tried = None, set()

    def upcoming(s):
        return {int(w.target[r]): int(r) for r in sim.upcoming.rows(s, sim.t_s)}

    while env.agents and len(tried) < 2:
        actions = {}
        for a in [a for a in env.agents if infos[a]["needs_action"]]:
            s = int(a[-1])
            if chosen is None:
                u0, u1 = upcoming(0), upcoming(1)
                common = [j for j in u0 if j in u1 and min(w.t_open_s[u0[j]], w.t_open_s[u1[j]]) > sim.t_s + 100]
                chosen = min(common, key=lambda j: w.t_open_s[u0[j]]) if common else None
            slots = [int(w.target[r]) if r >= 0 else -1 for r in sim.observed_rows(s)]
            if chosen is not None and s not in tried and chosen in slots:
                actions[a] = slots.index(chosen)
                tried.add(s)
            else:
                actions[a] = SCAN
        obs, rew, term, trunc, infos = env.step(actions)
    while env.agents and len([i for i in env.event_log.images if i[2] == chosen]) < 2 and sim.actions.kind.any():
        obs, rew, term, trunc, infos = env.step({a: SCAN for a in env.agents if infos[a]["needs_action"]})
    assert chosen is not None, "the scenario needs a target both satellites can image"
    images = [i for i in env.event_log.images if i[2] == chosen]
    assert len(images) == 2, "both satellites should image the chosen target"
    (t_a, s_a, _, r_a, first_a), (t_b, s_b, _, r_b, first_b) = images
    assert t_a < t_b and {s_a, s_b} == {0, 1}
    prio = sim.targets.priority[chosen]
    assert first_a and r_a == pytest.approx(prio) and not first_b and r_b == 0.0
    assert sim.ledger.image_count[chosen] == 2
    m = env.metrics()
    assert m["total_images"] - m["unique_images"] >= 1


def test_image_is_taken_settled_inside_the_window():
    from scipy.spatial.transform import Rotation

    env = tipcue.parallel_env(n_satellites=3, target_rate_per_hour=1500.0, episode_orbits=0.6)
    sim = env.sim
    policy = GreedyPolicy()
    obs, infos = env.reset(seed=5)
    seen, checked = 0, 0
    while env.agents:
        obs, _, _, _, infos = env.step(_act(env, obs, infos, policy))
        rows = sim.log.images[seen:]
        seen = len(sim.log.images)
        for t_s, s, j, *_ in rows:  # images of this instant: the attitude is still that of the image
            assert t_s == sim.t_s
            s, j = int(s), int(j)
            # Boresight (+z body) from MuJoCo's quaternion by scipy, against the direction to the target.
            w, x, y, z = sim.attitude.quat_BN[s]
            boresight = Rotation.from_quat([x, y, z, w]).apply([0.0, 0.0, 1.0])
            r, _ = sim.ephemeris.at(t_s)
            th = sim.theta0_rad + OMEGA_EARTH_RAD_S * t_s
            g = sim.targets.r_ecef_m[j]
            los = np.array([math.cos(th) * g[0] - math.sin(th) * g[1], math.sin(th) * g[0] + math.cos(th) * g[1], g[2]]) - r[s]
            angle = math.degrees(math.acos(np.clip(boresight @ los / np.linalg.norm(los), -1.0, 1.0)))
            assert angle <= math.degrees(4 * math.atan(0.01)) + 1e-6  # |sigma_BR| <= 0.01: within 2.29 deg
            assert np.linalg.norm(sim.attitude.rate_error_B_rad_s[s]) <= 0.01 + 1e-12
            checked += 1
    images = env.event_log.tables()["images"]
    assert images.size > 10 and checked == images.size
    # Every image instant lies inside an access window of that pair (elevation >= 58 deg).
    from tipcue.orbit import elevation_rad

    r_eci, _ = sim.ephemeris.at_time_major(images["t_s"])
    r_sat = eci_to_ecef(r_eci[np.arange(images.size), images["sat"]], sim.theta0_rad + OMEGA_EARTH_RAD_S * images["t_s"])
    el = np.degrees(elevation_rad(r_sat, sim.targets.r_ecef_m[images["target"]]))
    assert np.all(el >= 58.0 - 1e-6)
    # And no image before its target appeared.
    assert np.all(images["t_s"] >= sim.targets.appear_time_s[images["target"]])


def test_rewards_sum_to_the_priorities_of_unique_images():
    env = tipcue.parallel_env(n_satellites=4, target_rate_per_hour=1000.0, episode_orbits=0.8, comm="none")
    trace, infos = _run_episode(env, GreedyPolicy(), seed=9)
    total = sum(sum(r.values()) for _, r, _, _ in trace)
    sim = env.sim
    imaged = sim.ledger.imaged
    assert imaged.sum() > 10
    assert total == pytest.approx(sim.targets.priority[imaged].sum(), rel=1e-12)
    assert env.metrics()["total_reward"] == pytest.approx(total, rel=1e-12)
    # Rewards arrive with images only.
    per_agent = {a: 0.0 for a in env.possible_agents}
    for _, r, _, _ in trace:
        for a, x in r.items():
            per_agent[a] += x
    paid = np.bincount(env.event_log.tables()["images"]["sat"], weights=env.event_log.tables()["images"]["reward"], minlength=4)
    np.testing.assert_allclose([per_agent[f"sat_{i}"] for i in range(4)], paid, rtol=1e-12)


# ----------------------------------------------------------------------------- communication
@pytest.mark.parametrize("comm", ["free", "none"])
def test_scanned_knowledge_reaches_the_others_within_50_s_only_with_comm(comm):
    env = tipcue.parallel_env(constellation="string", n_satellites=3, target_rate_per_hour=1e5,
                              episode_orbits=0.15, comm=comm)
    obs, infos = env.reset(seed=1)
    sim = env.sim
    # Satellite 0 scans; the others take masked image actions (1 s each) so time is sampled densely.
    t_done, revealed, checked = None, None, False
    known_before = sim.knowledge.known[0].copy()
    while env.agents and not checked:
        actions = {a: (SCAN if a == "sat_0" else 0) for a in env.agents if infos[a]["needs_action"]}
        obs, rew, term, trunc, infos = env.step(actions)
        if t_done is None and infos["sat_0"]["needs_action"]:
            new = sim.knowledge.known[0] & ~known_before
            known_before = sim.knowledge.known[0].copy()
            if new.any():
                t_done, revealed = sim.t_s, new
                assert not sim.knowledge.known[1:][:, revealed].any()  # not yet heard
        if t_done is not None and sim.t_s >= t_done + 50.0:
            heard = sim.knowledge.known[1:][:, revealed]
            assert heard.all() if comm == "free" else not heard.any()
            checked = True
    assert checked


def _known_after_scanning(t_end_s, **kwargs):
    """Every satellite scans back to back (a policy blind to knowledge, so the trajectories and scans
    are the same in every communication mode); K_s at ``t_end_s``."""
    env = tipcue.parallel_env(target_rate_per_hour=30000.0, episode_orbits=0.2, **kwargs)
    obs, infos = env.reset(seed=1)
    while env.agents and env.sim.t_s < t_end_s:
        obs, rew, term, trunc, infos = env.step({a: SCAN for a in env.agents if infos[a]["needs_action"]})
    return env.sim.knowledge.known.copy()


def test_range_comm_reaches_only_satellites_in_range_and_view():
    # Ring of 3: satellites 120 deg apart cannot see each other past the Earth: as if no comm.
    blocked = _known_after_scanning(600.0, n_satellites=3, comm="range", comm_range_km=20000.0)
    alone = _known_after_scanning(600.0, n_satellites=3, comm="none")
    np.testing.assert_array_equal(blocked, alone)
    # String of 3 (1,250 km between neighbours, 2,500 km end to end) with a 2,000 km range:
    # the middle one hears both, the ends only the middle (no relaying).
    kw = dict(constellation="string", n_satellites=3)
    none = _known_after_scanning(600.0, comm="none", **kw)
    ranged = _known_after_scanning(600.0, comm="range", comm_range_km=2000.0, **kw)
    free = _known_after_scanning(600.0, comm="free", **kw)
    assert np.all(none <= ranged) and np.all(ranged <= free)
    np.testing.assert_array_equal(ranged[1], free[1])
    assert (free[0] & ~ranged[0]).any() and (free[2] & ~ranged[2]).any()
    assert (ranged[0] & ~none[0]).any()


def test_nadir_start_points_every_boresight_at_nadir():
    env = tipcue.parallel_env(n_satellites=3, episode_orbits=0.05, target_rate_per_hour=100.0, initial_attitude="nadir")
    env.reset(seed=0)
    sim = env.sim
    r, _ = sim.ephemeris.at(0.0)
    nadir = -r / np.linalg.norm(r, axis=1, keepdims=True)
    np.testing.assert_allclose(np.sum(sim.attitude.boresight_eci * nadir, axis=1), 1.0, atol=1e-12)
    sim.attitude.point_nadir()
    assert sim.attitude.settled.all() and np.all(sim.attitude.attitude_error_deg < 1e-6)


def test_simultaneous_first_images_split_the_priority():
    # Two satellites 1e-6 deg apart (0.1 mm), both starting on nadir with still wheels: they fly the
    # same attitude, scan the same targets and, imaging the same target, take it at the same instant.
    cfg = EnvConfig(constellation="string", n_satellites=2, string_spacing_deg=1e-6, target_rate_per_hour=1e5,
                    episode_orbits=0.1, comm="none", initial_attitude="nadir", initial_wheel_speed_max_rpm=0.0,
                    randomize_geometry=False)  # a scene known to offer a shared target within 0.1 orbit
    env = TipCueParallelEnv(cfg)
    obs, infos = env.reset(seed=2)
    obs, rew, term, trunc, infos = env.step({"sat_0": SCAN, "sat_1": SCAN})
    assert infos["sat_0"]["needs_action"] and infos["sat_1"]["needs_action"]
    sim = env.sim
    np.testing.assert_array_equal(sim.knowledge.known[0], sim.knowledge.known[1])
    # Both always take their first upcoming target (the same one: their lists are identical).
    while not env.event_log.images:
        assert sim.windows.target[sim.observed_rows(0)[0]] == sim.windows.target[sim.observed_rows(1)[0]]
        actions = {a: 0 for a in env.agents if infos[a]["needs_action"]}
        assert len(actions) in (0, 2)
        obs, rew, term, trunc, infos = env.step(actions)
    (t0, s0, j0, r0, f0), (t1, s1, j1, r1, f1) = env.event_log.images[:2]
    target = j0
    assert j1 == target and t0 == t1 and {s0, s1} == {0, 1} and f0 and f1
    prio = sim.targets.priority[target]
    assert r0 == pytest.approx(prio / 2) and r1 == pytest.approx(prio / 2)
    assert rew["sat_0"] == pytest.approx(prio / 2) and rew["sat_1"] == pytest.approx(prio / 2)
    assert sim.ledger.total_reward == pytest.approx(prio)


def test_make_gym_env_sizes_the_peers_after_the_overrides():
    env = tipcue.make_gym_env(EnvConfig(n_satellites=3, episode_orbits=0.05), n_obs_targets=8)
    obs, info = env.reset(seed=0)
    assert obs.shape == (12 + 7 * 8,) and info["action_mask"].shape == (9,)
    done = False
    while not done:  # the greedy peers decide on 8-slot observations
        _, _, _, done, _ = env.step(8)
    with pytest.raises(ValueError, match="EnvConfig"):
        tipcue.make_gym_env({"n_satellites": 3}, n_obs_targets=8)


def test_fused_action_queries_match_the_per_kind_queries():
    """ActionTable.instant_flags and plan_advance (one compiled pass) against the table's own
    per-kind numpy queries and a plain min over k_end, on random tables of every kind."""
    from tipcue.env.actions import (
        IMAGES_NOW, MASKED_ENDS, NEVER, SCAN_ACTIVE, SCAN_ENDS, WINDOW_CLOSED, ActionTable, ScanPhases,
    )

    rng = np.random.default_rng(7)
    phases = ScanPhases(warmup_k=4, active_k=9, processing_k=4)
    n = 12
    for trial in range(300):
        table = ActionTable(n, phases)
        k_now = int(rng.integers(0, 40))
        for s in range(n):
            kind = rng.integers(0, 4)
            k0 = int(rng.integers(0, 40))
            if kind == 1:
                table.start_scan(s, k0)
            elif kind == 2:
                k_open = k0 + int(rng.integers(0, 6))
                table.start_image(s, k0, int(rng.integers(0, 50)), k_open, k_open + int(rng.integers(0, 8)))
            elif kind == 3:
                table.start_masked(s, k0)
        settled = rng.random(n) < 0.5
        flags = np.zeros(n, dtype=np.uint8)
        any_flag = table.instant_flags(k_now, settled, flags)
        want = {
            IMAGES_NOW: table.imaging_window_open(k_now) & settled,
            SCAN_ACTIVE: table.scan_active(k_now),
            SCAN_ENDS: table.scans_ending(k_now),
            WINDOW_CLOSED: table.windows_closed(k_now),
            MASKED_ENDS: table.masked_ending(k_now),
        }
        for bit, mask in want.items():
            np.testing.assert_array_equal((flags & bit) != 0, mask, err_msg=f"trial {trial}, bit {bit}")
        assert any_flag == int(np.bitwise_or.reduce(flags))
        k_cap = int(rng.integers(k_now + 1, k_now + 60))
        stop_from = np.zeros(n, dtype=np.int64)
        nxt, record = table.plan_advance(k_now, k_cap, stop_from, -7)
        later = [int(e) for e in table.k_end if k_now < e < NEVER]
        assert nxt == min(later + [k_cap]) == min(table.next_end_after(k_now), k_cap)
        watch_from = table.watch_from(k_now)
        np.testing.assert_array_equal(stop_from, np.where(watch_from == NEVER, -7, watch_from - k_now))
        assert record == any(table.scan_active(kk).any() for kk in range(k_now + 1, nxt + 1))
        for s in range(n):  # watch_from by its definition, row by row
            waiting = table.kind[s] == 2 and table.k_open[s] <= table.k_last[s]
            assert watch_from[s] == (max(table.k_open[s], k_now + 1) if waiting else NEVER)
