"""TorchRL adapter, toy env contract and policy networks (tipcue.rl)."""

from __future__ import annotations


import numpy as np
import pytest
import torch
from pettingzoo.test import parallel_api_test
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, check_env_specs, set_exploration_type
from torchrl.modules import MaskedCategorical as TorchRLMaskedCategorical

from tipcue.rl.adapter import AsyncMultiAgentEnv
from tipcue.rl.envs import EnvFactory
from tipcue.rl.models import ActorCritic, DecidingActor, MaskedCategorical
from tipcue.rl.toy import ToyAsyncEnv, ToyConfig, oracle_actions, oracle_rate, random_rate


def test_toy_env_passes_pettingzoo_parallel_api_test():
    parallel_api_test(ToyAsyncEnv(ToyConfig(seed=0, episode_time=20.0)), num_cycles=400)


def test_toy_env_contract_and_errors():
    env = ToyAsyncEnv(ToyConfig(seed=1, n_agents=4))
    obs, infos = env.reset(seed=1)
    assert all(infos[a]["needs_action"] for a in env.agents)  # everyone decides at t = 0
    assert set(obs["sat_0"]) == {"observation", "action_mask"}
    assert obs["sat_0"]["action_mask"][-1] == 1  # scan is always legal
    with pytest.raises(ValueError, match="must decide now"):
        env.step({"sat_0": 0})
    with pytest.raises(ValueError, match="in \\[0, 5\\)"):
        env.step({a: 9 for a in env.agents})
    with pytest.raises(ValueError, match="integer"):
        env.step({a: 1.5 for a in env.agents})
    # only deciding agents' actions are used; the others may be anything
    obs, rew, term, trunc, infos = env.step({a: 4 for a in env.agents})
    deciding = [a for a in env.agents if infos[a]["needs_action"]]
    assert 0 < len(deciding) <= 4
    others = {a: 12345 for a in env.agents if a not in deciding}
    env.step({**others, **{a: 4 for a in deciding}})


def test_adapter_passes_check_env_specs_and_masks_decisions():
    env = EnvFactory("toy", {"n_agents": 3, "episode_time": 10.0}, seed=0)()
    check_env_specs(env)
    env.set_seed(0)
    roll = env.rollout(300, break_when_any_done=False)
    dec = roll["agents", "mask"]
    assert dec[0].all()  # reset: everyone decides
    assert (dec.sum(-1) >= 1).all()  # every step has at least one decider
    assert (dec.sum(-1) < 3).any()  # and usually not everyone (asynchronous)
    assert roll["next", "done"].any()
    assert roll["next", "agents", "reward"].dtype == torch.float64
    # the mask in the observation is the env's action mask
    assert roll["agents", "action_mask"][..., -1].all()


def test_adapter_rejects_agents_ending_at_different_steps():
    class Half(ToyAsyncEnv):
        def step(self, actions):
            obs, rew, term, trunc, infos = super().step(actions)
            term = dict(term, sat_0=True)
            return obs, rew, term, trunc, infos

    env = AsyncMultiAgentEnv(Half(ToyConfig(seed=0)))
    td = env.reset()
    td["agents", "action"] = torch.full((3,), 4)
    with pytest.raises(ValueError, match="same step"):
        env.step(td)


def test_real_env_adapter():
    env = EnvFactory("tipcue", {"n_satellites": 2, "target_rate_per_hour": 300.0}, seed=0)()
    assert env.obs_dim == 12 + 7 * 32 and env.n_actions == 33
    check_env_specs(env)


def test_array_step_gives_the_tensors_of_the_pettingzoo_path():
    """The adapter reads tipcue's env through ``step_arrays``; the same episode through the
    PettingZoo dicts (a subclass that redefines step, so the adapter takes the dict path) gives
    the same tensors at every step, to the bit."""
    from tipcue.env import EnvConfig, TipCueParallelEnv

    class DictOnly(TipCueParallelEnv):
        def step(self, actions):
            return super().step(actions)

    config = EnvConfig(n_satellites=3, target_rate_per_hour=800.0, episode_orbits=0.6, seed=3)
    fast, slow = AsyncMultiAgentEnv(TipCueParallelEnv(config)), AsyncMultiAgentEnv(DictOnly(config))
    assert fast._arrays and not slow._arrays
    rng = np.random.default_rng(0)
    for env in (fast, slow):
        env.set_seed(5)
    td_f, td_s = fast.reset(), slow.reset()
    steps = 0
    while True:
        mask = td_f["agents", "action_mask"].numpy()
        act = torch.as_tensor([rng.choice(np.flatnonzero(m)) for m in mask], dtype=torch.int64)
        act[~td_f["agents", "mask"]] = 999  # busy agents' entries are never read
        td_f["agents", "action"], td_s["agents", "action"] = act, act.clone()
        out_f, out_s = fast.step(td_f)["next"], slow.step(td_s)["next"]
        for key in out_s.keys(include_nested=True, leaves_only=True):
            assert torch.equal(out_f[key], out_s[key]), f"step {steps}: {key}"
        steps += 1
        if out_f["done"].item():
            break
        td_f, td_s = out_f.clone(), out_s.clone()
    assert steps > 15


def test_step_arrays_checks_the_deciding_agents_actions():
    from tipcue.env import TipCueParallelEnv

    env = TipCueParallelEnv(n_satellites=2, target_rate_per_hour=300.0, episode_orbits=0.1)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        env.step_arrays(np.array([0]))
    with pytest.raises(ValueError, match="must be in"):
        env.step_arrays(np.array([0, 40]))
    out = env.step_arrays(np.array([32, 32]))
    assert out.observation.shape == (2, 12 + 7 * 32) and out.reward.shape == (2,)


def test_masked_categorical_matches_torchrl_and_has_finite_gradients():
    torch.manual_seed(0)
    logits = torch.randn(64, 7, requires_grad=True)
    mask = torch.rand(64, 7) < 0.5
    mask[:, -1] = True
    ours = MaskedCategorical(logits, mask)
    ref = TorchRLMaskedCategorical(logits=logits, mask=mask)
    a = ref.sample()
    torch.testing.assert_close(ours.log_prob(a), ref.log_prob(a), rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(ours.entropy(), ref.entropy(), rtol=1e-5, atol=1e-6)
    (ours.log_prob(a).sum() + ours.entropy().sum()).backward()
    assert torch.isfinite(logits.grad).all()
    # samples are legal and follow the probabilities
    big = MaskedCategorical(logits.detach()[:1].expand(20000, 7), mask[:1].expand(20000, 7))
    s = big.sample()
    assert mask[0, s].all()
    freq = torch.bincount(s, minlength=7).float() / len(s)
    torch.testing.assert_close(freq, big.log_probs[0].exp(), atol=0.015, rtol=0)
    assert mask[torch.arange(64), ours.mode].all()


def test_sampling_noise_of_zero_never_picks_an_illegal_action():
    """float32 Exp(1) draws are exactly 0 about once in 7 million (numpy's standard_exponential):
    -log(0) = inf must not turn an illegal action's -inf into nan, which argmax would pick (seen in
    a PPO run as a masked action with log-prob -inf, then a nan loss)."""
    draws = np.random.default_rng(1).standard_exponential(20_000_000, dtype=np.float32)
    assert (draws == 0).any()  # the case is real
    logits = torch.randn(5, 6)
    mask = torch.tensor([[1, 0, 1, 0, 0, 1]] * 5, dtype=torch.bool)
    noise = torch.rand(5, 6) + 0.5
    noise[0, 1] = 0.0  # on an illegal action
    noise[1, 3] = 0.0
    noise[2, 2] = 0.0  # on a legal one: that action wins (its Gumbel draw is +inf)
    d = MaskedCategorical(logits, mask)
    a = d.sample(noise)
    assert mask[torch.arange(5), a].all(), a
    assert a[2] == 2
    assert torch.isfinite(d.log_prob(a)).all()


def test_policy_is_decentralized_and_actor_only_acts_for_deciders():
    torch.manual_seed(0)
    S, D, A = 5, 13, 5
    model = ActorCritic(D, A, (32, 32))
    obs = torch.randn(S, D)
    logits = model.policy(obs)
    obs2 = obs.clone()
    obs2[1:] = torch.randn(S - 1, D)  # change every other satellite's observation
    torch.testing.assert_close(model.policy(obs2)[0], logits[0])
    torch.testing.assert_close(model.value(obs2)[0], model.value(obs)[0])
    actor = DecidingActor(model.policy)
    mask = torch.ones(S, A, dtype=torch.bool)
    mask[:, 0] = False
    deciding = torch.tensor([True, False, True, False, False])
    td = TensorDict(
        {"agents": TensorDict({"observation": obs, "action_mask": mask, "mask": deciding}, batch_size=(S,))},
        batch_size=(),
    )
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        out = actor(td.clone())
    act = out["agents", "action"]
    expect = logits.masked_fill(~mask, -float("inf")).argmax(-1)
    assert act[deciding].tolist() == expect[deciding].tolist()
    assert (act[~deciding] == A - 1).all() and (out["agents", "action_log_prob"][~deciding] == 0).all()
    for _ in range(20):
        a = actor(td.clone())["agents", "action"]
        assert (a[deciding] != 0).all()  # masked action never sampled


def test_toy_optimum_beats_random():
    cfg = ToyConfig()
    rho, rnd = oracle_rate(cfg, n_samples=50_000), random_rate(cfg, n_samples=50_000)
    assert rho > 1.5 * rnd
    env = ToyAsyncEnv(ToyConfig(seed=0, relay=0.0, terminate_prob=0.0, episode_time=500.0))
    obs, infos = env.reset(seed=0)
    total = 0.0
    while env.agents:
        dec = [a for a in env.agents if infos[a]["needs_action"]]
        o = np.stack([obs[a]["observation"] for a in dec])
        m = np.stack([obs[a]["action_mask"] for a in dec])
        acts = oracle_actions(o, m, rho, cfg)
        obs, rew, term, trunc, infos = env.step(dict(zip(dec, acts.tolist())))
        total += sum(rew.values())
    # the oracle's realised rate matches the renewal-reward prediction (3 agents, 500 s)
    assert total / (3 * 500.0) == pytest.approx(rho, rel=0.08)
