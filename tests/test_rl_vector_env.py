"""VectorAsyncMultiAgentEnv: E envs stepped as one TorchRL env of batch [E].

The reference is independent of the vector env's own code paths: E separate AsyncMultiAgentEnv,
each seeded with the seed of the chain, stepped one by one with the same actions and reset by
hand when its episode ends."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torchrl.collectors import Collector
from torchrl.envs.utils import check_env_specs

from tipcue.rl.adapter import AsyncMultiAgentEnv, VectorAsyncMultiAgentEnv
from tipcue.rl.envs import EnvFactory, make_parallel_env
from tipcue.rl.models import ActorCritic, DecidingActor

TIPCUE = {"n_satellites": 3, "target_rate_per_hour": 800.0, "episode_orbits": 0.25}


def _chain(seed: int, n: int) -> list[int]:
    """Seeds of the chain set_seed walks: each env's EnvBase.set_seed returns the next."""
    out = []
    for _ in range(n):
        out.append(seed)
        seed = AsyncMultiAgentEnv(make_parallel_env("toy", {"n_agents": 2})).set_seed(seed)
    return out


def _random_actions(rng, mask_td):
    mask = mask_td.numpy()
    return torch.as_tensor([[rng.choice(np.flatnonzero(m)) for m in env_m] for env_m in mask], dtype=torch.int64)


@pytest.mark.parametrize("kind,options", [("tipcue", TIPCUE), ("toy", {"n_agents": 3, "episode_time": 12.0})])
def test_each_env_of_the_vector_steps_as_its_own_adapter_with_partial_resets(kind, options):
    E, seed = 3, 21
    vec = EnvFactory(kind, options, seed=seed, n_envs=E)()
    assert isinstance(vec, VectorAsyncMultiAgentEnv) and vec.batch_size == torch.Size([E])
    refs = []
    for s in _chain(seed, E):
        ref = AsyncMultiAgentEnv(make_parallel_env(kind, options, s))
        ref.set_seed(s)
        refs.append(ref)
    td = vec.reset()
    ref_tds = [r.reset() for r in refs]
    rng = np.random.default_rng(0)
    resets = np.zeros(E, int)
    partial = False
    for step in range(400):
        for e in range(E):
            for key in ref_tds[e].keys(include_nested=True, leaves_only=True):
                assert torch.equal(td[e][key], ref_tds[e][key]), f"step {step}, env {e}: {key}"
        act = _random_actions(rng, td["agents", "action_mask"])
        act[~td["agents", "mask"]] = 999  # busy agents' entries are never read
        td["agents", "action"] = act
        out = vec.step(td)["next"]
        for e in range(E):
            ref_tds[e]["agents", "action"] = act[e].clone()
            want = refs[e].step(ref_tds[e])["next"]
            for key in want.keys(include_nested=True, leaves_only=True):
                assert torch.equal(out[e][key], want[key]), f"step {step}, env {e}: {key}"
            ref_tds[e] = want.clone()
        done = out["done"].reshape(E)
        if done.any():  # TorchRL's partial reset: only the envs that ended start again
            partial |= not bool(done.all())
            out.set("_reset", done.reshape(E, 1).clone())
            td = vec.reset(out)
            for e in done.nonzero().flatten().tolist():
                ref_tds[e] = refs[e].reset()
                resets[e] += 1
        else:
            td = out
        if (resets >= 2).all():
            break
    assert (resets >= 2).all(), resets
    assert partial  # the envs' episodes take different numbers of steps
    vec.close()


def test_vector_env_passes_check_env_specs_and_collects_env_rows():
    vec = EnvFactory("tipcue", TIPCUE, seed=1, n_envs=2)()
    check_env_specs(vec)
    model = ActorCritic(vec.obs_dim, vec.n_actions, (32,))
    col = Collector(vec, DecidingActor(model.policy), frames_per_batch=64, total_frames=-1,
                    auto_register_policy_transforms=False)
    batch = next(iter(col))
    assert batch.batch_size == torch.Size([2, 32])
    assert batch["agents", "observation"].shape == (2, 32, 3, vec.obs_dim)
    assert (batch["agents", "mask"].sum(-1) >= 1).all()  # each env row is a decision step
    col.shutdown()


def test_seed_chain_gives_every_env_its_own_seed_and_returns_the_next():
    vec = EnvFactory("toy", {"n_agents": 2}, n_envs=3)()
    chain = _chain(5, 4)
    assert len(set(chain)) == 4
    assert vec.set_seed(5) == chain[3]  # a next vector env seeded with it shares no seed
    assert [e._seed for e in vec.envs] == chain[:3]


def test_collection_state_restores_every_env_mid_episode():
    make = EnvFactory("tipcue", TIPCUE, seed=4, n_envs=2)
    vec = make()
    td = vec.reset()
    rng = np.random.default_rng(1)
    for _ in range(7):
        td["agents", "action"] = _random_actions(rng, td["agents", "action_mask"])
        td = vec.step(td)["next"]
    state = vec.collection_state()
    twin = make.resuming(state)()
    td2 = twin.reset()
    for key in td.exclude("done", "terminated", "truncated", ("agents", "reward")).keys(True, True):
        assert torch.equal(td[key], td2[key]), key
    for _ in range(5):  # and both continue alike
        act = _random_actions(rng, td["agents", "action_mask"])
        td["agents", "action"], td2["agents", "action"] = act, act.clone()
        td, td2 = vec.step(td)["next"], twin.step(td2)["next"]
        for key in td.keys(True, True):
            assert torch.equal(td[key], td2[key]), key


def test_vector_env_errors():
    a = AsyncMultiAgentEnv(make_parallel_env("toy", {"n_agents": 2}))
    b = AsyncMultiAgentEnv(make_parallel_env("toy", {"n_agents": 3}))
    with pytest.raises(ValueError, match="all must be the same"):
        VectorAsyncMultiAgentEnv([a, b])
    with pytest.raises(ValueError, match="at least one"):
        VectorAsyncMultiAgentEnv([])
    with pytest.raises(ValueError, match="n_envs"):
        EnvFactory("toy", {}, n_envs=0)
    vec = EnvFactory("toy", {"n_agents": 2}, n_envs=2)()
    with pytest.raises(ValueError, match="holds 3 envs"):
        vec.resume_from(EnvFactory("toy", {"n_agents": 2}, n_envs=3)().collection_state())
    with pytest.raises(ValueError, match="not the state of a VectorAsyncMultiAgentEnv"):
        vec.resume_from(a.collection_state())
