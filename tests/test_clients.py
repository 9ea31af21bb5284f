"""tipcue with the third-party clients users bring (all real, installed by the test extra): copies
(pickle, deepcopy), TorchRL's PettingZooWrapper, Gymnasium wrappers, SB3 / sb3-contrib, SuperSuit."""

from __future__ import annotations

import copy
import gc
import pickle
import warnings

import gymnasium
import numpy as np
import pytest

import tipcue
from tipcue.env import ObservationOnlyParallelEnv
from tipcue.policies import make_policy

SMALL = dict(n_satellites=3, episode_orbits=0.25, target_rate_per_hour=1000.0)


def _play(env, policy, obs, infos, max_steps=None):
    """Step a parallel env with ``policy`` from (obs, infos); returns (rewards per step, obs, infos)."""
    rewards, steps = [], 0
    while env.agents and (max_steps is None or steps < max_steps):
        need = [a for a in env.agents if infos[a]["needs_action"]]
        acts = policy(np.stack([obs[a]["observation"] for a in need]),
                      {"action_mask": np.stack([obs[a]["action_mask"] for a in need])}) if need else []
        obs, rew, _, _, infos = env.step(dict(zip(need, (int(x) for x in acts))))
        rewards.append([rew[a] for a in env.possible_agents])
        steps += 1
    return rewards, obs, infos


def _tables(env):
    return {k: v.tolist() for k, v in env.event_log.tables().items()}


@pytest.fixture(scope="module")
def reference_episode():
    """A whole fresh episode: per-step rewards and the event log."""
    env = tipcue.parallel_env(**SMALL)
    obs, infos = env.reset(seed=5)
    rewards, _, _ = _play(env, make_policy("greedy"), obs, infos)
    assert sum(map(sum, rewards)) > 0
    return rewards, _tables(env)


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
@pytest.mark.parametrize("when", ["before_reset", "mid_episode"])
def test_a_copy_is_independent_and_continues_the_same_episode(reference_episode, how, when):
    ref_rewards, ref_log = reference_episode
    dup = (lambda e: pickle.loads(pickle.dumps(e))) if how == "pickle" else copy.deepcopy
    policy = make_policy("greedy")
    original = tipcue.parallel_env(**SMALL)
    if when == "before_reset":
        env = dup(original)
        del original
        gc.collect()  # the copy must not lean on the original's MuJoCo memory
        obs, infos = env.reset(seed=5)
        head = []
    else:
        obs, infos = original.reset(seed=5)
        head, obs, infos = _play(original, policy, obs, infos, max_steps=25)
        env = dup(original)
        # The original plays on (another policy): the copy must not see any of it.
        _play(original, make_policy("random", seed=1), obs, infos)
        del original
        gc.collect()
    tail, _, _ = _play(env, policy, obs, infos)
    assert head + tail == ref_rewards
    assert _tables(env) == ref_log


def test_the_gym_view_copies_mid_episode():
    def run(env, seed, steps=None):
        total, n, done = 0.0, 0, False
        while not done and (steps is None or n < steps):
            mask = env.action_masks()
            _, r, _, done, _ = env.step(int(np.flatnonzero(mask)[0]))
            total, n = total + r, n + 1
        return total, done

    fresh = tipcue.make_gym_env(**SMALL)
    fresh.reset(seed=2)
    ref, _ = run(fresh, 2)
    env = tipcue.make_gym_env(**SMALL)
    env.reset(seed=2)
    head, _ = run(env, 2, steps=10)
    clone = pickle.loads(pickle.dumps(env))
    del env
    gc.collect()
    tail, done = run(clone, 2)
    assert done and head + tail == pytest.approx(ref, rel=0, abs=0)


def test_the_torchrl_adapter_env_deepcopies_mid_episode():
    import torch

    from tipcue.rl.adapter import AsyncMultiAgentEnv

    def run(env, td, steps):
        out = []
        for _ in range(steps):
            td = td.clone()
            td["agents", "action"] = torch.full((3,), 32, dtype=torch.int64)  # everyone scans
            td = env.step(td)["next"]
            out.append(td["agents", "reward"].clone())
        return out, td

    ref_env = AsyncMultiAgentEnv(tipcue.parallel_env(**SMALL))
    ref, _ = run(ref_env, ref_env.reset(seed=3), 8)
    env = AsyncMultiAgentEnv(tipcue.parallel_env(**SMALL))
    head, td = run(env, env.reset(seed=3), 3)
    clone = copy.deepcopy(env)
    del env
    gc.collect()
    tail, _ = run(clone, td, 5)
    assert all(torch.equal(a, b) for a, b in zip(head + tail, ref))


# ---------------------------------------------------------------------- TorchRL PettingZooWrapper
@pytest.mark.parametrize("use_mask", [True, False])
@pytest.mark.parametrize("group_map", ["default", "one_per_agent", "custom"])
def test_torchrl_pettingzoo_wrapper_plays_whole_episodes(use_mask, group_map):
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper
    from torchrl.envs.utils import MarlGroupMapType, check_env_specs

    kw = {"default": {}, "one_per_agent": {"group_map": MarlGroupMapType.ONE_GROUP_PER_AGENT},
          "custom": {"group_map": {"leader": ["sat_0"], "followers": ["sat_1", "sat_2"]}}}[group_map]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # TorchRL's "tested with PettingZoo 1.24.3" notice
        env = PettingZooWrapper(env=tipcue.parallel_env(n_satellites=3, episode_orbits=0.2), use_mask=use_mask, **kw)
    check_env_specs(env, seed=0)
    td = env.rollout(100_000, break_when_any_done=True)
    assert bool(td["next", "done"][-1]) and not bool(td["next", "done"][:-1].any())  # to the episode's end
    decided = 0
    for group in env.group_map:
        assert td[group, "action_mask"].shape[-1] == 33
        needs = td[group, "info", "needs_action"].bool()  # who decides at each step (the async contract)
        decided += int(needs.sum())
        # A busy agent's mask entry is whatever its last observation said; the deciding ones are legal.
        taken = td[group, "action"]
        legal = td[group, "action_mask"].gather(-1, taken.unsqueeze(-1)).squeeze(-1)
        assert bool(legal[needs].all())
    assert decided >= 3  # everyone decides at t = 0, and more later


# ---------------------------------------------------------------------- Gymnasium, SB3, SuperSuit
def test_gymnasium_make_reaches_the_mask_through_its_wrappers():
    env = gymnasium.make(tipcue.GYM_ENV_ID, **SMALL)
    obs, info = env.reset(seed=0)
    mask = env.get_wrapper_attr("action_masks")()
    assert mask.dtype == bool and mask.shape == (33,) and mask[-1]
    assert np.array_equal(mask, info["action_mask"].astype(bool))
    done = False
    while not done:
        _, _, _, done, info = env.step(32)
    assert info["episode_metrics"] == env.get_wrapper_attr("metrics")()


@pytest.mark.slow  # SB3's checker and a MaskablePPO learn call
def test_sb3_check_env_and_maskable_ppo_steps():
    from sb3_contrib import MaskablePPO
    from stable_baselines3.common.env_checker import check_env

    env = tipcue.make_gym_env(**SMALL)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # check_env's notes on unbounded Box observations
        check_env(env)
    model = MaskablePPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=192)
    assert model.num_timesteps >= 192


def test_supersuit_parameter_sharing_vector_env_steps():
    import supersuit as ss

    env = ObservationOnlyParallelEnv(tipcue.parallel_env(**SMALL))
    vec = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(env), 2, num_cpus=0, base_class="stable_baselines3")
    obs = vec.reset()
    assert obs.shape == (6, 236) and obs.dtype == np.float32
    total = 0.0
    for _ in range(40):
        obs, rew, done, info = vec.step(np.full(vec.num_envs, 32))
        total += float(rew.sum())
        assert {"needs_action", "dt", "t", "action_mask"} <= set(info[0])
    assert np.isfinite(total)
    vec.close()


def test_observation_only_view_keeps_the_episode():
    plain = tipcue.parallel_env(**SMALL)
    view = ObservationOnlyParallelEnv(tipcue.parallel_env(**SMALL))
    obs_p, infos_p = plain.reset(seed=4)
    obs_v, infos_v = view.reset(seed=4)
    policy = make_policy("greedy")
    while plain.agents:
        for a in plain.possible_agents:
            assert np.array_equal(obs_v[a], obs_p[a]["observation"])
            assert np.array_equal(infos_v[a]["action_mask"], obs_p[a]["action_mask"])
        need = [a for a in plain.agents if infos_p[a]["needs_action"]]
        acts = policy(np.stack([obs_p[a]["observation"] for a in need]),
                      {"action_mask": np.stack([obs_p[a]["action_mask"] for a in need])})
        actions = dict(zip(need, (int(x) for x in acts)))
        obs_p, rp, _, _, infos_p = plain.step(actions)
        obs_v, rv, _, _, infos_v = view.step(actions)
        assert rp == rv
    assert view.metrics() == plain.metrics()
    assert view.observation_space("sat_0").shape == (236,)
    with pytest.raises(ValueError, match="tipcue parallel env"):
        ObservationOnlyParallelEnv(view)


# ---------------------------------------------------------------------- video at a steady simulated rate
def test_rgb_array_list_draws_a_steady_rate_without_changing_the_episode():
    from tipcue.rollout import run_episode

    cfg = dict(n_satellites=3, episode_orbits=0.1, target_rate_per_hour=1000.0)
    plain = tipcue.parallel_env(**cfg)
    run_episode(plain, make_policy("greedy"), seed=1)
    drawn = tipcue.parallel_env(**cfg, render_mode="rgb_array_list", render_interval_s=20.0)
    drawn.render_options.update(width=64, height=48)
    run_episode(drawn, make_policy("greedy"), seed=1)
    frames = drawn.render()
    assert len(frames) == drawn.sim.k_final // 20 + 1  # t = 0, 20, 40, ... s whatever the steps were
    assert all(f.shape == (48, 64, 3) and f.dtype == np.uint8 for f in frames)
    assert not np.array_equal(frames[0], frames[-1])
    assert drawn.render() == []  # handed out once
    a, b = plain.event_log.tables(), drawn.event_log.tables()
    assert all(np.array_equal(a[k], b[k]) for k in a)
    with pytest.raises(ValueError, match="render_interval_s"):
        tipcue.EnvConfig(render_interval_s=2.5)  # not a whole number of 1 s control periods


def test_record_video_writes_a_playable_steady_rate_file(tmp_path):
    import imageio.v3 as iio

    from tipcue.render import RecordVideo

    env = RecordVideo(tipcue.make_gym_env(n_satellites=2, episode_orbits=0.1, render_mode="rgb_array_list",
                                          render_interval_s=20.0), str(tmp_path), episode_trigger=lambda e: True)
    env.unwrapped.parallel.render_options.update(width=64, height=48)
    env.reset(seed=0)
    done, steps = False, 0
    while not done:
        _, _, _, done, _ = env.step(32)  # scans: 180 s per step
        steps += 1
    env.close()
    (video,) = tmp_path.glob("*.mp4")
    frames = iio.imread(video)
    n_expected = env.unwrapped.parallel.sim.k_final // 20 + 1
    assert frames.shape[1:] == (48, 64, 3)
    assert frames.shape[0] >= n_expected - 1 > 3 * steps  # many frames per decision (moviepy may drop the last)


# ---------------------------------------------------------------------- PettingZoo's own tests, Gymnasium vector envs
def test_pettingzoo_seed_and_aec_tests():
    from pettingzoo.test import api_test, parallel_seed_test
    from pettingzoo.utils.conversions import parallel_to_aec

    parallel_seed_test(lambda: tipcue.parallel_env(n_satellites=2, episode_orbits=0.05), num_cycles=50)
    api_test(parallel_to_aec(tipcue.parallel_env(n_satellites=2, episode_orbits=0.05)), num_cycles=60)


@pytest.mark.slow
def test_gymnasium_vector_envs_and_common_wrappers():
    from gymnasium.wrappers import ClipReward, NormalizeObservation, RecordEpisodeStatistics, TimeLimit

    def make():
        env = gymnasium.make(tipcue.GYM_ENV_ID, n_satellites=2, episode_orbits=0.1)
        return ClipReward(NormalizeObservation(RecordEpisodeStatistics(TimeLimit(env, 500))), 0.0, 1.0)

    for vec_cls in (gymnasium.vector.SyncVectorEnv, gymnasium.vector.AsyncVectorEnv):
        vec = vec_cls([make, make])
        obs, _ = vec.reset(seed=[0, 1])
        assert obs.shape == (2, 236) and not np.array_equal(obs[0], obs[1])
        finished = 0
        for _ in range(60):
            obs, rew, term, trunc, info = vec.step(np.full(2, 32))
            finished += int(np.sum(term | trunc))
            assert np.all((rew >= 0) & (rew <= 1))
        assert finished >= 2  # both reached the episode's end (then autoreset)
        vec.close()
