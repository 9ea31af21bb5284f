"""Baseline policies and the policy registry: the action mask, the async contract, greedy > random,
the oracle as an upper bound, and the oracle knowledge mode against the targets' appearance times."""

import numpy as np
import references
import pytest

import tipcue
from tipcue.env import EnvConfig, ObsLayout
from tipcue.policies import (
    GreedyPolicy,
    OraclePolicy,
    RandomPolicy,
    ScanWhenFewPolicy,
    available_policies,
    config_for,
    make_policy,
    policy_env_overrides,
    register_loader,
    register_policy,
    unregister,
)

N = 32
BASELINES = ["random", "scan", "greedy", "greedy-priority", "scan-when-few", "oracle"]


def _play(env, policy, seed, check=None):
    """A plain PettingZoo loop: only the deciding agents get actions; returns the final metrics."""
    obs, infos = env.reset(seed=seed)
    while env.agents:
        need = [a for a in env.agents if infos[a]["needs_action"]]
        actions = {}
        if need:
            o = np.stack([obs[a]["observation"] for a in need])
            m = np.stack([obs[a]["action_mask"] for a in need])
            acts = policy(o, {"action_mask": m})
            if check is not None:
                check(o, m, acts)
            actions = dict(zip(need, (int(x) for x in acts)))
        obs, rew, term, trunc, infos = env.step(actions)
    return env.metrics()


def _episode_reward(policy_name, seed=0, n_satellites=6, orbits=1.0, rate=1000.0, comm="free"):
    cfg = EnvConfig(n_satellites=n_satellites, target_rate_per_hour=rate, episode_orbits=orbits, comm=comm)
    policy = make_policy(policy_name, N, seed=seed)
    env = tipcue.parallel_env(config_for(policy_name, cfg))
    return _play(env, policy, seed)


# ----------------------------------------------------------------------------- mask and async contract
@pytest.mark.parametrize("name", BASELINES)
def test_each_baseline_obeys_the_mask_and_the_async_contract(name):
    cfg = config_for(name, EnvConfig(constellation="string", n_satellites=4, target_rate_per_hour=3000.0,
                                     episode_orbits=0.35))
    env = tipcue.parallel_env(cfg)
    policy = make_policy(name, N, seed=3)
    batch_sizes = set()

    def check(obs, mask, acts):
        acts = np.asarray(acts)
        assert acts.shape == (obs.shape[0],) and np.issubdtype(acts.dtype, np.integer)
        assert np.all(mask[np.arange(acts.size), acts] == 1), "picked a masked action"
        batch_sizes.add(obs.shape[0])

    m = _play(env, policy, seed=2, check=check)
    assert m["failed_actions"]["masked"] == 0
    assert m["decisions"] > 4
    assert 4 in batch_sizes  # everyone decides at t = 0; later batches are the satellites whose action ended
    if name not in ("scan",):
        assert min(batch_sizes) < 4
    assert m["unique_images"] > 0 or name in ("scan", "random")


@pytest.mark.parametrize("name", ["greedy", "greedy-priority", "scan-when-few", "oracle", "scan"])
def test_deterministic_baselines_decide_each_satellite_on_its_own_observation(name):
    """Batching is only for speed: a satellite's action does not depend on who decides with it."""
    env = tipcue.parallel_env(n_satellites=6, target_rate_per_hour=3000.0, episode_orbits=1.0, observe_all=True,
                              knowledge="oracle")
    obs, infos = env.reset(seed=5)
    greedy = GreedyPolicy()
    while env.sim.t_s < 1500.0:  # play a while so that the upcoming lists fill up
        need = [a for a in env.agents if infos[a]["needs_action"]]
        acts = greedy(np.stack([obs[a]["observation"] for a in need]),
                      {"action_mask": np.stack([obs[a]["action_mask"] for a in need])}) if need else []
        obs, _, _, _, infos = env.step(dict(zip(need, (int(x) for x in acts))))
    o = np.stack([obs[a]["observation"] for a in env.agents])
    m = np.stack([obs[a]["action_mask"] for a in env.agents])
    assert m[:, :N].sum() > 10
    policy = make_policy(name, N)
    together = policy(o, {"action_mask": m})
    alone = [int(policy(o[i:i + 1], {"action_mask": m[i:i + 1]})[0]) for i in range(6)]
    assert together.tolist() == alone
    assert policy(o[::-1], {"action_mask": m[::-1]}).tolist() == together[::-1].tolist()


def test_policies_scan_when_every_image_slot_is_masked_and_reject_bad_masks():
    obs = np.zeros((3, 12 + 7 * N), dtype=np.float32)
    mask = np.zeros((3, N + 1), dtype=np.int8)
    mask[:, N] = 1
    for name in BASELINES:
        assert make_policy(name, N, seed=0)(obs, {"action_mask": mask}).tolist() == [N] * 3
        with pytest.raises(ValueError, match="action_mask"):
            make_policy(name, N, seed=0)(obs, {"action_mask": mask[:, :N]})


def test_greedy_rule_on_hand_made_observations():
    """Rate score: priority per second of commitment, among targets reachable within the horizon."""
    lay = ObsLayout(4)
    obs = np.zeros((1, lay.size), dtype=np.float32)
    obs[0, lay.priority] = [0.9, 0.5, 1.0, 0.8]
    obs[0, lay.pointing_error] = np.radians([50.0, 2.0, 2.0, 2.0]) / np.pi
    obs[0, lay.window_open] = [0.0, 0.0, 0.5, 0.0]      # target 2 opens in 500 s: beyond the 120 s horizon
    obs[0, lay.window_close] = [0.3, 0.3, 0.6, 0.01]    # target 3 closes in 10 s: before the slew ends
    mask = np.ones((1, 5), dtype=np.int8)
    # Slews: 15 + 1.2 * 50 = 75 s for target 0, 17.4 s for targets 1-3.
    # Rate scores: 0.9 / 105 = 0.0086 < 0.5 / 47.4 = 0.0105: the nearby target 1.
    assert GreedyPolicy(4)(obs, {"action_mask": mask}).tolist() == [1]
    # Highest priority first (the first version's rule): target 0 within 120 s ...
    assert GreedyPolicy(4, score="priority")(obs, {"action_mask": mask}).tolist() == [0]
    # ... and target 2 (priority 1.0, imageable at 500 s) with the first version's 600 s horizon.
    assert GreedyPolicy(4, score="priority", horizon_s=600)(obs, {"action_mask": mask}).tolist() == [2]
    assert make_policy("greedy-priority", 4)(obs, {"action_mask": mask}).tolist() == [2]
    mask[0, 1] = 0
    assert GreedyPolicy(4)(obs, {"action_mask": mask}).tolist() == [0]
    # Scan-when-few: 3 known upcoming targets < k = 4 -> scan; k = 3 -> greedy.
    assert ScanWhenFewPolicy(4, k=4)(obs, {"action_mask": mask}).tolist() == [4]
    assert ScanWhenFewPolicy(4, k=3)(obs, {"action_mask": mask}).tolist() == [0]
    assert ScanWhenFewPolicy(4, k=1)(obs, {"action_mask": mask}).tolist() == GreedyPolicy(4)(obs, {"action_mask": mask}).tolist()


def test_policy_parameters_are_validated():
    with pytest.raises(ValueError, match="horizon_s"):
        GreedyPolicy(horizon_s=-1.0)
    with pytest.raises(ValueError, match="score"):
        GreedyPolicy(score="best")
    with pytest.raises(ValueError, match=r"k must be an int in \[1, 32\]"):
        ScanWhenFewPolicy(k=0)
    with pytest.raises(ValueError, match=r"k must be an int in \[1, 32\]"):
        ScanWhenFewPolicy(k=33)
    with pytest.raises(ValueError, match="n_obs_targets"):
        RandomPolicy(0)


# ----------------------------------------------------------------------------- performance orderings
def test_greedy_beats_random_at_six_satellites():
    greedy = _episode_reward("greedy", seed=0)
    random = _episode_reward("random", seed=0)
    assert greedy["total_reward"] > 1.3 * random["total_reward"]
    assert greedy["imaged_pct"] > random["imaged_pct"]


def test_oracle_is_an_upper_bound_of_greedy_on_the_same_seed():
    for seed, comm in ((0, "free"), (1, "none")):
        greedy = _episode_reward("greedy", seed=seed, comm=comm)
        oracle = _episode_reward("oracle", seed=seed, comm=comm)
        assert oracle["total_reward"] > greedy["total_reward"]
        assert oracle["imaged_pct"] > greedy["imaged_pct"]
        assert oracle["known_pct"] == 100.0 and oracle["n_targets"] == greedy["n_targets"]


# ----------------------------------------------------------------------------- oracle knowledge
def _reference_upcoming(sim, s):
    return references.upcoming_rows(sim, s, N)


@pytest.mark.parametrize("comm", ["free", "none"])
def test_oracle_mode_every_appeared_target_is_known_to_every_satellite(comm):
    env = tipcue.parallel_env(n_satellites=3, target_rate_per_hour=3000.0, episode_orbits=0.7, knowledge="oracle",
                              comm=comm)
    obs, infos = env.reset(seed=7)
    sim = env.sim
    appear = sim.targets.appear_time_s
    policy = RandomPolicy(N, seed=1)  # random: many decisions, and targets imaged by others
    checked = 0
    while env.agents:
        t = sim.t_s
        appeared = appear <= t
        assert sim.knowledge.known[:, appeared].all()
        assert not sim.knowledge.known[:, ~appeared].any()
        np.testing.assert_array_equal(sim.first_reveal_s[appeared], appear[appeared])
        need = [a for a in env.agents if infos[a]["needs_action"]]
        for a in need:  # what a deciding satellite sees is its known, not-imaged, upcoming targets
            s = env.possible_agents.index(a)
            got = sim.observed_rows(s)[sim.observed_rows(s) >= 0].tolist()
            assert got == _reference_upcoming(sim, s)
            checked += 1
        acts = policy(np.stack([obs[a]["observation"] for a in need]),
                      {"action_mask": np.stack([obs[a]["action_mask"] for a in need])}) if need else []
        obs, _, _, _, infos = env.step(dict(zip(need, (int(x) for x in acts))))
    assert checked > 20
    m = env.metrics()
    assert m["known_pct"] == 100.0 and m["unique_images"] > 0
    assert all(x == -1 for x in m["scanner"])  # nobody had to scan anything
    tables = env.event_log.tables()
    assert tables["scans"]["new"].sum() == 0  # scans reveal nothing new to an oracle


def test_scan_knowledge_is_unchanged_by_the_oracle_code():
    env = tipcue.parallel_env(n_satellites=3, target_rate_per_hour=3000.0, episode_orbits=0.2)
    env.reset(seed=7)
    assert not env.sim.knowledge.known.any()  # nothing is known before a scan


# ----------------------------------------------------------------------------- registry
def test_registry_names_and_environment_needs():
    names = available_policies()
    for name in BASELINES:
        assert name in names
    assert isinstance(make_policy("oracle"), OraclePolicy)
    assert policy_env_overrides("oracle") == {"knowledge": "oracle"}
    assert policy_env_overrides("greedy") == {}
    assert config_for("oracle", EnvConfig()).knowledge == "oracle"
    assert config_for("greedy", EnvConfig()).knowledge == "scan"
    with pytest.raises(ValueError, match="unknown policy 'gredy'"):
        make_policy("gredy")
    with pytest.raises(ValueError, match="no loader for policy prefix 'weights'"):
        make_policy("weights:/x")


def test_checkpoint_names_plug_in_through_a_loader():
    calls = []

    class Loaded:
        env_overrides = {"observe_all": True}

        def __call__(self, obs, info):
            return np.full(len(obs), N, dtype=np.int64)

    def loader(path, n_obs_targets, seed):
        calls.append((path, n_obs_targets, seed))
        return Loaded()

    register_loader("checkpoint", loader, replace=True)
    try:
        policy = make_policy("checkpoint:runs/ring6/model.pt", N, seed=4)
        assert calls == [("runs/ring6/model.pt", N, 4)]
        assert policy_env_overrides("checkpoint:runs/ring6/model.pt", policy) == {"observe_all": True}
        env = tipcue.parallel_env(config_for("checkpoint:x", EnvConfig(n_satellites=2, episode_orbits=0.05), policy))
        assert env.config.observe_all
        m = _play(env, policy, seed=0)
        assert m["scan_fraction"] > 0.9
        with pytest.raises(ValueError, match="already registered"):
            register_loader("checkpoint", loader)
    finally:
        unregister("checkpoint")


def test_registering_a_policy_variant():
    register_policy("scan-when-few-16", lambda n, seed, **o: ScanWhenFewPolicy(n, k=16, **o))
    try:
        assert make_policy("scan-when-few-16").k == 16
        with pytest.raises(ValueError, match="already registered"):
            register_policy("scan-when-few-16", lambda n, seed: None)
        with pytest.raises(ValueError, match="no ':'"):
            register_policy("bad:name", lambda n, seed: None)
    finally:
        unregister("scan-when-few-16")
