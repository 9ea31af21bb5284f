"""The slot policy network (tipcue.rl.models.SlotPolicyNet): its logits follow the target slots when
they are permuted, padded slots do not change the others, it reads the plus observation too, it
clones greedy on held-out decisions at least as well as the MLP does, and it round-trips through a
checkpoint, the trainer's --init-from and a shipped policy."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tipcue.env.observation import ObsLayout
from tipcue.rl import checkpoint as ckpt
from tipcue.rl.bc import TeacherData, clone, save_cloned
from tipcue.rl.config import make_config
from tipcue.rl.models import ActorCritic, SlotPolicyNet, make_policy_net
from tipcue.rl.ppo import PPOTrainer

N = 8
ENV = dict(constellation="ring", n_satellites=3, target_rate_per_hour=1000.0, comm="free", episode_orbits=1.0,
           n_obs_targets=N)


def _slot_permutation(layout: ObsLayout, perm: np.ndarray) -> np.ndarray:
    """Column order of an observation whose target slots are permuted by ``perm`` (slot k <- perm[k])."""
    cols = np.arange(layout.size)
    for sl, width in ((layout.priority, 1), (layout.target_hill, 3), (layout.pointing_error, 1),
                      (layout.window_open, 1), (layout.window_close, 1)) + (((layout.other_open, 1),) if layout.plus else ()):
        block = cols[sl].reshape(layout.n_targets, width)
        cols[sl] = block[perm].reshape(-1)
    return cols


@pytest.fixture(scope="module")
def data(greedy_teacher_data):
    """6 greedy episodes (seeds 3-8), collected once for this file and tests/test_rl_bc.py."""
    return greedy_teacher_data(ENV)


@pytest.mark.parametrize("variant", ["paper", "plus"])
def test_logits_follow_permuted_slots_and_ignore_padding(variant):
    lay = ObsLayout(N, variant)
    torch.manual_seed(0)
    net = SlotPolicyNet(lay.size, N + 1, (16, 16))
    for p in net.parameters():  # away from the near-uniform start, so differences show
        torch.nn.init.normal_(p, std=0.5)
    obs = torch.randn(5, lay.size)
    obs[:, lay.window_close] = torch.rand(5, N) + 0.01  # all slots real
    perm = np.random.default_rng(1).permutation(N)
    out, out_p = net(obs), net(obs[:, _slot_permutation(lay, perm)])
    torch.testing.assert_close(out_p[:, :N], out[:, perm])
    torch.testing.assert_close(out_p[:, N], out[:, N])
    # padded slots (all zeros, as the env writes them) leave the real slots' logits unchanged
    padded = obs.clone()
    for sl, w in ((lay.priority, 1), (lay.target_hill, 3), (lay.pointing_error, 1), (lay.window_open, 1),
                  (lay.window_close, 1)):
        padded[:, sl] = padded[:, sl].reshape(5, N, w).index_fill(1, torch.tensor([6, 7]), 0.0).reshape(5, -1)
    fewer = obs.clone()
    fewer[:, lay.window_close] = fewer[:, lay.window_close].index_fill(1, torch.tensor([6, 7]), 0.0)
    a, b = net(padded), net(fewer)
    torch.testing.assert_close(a[:, :6], b[:, :6])
    torch.testing.assert_close(a[:, N], b[:, N])


def test_bad_shapes_and_names_are_refused():
    with pytest.raises(ValueError, match="tipcue observation"):
        SlotPolicyNet(30, N + 1, (16,))
    with pytest.raises(ValueError, match="policy_arch"):
        make_policy_net(12 + 7 * N, N + 1, (16,), policy_arch="transformer")
    with pytest.raises(ValueError, match="activation"):
        make_policy_net(12 + 7 * N, N + 1, (16,), activation="sigmoid", policy_arch="slots")
    with pytest.raises(ValueError, match="policy_arch"):
        make_config("toy", policy_arch="slots")


@pytest.mark.slow  # 40 epochs of the slot network
def test_slots_clone_greedy_at_least_as_well_as_the_mlp(data, behaviour_clone):
    _, mlp = behaviour_clone(data, hidden=(64, 64), epochs=40, lr=3e-3, minibatch_size=256, seed=0)
    _, slots = clone(data, hidden=(32, 32), epochs=40, lr=3e-3, minibatch_size=256, seed=0, policy_arch="slots")
    assert slots.heldout_contested_n > 20
    assert slots.heldout_contested_accuracy > slots.heldout_contested_chance + 0.3, slots
    assert slots.heldout_contested_accuracy >= mlp.heldout_contested_accuracy - 0.02, (slots, mlp)


def test_slots_checkpoint_init_from_and_teacher_data_file(data, tmp_path):
    cfg = make_config("smoke", **ENV, hidden=(16, 16), policy_arch="slots", workers=0, frames_per_batch=64,
                      total_frames=64, run_dir=str(tmp_path / "run"), progress=False, plot=False, eval_episodes=0,
                      loggers="csv")
    model, _ = clone(data, hidden=(16, 16), epochs=1, seed=0, policy_arch="slots")
    path = save_cloned(tmp_path / "bc.pt", model, cfg)
    policy = ckpt.load_policy(path)
    assert isinstance(policy.model.policy, SlotPolicyNet)
    obs, mask = torch.as_tensor(data.obs[:50]), torch.as_tensor(data.mask[:50])
    torch.testing.assert_close(policy.model.policy(obs), model.policy(obs))
    np.testing.assert_array_equal(policy.act_batch(data.obs[:50], data.mask[:50]), model.act(obs, mask, True).numpy())
    cfg.init_from = str(path)
    trainer = PPOTrainer(cfg)
    for k, v in model.state_dict().items():
        torch.testing.assert_close(trainer.model.state_dict()[k], v, rtol=0, atol=0)
    with pytest.raises(ValueError, match="policy-arch"):
        PPOTrainer(make_config("smoke", **ENV, hidden=(16, 16), run_dir=str(tmp_path / "r2"), init_from=str(path)))
    # older checkpoints (no policy_arch in their meta) are MLPs
    meta = ActorCritic(12 + 7 * N, N + 1, (16,)).meta()
    del meta["policy_arch"]
    assert ActorCritic.from_meta(meta).policy_arch == "mlp"
    # the teacher-data file: the same arrays back, and refused for other settings
    about = dict(teacher="greedy", seed=3)
    data.save(tmp_path / "d.npz", about)
    back = TeacherData.load(tmp_path / "d.npz", about)
    for field in ("obs", "mask", "action", "ret", "episode"):
        np.testing.assert_array_equal(getattr(back, field), getattr(data, field))
    assert back.episode_rewards == data.episode_rewards
    with pytest.raises(ValueError, match="other settings"):
        TeacherData.load(tmp_path / "d.npz", dict(about, teacher="scan-when-few"))
