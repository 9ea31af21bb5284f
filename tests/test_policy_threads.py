"""The trained policies: shipped ones and deterministic checkpoints act with the net's numpy copy (no
torch forward at all); a sampling checkpoint runs its torch forward with one torch thread; both leave
the process's own torch thread count as it was."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tipcue.policies import make_policy
from tipcue.rl.checkpoint import CheckpointPolicy
from tipcue.rl.models import ActorCritic


def _threads_seen_by(module: torch.nn.Module) -> list[int]:
    """The torch thread counts in force each time ``module`` runs forward."""
    seen: list[int] = []
    module.register_forward_pre_hook(lambda mod, args: seen.append(torch.get_num_threads()))
    return seen


def _obs_and_mask(n_rows: int, obs_dim: int, n_actions: int):
    rng = np.random.default_rng(0)
    return rng.normal(size=(n_rows, obs_dim)).astype(np.float32), {"action_mask": np.ones((n_rows, n_actions), bool)}


@pytest.fixture
def two_threads():
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    yield
    torch.set_num_threads(before)


def test_a_shipped_policy_runs_no_torch_forward_and_keeps_the_count(two_threads, monkeypatch):
    monkeypatch.delenv("TIPCUE_POLICY_THREADS", raising=False)
    policy = make_policy("ring6")
    seen = _threads_seen_by(policy.net)
    actions = policy(*_obs_and_mask(3, policy.obs_dim, policy.n_actions))
    assert actions.shape == (3,) and seen == []
    assert torch.get_num_threads() == 2


def test_a_shipped_policy_with_many_deciding_runs_torch_on_one_thread(two_threads, monkeypatch):
    monkeypatch.delenv("TIPCUE_POLICY_THREADS", raising=False)
    policy = make_policy("ring6")
    seen = _threads_seen_by(policy.net)
    rows = policy.actor.NUMPY_MAX_ROWS + 1
    actions = policy(*_obs_and_mask(rows, policy.obs_dim, policy.n_actions))
    assert actions.shape == (rows,) and seen == [1] and torch.get_num_threads() == 2


def test_a_sampling_checkpoint_policy_acts_with_one_thread_and_restores_the_count(two_threads, monkeypatch):
    monkeypatch.delenv("TIPCUE_POLICY_THREADS", raising=False)
    model = ActorCritic(19, 5, (16,), "tanh", (16,))
    policy = CheckpointPolicy(model, deterministic=False)
    seen = _threads_seen_by(model.policy)
    policy(*_obs_and_mask(4, 19, 5))
    assert seen == [1] and torch.get_num_threads() == 2
    deterministic = CheckpointPolicy(model)
    seen_argmax = _threads_seen_by(model.policy)
    deterministic(*_obs_and_mask(4, 19, 5))
    assert seen_argmax == []  # the numpy copy


def test_the_setting_takes_another_count_or_keeps_the_process(two_threads, monkeypatch):
    model = ActorCritic(19, 5, (16,), "tanh", (16,))
    obs, info = _obs_and_mask(2, 19, 5)
    monkeypatch.setenv("TIPCUE_POLICY_THREADS", "0")  # 0: the process's own setting
    policy = CheckpointPolicy(model, deterministic=False)
    seen = _threads_seen_by(model.policy)
    policy(obs, info)
    torch.set_num_threads(1)
    monkeypatch.setenv("TIPCUE_POLICY_THREADS", "2")
    policy2 = CheckpointPolicy(model, deterministic=False)
    policy2(obs, info)
    assert seen == [2, 2] and torch.get_num_threads() == 1
    monkeypatch.setenv("TIPCUE_POLICY_THREADS", "many")
    with pytest.raises(ValueError, match="TIPCUE_POLICY_THREADS='many': must be an integer >= 0"):
        CheckpointPolicy(model, deterministic=False)


def test_one_thread_gives_the_same_actions(two_threads, monkeypatch):
    """The thread count changes nothing but speed: same observations and sampling noise, same actions."""
    model = ActorCritic(19, 5, (16,), "tanh", (16,))
    obs, info = _obs_and_mask(64, 19, 5)
    actions = {}
    for threads in ("1", "0"):
        monkeypatch.setenv("TIPCUE_POLICY_THREADS", threads)
        torch.manual_seed(3)
        actions[threads] = CheckpointPolicy(model, deterministic=False)(obs, info)
    assert np.array_equal(actions["1"], actions["0"])
