"""Behaviour cloning (tipcue.rl.bc) and PPO's --init-from: the clone reproduces the teacher on
held-out decisions well beyond chance; the returns follow the semi-MDP recursion of a plain loop."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tipcue.policies import make_policy
from tipcue.rl import checkpoint as ckpt
from tipcue.rl.bc import clone, collect_teacher_data, save_cloned
from tipcue.rl.config import make_config
from tipcue.rl.ppo import PPOTrainer, env_options

ENV = dict(constellation="ring", n_satellites=3, target_rate_per_hour=1000.0, comm="free", episode_orbits=1.0,
           n_obs_targets=8)


@pytest.fixture(scope="module")
def data(greedy_teacher_data):
    """6 greedy episodes (seeds 3-8), collected once for this file and tests/test_rl_slots.py."""
    return greedy_teacher_data(ENV)


def test_teacher_data_records_every_decision_and_semi_mdp_returns(data):
    assert data.n > 100 and data.obs.shape == (data.n, 12 + 7 * 8) and data.mask.shape == (data.n, 9)
    assert np.all(data.mask[np.arange(data.n), data.action])  # the teacher only picks legal actions
    # Returns against a plain replay: replay episode 0 and rebuild each agent's (reward, dt) chain.
    import tipcue

    env = tipcue.parallel_env(**ENV)
    teacher = make_policy("greedy", 8)
    obs, infos = env.reset(seed=3)
    chains = {a: [] for a in env.possible_agents}  # [reward, dt] per decision
    while env.agents:
        need = [a for a in env.possible_agents if infos[a]["needs_action"]]
        for a in need:
            if chains[a]:
                chains[a][-1][1] = infos[a]["dt"]
            chains[a].append([0.0, None])
        acts = teacher(np.stack([obs[a]["observation"] for a in need]),
                       {"action_mask": np.stack([obs[a]["action_mask"] for a in need])}) if need else []
        obs, rew, _, _, infos = env.step(dict(zip(need, (int(x) for x in acts))))
        for a in env.possible_agents:
            if chains[a]:
                chains[a][-1][0] += rew[a]
    expected = []
    for a in env.possible_agents:
        chains[a][-1][1] = infos[a]["dt"]
        g, out = 0.0, []
        for r, dt in reversed(chains[a]):
            g = 0.995**dt * (r + g)
            out.append(g)
        expected += out
    got = data.ret[data.episode == 0]
    assert got.size == len(expected)
    np.testing.assert_allclose(np.sort(got), np.sort(np.asarray(expected, dtype=np.float32)), rtol=1e-5, atol=1e-6)
    assert data.episode_rewards[0] == pytest.approx(sum(sum(r for r, _ in chains[a]) for a in chains), rel=1e-9)


@pytest.mark.slow  # 40 epochs
def test_clone_reproduces_the_teacher_beyond_chance(data, behaviour_clone):
    # the same clone is tests/test_rl_slots.py's MLP reference (made once)
    model, report = behaviour_clone(data, hidden=(64, 64), epochs=40, lr=3e-3, minibatch_size=256, seed=0)
    # on held-out episodes' decisions with a real choice (>= 2 legal actions)
    assert report.heldout_contested_n > 20, report
    assert report.heldout_contested_accuracy > report.heldout_contested_chance + 0.3, report
    assert report.heldout_accuracy > report.heldout_chance_accuracy, report


def test_ppo_init_from_loads_the_cloned_weights(data, tmp_path):
    cfg = make_config("smoke", **{k: v for k, v in ENV.items()}, hidden=(32, 32), workers=0, frames_per_batch=64,
                      total_frames=64, run_dir=str(tmp_path / "run"), progress=False, plot=False, eval_episodes=0,
                      loggers="csv")
    model, _ = clone(data, hidden=(32, 32), epochs=2, seed=0)
    path = save_cloned(tmp_path / "bc.pt", model, cfg, {"teacher": "greedy"})
    policy = ckpt.load_policy(path)  # loadable as a policy, too
    assert policy.model.obs_dim == 12 + 7 * 8
    cfg.init_from = str(path)
    trainer = PPOTrainer(cfg)
    for k, v in model.state_dict().items():
        torch.testing.assert_close(trainer.model.state_dict()[k], v, rtol=0, atol=0)
    cfg_bad = make_config("smoke", **ENV, hidden=(16,), run_dir=str(tmp_path / "run2"), init_from=str(path))
    with pytest.raises(ValueError, match="do not match"):
        PPOTrainer(cfg_bad)
    assert env_options(cfg)["n_obs_targets"] == 8


@pytest.mark.slow  # starts 2 processes
def test_teacher_episodes_in_processes_give_the_same_data(data):
    """By name and in 2 processes: every array equal to the in-process run with the callable teacher."""
    two = collect_teacher_data(ENV, "greedy", n_episodes=3, seed=3, gamma=0.995, jobs=2)
    first3 = data.episode < 3
    for field in ("obs", "mask", "action", "ret", "episode"):
        np.testing.assert_array_equal(getattr(two, field), getattr(data, field)[first3])
    assert two.episode_rewards == data.episode_rewards[:3]
    with pytest.raises(ValueError, match="name"):
        collect_teacher_data(ENV, make_policy("greedy", 8), n_episodes=2, jobs=2)
