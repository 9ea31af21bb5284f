"""Atomic checkpoints; --resume reproduces the next update exactly."""

from __future__ import annotations

import dataclasses
import os
import shutil

import pytest
import torch

from tipcue.rl import checkpoint as ckpt
from tipcue.rl.checkpoint import load_checkpoint, load_policy, save_checkpoint
from tipcue.rl.config import make_config
from tipcue.rl.plotting import read_scalar
from tipcue.rl.ppo import PPOTrainer

KW = dict(
    workers=0, frames_per_batch=256, total_frames=1024, checkpoint_every=1, keep_checkpoints=True,
    progress=False, loggers="csv", seed=3,
)


def flat(module):
    return torch.cat([p.detach().flatten() for p in module.parameters()])


def flat_opt(opt):
    return torch.cat([v.flatten() for s in opt.state.values() for v in s.values() if torch.is_tensor(v) and v.dim()])


def test_save_is_atomic(tmp_path, monkeypatch):
    path = tmp_path / "checkpoint.pt"
    save_checkpoint(path, {"format_version": ckpt.FORMAT_VERSION, "x": torch.arange(3)})

    def broken_save(obj, f, *a, **k):
        f.write(b"half a checkpoint")
        raise OSError("disk full")

    monkeypatch.setattr(ckpt.torch, "save", broken_save)
    with pytest.raises(OSError):
        save_checkpoint(path, {"format_version": ckpt.FORMAT_VERSION, "x": torch.arange(5)})
    monkeypatch.undo()
    assert torch.equal(load_checkpoint(path)["x"], torch.arange(3))  # the old one, intact
    assert os.listdir(tmp_path) == ["checkpoint.pt"]  # no temp file left behind


@pytest.mark.slow  # three training sessions
def test_resume_reproduces_the_next_update(tmp_path):
    run_a = tmp_path / "a"
    a = PPOTrainer(make_config("toy", run_dir=str(run_a), **KW))
    a.run()
    kept = sorted((run_a / "checkpoints").iterdir())
    assert [p.name for p in kept] == [f"ckpt_{i:06d}.pt" for i in (1, 2, 3, 4)]
    # each kept checkpoint was taken after collecting batch k, before training on it
    s3 = load_checkpoint(kept[2])
    assert s3["pending"] is not None and s3["counters"]["updates"] == 2

    # "kill" run A after it wrote ckpt 3 (while it trained on batch 3): resume from there
    run_b = tmp_path / "b"
    run_b.mkdir()
    shutil.copy(kept[2], run_b / "checkpoint.pt")
    b = PPOTrainer(make_config("toy", run_dir=str(run_b), **KW), resume=run_b)
    b.run(max_iterations=1)  # just the redone update 3
    s4 = load_checkpoint(kept[3])  # run A's state right after update 3
    ref = PPOTrainer(make_config("toy", run_dir=str(tmp_path / "ref"), **KW))
    ref.model.load_state_dict(s4["model"])
    ref.optimizer.load_state_dict(s4["optimizer"])
    assert torch.equal(flat(b.model), flat(ref.model))  # bitwise
    assert torch.equal(flat_opt(b.optimizer), flat_opt(ref.optimizer))
    assert b.counters["updates"] == 3 and b.counters["decisions"] == s4["counters"]["decisions"]
    # the checkpoint holds the env's state: the decisions carried over it are kept (test_rl_exact_resume)
    assert b.resume_note.startswith("exact resume") and b.dropped_on_resume == 0
    # the redone update logs what the killed one did (same step, same episode metrics)
    for name in ("episode/reward_mean", "decision/reward_mean", "loss/value"):
        xa, ya = read_scalar(run_a, name)
        xb, yb = read_scalar(run_b, name)
        assert len(xb) == 1 and xb[0] in xa
        assert yb[0] == pytest.approx(ya[list(xa).index(xb[0])], rel=1e-12)

    # resuming the last one continues the run to its end and stays finite
    c = PPOTrainer(make_config("toy", run_dir=str(run_b), **KW), resume=run_b / "checkpoint.pt")
    c.run()
    assert c.counters["frames"] == 1024 and c.counters["sessions"] == 2
    assert all(torch.isfinite(p).all() for p in c.model.parameters())
    steps, _ = read_scalar(run_b, "counters/decisions")
    assert len(steps) == len(set(steps))


def test_resume_from_cli_config_and_policy_loading(tmp_path):
    run = tmp_path / "r"
    t = PPOTrainer(make_config("toy", run_dir=str(run), **dict(KW, total_frames=512)))
    t.run()
    final = load_checkpoint(run)
    assert final["pending"] is None and final["counters"]["updates"] == 2
    policy = load_policy(run)
    obs = {f"sat_{i}": {"observation": torch.randn(13).numpy(), "action_mask": [1, 0, 1, 0, 1]}
           for i in range(3)}
    infos = {"sat_0": {"needs_action": True}, "sat_1": {"needs_action": False}, "sat_2": {"needs_action": True}}
    acts = policy(obs, infos)
    assert set(acts) == {"sat_0", "sat_2"} and all(a in (0, 2, 4) for a in acts.values())


def test_the_trainer_leaves_its_config_unchanged(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cfg = make_config("toy", **KW)
    before = dataclasses.asdict(cfg)
    trainer = PPOTrainer(cfg)
    assert dataclasses.asdict(cfg) == before and cfg.run_dir is None
    assert trainer.cfg.run_dir.startswith("runs/toy-") and trainer.run_dir.is_dir()
