"""Exact collection resume: a run resumed from a checkpoint collects the same batches as a run that
was never stopped (the envs' whole state travels in the checkpoint), and trains to the same weights."""

from __future__ import annotations

import shutil

import pytest
import torch
from recording import RecordingTrainer, comparable

from tipcue.rl.checkpoint import load_checkpoint
from tipcue.rl.config import make_config
from tipcue.rl.ppo import PPOTrainer

# The toy env's decisions take 1-8 s on a 1 s step grid, so 256-frame batches always end with
# decisions carried over to the next batch: a resume that lost the episodes would show.
KW = dict(frames_per_batch=256, total_frames=6 * 256, checkpoint_every=1, keep_checkpoints=True,
          progress=False, loggers="csv", seed=11)


def flat(module):
    return torch.cat([p.detach().flatten() for p in module.parameters()])


@pytest.mark.parametrize("workers,envs", [(0, 1), (2, 1), (0, 4), (2, 2)],
                         ids=["in-process", "2-worker-processes", "in-process-4-envs", "2-workers-2-envs"])
@pytest.mark.parametrize("where", ["mid_run_checkpoint", "end_of_session"])
def test_resumed_batches_equal_those_of_an_uninterrupted_run(tmp_path, workers, envs, where):
    kw = dict(KW, workers=workers, envs_per_worker=envs)
    ref = RecordingTrainer(make_config("toy", run_dir=str(tmp_path / "ref"), **kw))
    ref.run()
    assert len(ref.batches) == 6

    run = tmp_path / "run"
    if where == "mid_run_checkpoint":  # killed while training on batch 3: its checkpoint holds it
        run.mkdir()
        shutil.copy(tmp_path / "ref" / "checkpoints" / "ckpt_000003.pt", run / "checkpoint.pt")
        n_before = 3
    else:  # a session that stopped after 3 batches, then is continued
        first = RecordingTrainer(make_config("toy", run_dir=str(run), **kw))
        first.run(max_iterations=3)
        n_before = 3
        for a, b in zip(first.batches, ref.batches):
            assert (comparable(a) == comparable(b)).all()
    state = load_checkpoint(run / "checkpoint.pt")
    assert state["collection"]["layout"] == ["local", workers] + ([envs] if envs > 1 else [])
    assert len(state["collection"]["envs"]) == max(workers, 1)
    carried = int(state["sequencer"]["carry"]["valid"].sum())
    assert carried > 0  # decisions in flight at the checkpoint

    resumed = RecordingTrainer(make_config("toy", run_dir=str(run), **kw), resume=run)
    resumed.run()
    assert resumed.resume_note.startswith("exact resume") and resumed.dropped_on_resume == 0
    assert len(resumed.batches) == 6 - n_before
    for got, want in zip(resumed.batches, ref.batches[n_before:]):
        got, want = comparable(got), comparable(want)
        assert set(got.keys(True, True)) == set(want.keys(True, True))
        for key in want.keys(True, True):
            assert torch.equal(got[key], want[key]), key
    # the decisions carried over the checkpoint completed, and training ended where the reference did
    assert resumed.sequencer.stats.orphans == 0
    assert resumed.counters["decisions"] == ref.counters["decisions"]
    assert torch.equal(flat(resumed.model), flat(ref.model))


def test_without_env_state_a_resume_starts_fresh_episodes(tmp_path):
    kw = dict(KW, save_env_state=False)
    first = PPOTrainer(make_config("toy", run_dir=str(tmp_path), workers=0, **kw))
    first.run(max_iterations=2)
    state = load_checkpoint(tmp_path / "checkpoint.pt")
    assert state["collection"] is None
    carried = int(state["sequencer"]["carry"]["valid"].sum())
    resumed = PPOTrainer(make_config("toy", run_dir=str(tmp_path), workers=0, **kw), resume=tmp_path)
    resumed.run()
    assert resumed.resume_note.startswith("fresh episodes (the checkpoint holds no env state)")
    assert resumed.dropped_on_resume == carried


def test_a_changed_collector_layout_falls_back_to_fresh_episodes(tmp_path):
    first = PPOTrainer(make_config("toy", run_dir=str(tmp_path), workers=0, **KW))
    first.run(max_iterations=2)
    resumed = PPOTrainer(make_config("toy", run_dir=str(tmp_path), workers=2, **KW), resume=tmp_path)
    resumed.run(max_iterations=1)
    assert "the collector changed (['local', 0] -> ['local', 2])" in resumed.resume_note
    again = PPOTrainer(make_config("toy", run_dir=str(tmp_path), workers=0, envs_per_worker=2, **KW), resume=tmp_path)
    again.run(max_iterations=1)
    assert "the collector changed (['local', 2] -> ['local', 0, 2])" in again.resume_note
