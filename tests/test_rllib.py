"""tipcue.rllib with the real RLlib (new API stack): the adapter's bookkeeping against the PettingZoo
env, and PPO training one iteration with action masking. Skipped only where RLlib is not installed
(``pip install 'tipcue[rllib]'``)."""

from __future__ import annotations

import numpy as np
import pytest

import tipcue
from tipcue.policies import make_policy

pytestmark = pytest.mark.slow  # importing RLlib alone takes seconds

N = 8
ENV = dict(n_satellites=3, episode_orbits=0.2, target_rate_per_hour=3000.0, n_obs_targets=N)


@pytest.fixture(scope="module")
def rllib():
    pytest.importorskip("ray.rllib", reason="RLlib is not installed: pip install 'tipcue[rllib]'")
    import tipcue.rllib

    return tipcue.rllib


def test_only_deciding_agents_appear_and_no_reward_is_lost(rllib):
    adapter = rllib.TipCueMultiAgentEnv(ENV)
    plain = tipcue.parallel_env(**ENV)
    policy = make_policy("greedy", N)
    obs_r, infos_r = adapter.reset(seed=4)
    obs_p, infos_p = plain.reset(seed=4)
    since_decision = dict.fromkeys(plain.possible_agents, 0.0)  # each agent's rewards since it last decided
    returns_r = dict.fromkeys(plain.possible_agents, 0.0)
    n_steps, n_partial = 0, 0
    while True:
        deciding = [a for a in plain.possible_agents if infos_p[a]["needs_action"]]
        present = deciding if plain.agents else plain.possible_agents
        assert sorted(obs_r) == sorted(present) == sorted(infos_r)
        n_partial += len(present) < len(plain.possible_agents)
        for a in present:
            assert adapter.observation_spaces[a].contains(obs_r[a])
            assert np.array_equal(obs_r[a]["observations"], obs_p[a]["observation"])
            assert np.array_equal(obs_r[a]["action_mask"], obs_p[a]["action_mask"].astype(np.float32))
        if not plain.agents:
            break
        acts = policy(np.stack([obs_r[a]["observations"] for a in deciding]),
                      {"action_mask": np.stack([obs_r[a]["action_mask"] for a in deciding])})
        actions = dict(zip(deciding, (int(x) for x in acts)))
        obs_r, rew_r, term_r, trunc_r, infos_r = adapter.step(actions)
        obs_p, rew_p, _, trunc_p, infos_p = plain.step(actions)
        n_steps += 1
        for a, r in rew_p.items():
            since_decision[a] += r
        assert sorted(rew_r) == sorted(obs_r)  # a reward comes with the agent's next observation
        for a, r in rew_r.items():
            assert r == pytest.approx(since_decision[a], rel=1e-12, abs=0.0)
            since_decision[a] = 0.0
            returns_r[a] += r
        assert term_r == {"__all__": False}
        assert trunc_r["__all__"] == all(trunc_p.values())
    assert all(v == 0.0 for v in since_decision.values())  # everything handed out by the episode's end
    episode_return = plain.metrics()["total_reward"]
    assert sum(returns_r.values()) == pytest.approx(episode_return, rel=1e-12) and episode_return > 0
    assert n_steps > 10 and n_partial > 5  # asynchronous: most steps have some agent busy


@pytest.fixture(scope="module")
def local_ray():
    import ray

    # address="local": a new one-node Ray of our own, never a cluster another process left running here.
    ray.init(address="local", num_cpus=1, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield
    ray.shutdown()


def test_ppo_trains_one_iteration_with_action_masking(rllib, local_ray):
    import torch

    config = (
        rllib.ppo_config(ENV, hidden=(32,))
        .env_runners(num_env_runners=0, num_envs_per_env_runner=1)
        .learners(num_learners=0)
        .training(train_batch_size_per_learner=256, minibatch_size=128, num_epochs=1)
        .debugging(seed=0)
    )
    algo = config.build_algo()
    try:
        module = algo.get_module(rllib.SHARED_MODULE)
        before = [p.detach().clone() for p in module.parameters()]
        result = algo.train()
        sampled = result["env_runners"]["num_env_steps_sampled"]
        assert sampled >= 256
        stats = result["learners"][rllib.SHARED_MODULE]
        assert np.isfinite(stats["total_loss"])
        assert any(not torch.equal(a, b) for a, b in zip(before, module.parameters()))  # it learned
        # Every action the masked module took was legal, in episodes sampled after the update.
        episodes = algo.env_runner.sample(num_episodes=2, random_actions=False)
        n_checked, n_illegal_options = 0, 0
        for episode in episodes:
            for agent_episode in episode.agent_episodes.values():
                masks = np.asarray(agent_episode.get_observations()["action_mask"])[:-1]  # the last one has no action
                actions = np.asarray(agent_episode.get_actions())
                assert masks.shape[0] == actions.shape[0]
                assert np.all(masks[np.arange(actions.size), actions] == 1.0)
                n_checked += actions.size
                n_illegal_options += int((masks == 0).sum())
        assert n_checked > 20 and n_illegal_options > n_checked  # unmasked sampling would have hit some
    finally:
        algo.stop()
