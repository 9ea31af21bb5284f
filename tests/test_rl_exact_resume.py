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
# 4 batches: 2 before the stop, 2 after the resume (the first continues the carried episodes, the
# second shows the run goes on from there). One torch thread: the updates of these tiny nets are
# not what is tested, and on a loaded 2-core machine 2 threads made them ~3x slower.
N_BATCHES, N_BEFORE = 4, 2
KW = dict(frames_per_batch=256, total_frames=N_BATCHES * 256, checkpoint_every=1, keep_checkpoints=True,
          progress=False, loggers="csv", seed=11, threads=1)


def flat(module):
    return torch.cat([p.detach().flatten() for p in module.parameters()])


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """``get(workers, envs)``: the uninterrupted reference run of a collector layout (its batches,
    checkpoints, counters and final weights), run once and shared by both ways of stopping."""
    runs = {}

    def get(workers, envs):
        if (workers, envs) not in runs:
            ref = RecordingTrainer(make_config("toy", run_dir=str(tmp_path_factory.mktemp("ref")),
                                               **dict(KW, workers=workers, envs_per_worker=envs)))
            ref.run()
            assert len(ref.batches) == N_BATCHES
            runs[(workers, envs)] = ref
        return runs[(workers, envs)]

    return get


@pytest.mark.parametrize("workers,envs", [
    pytest.param(0, 1, id="in-process"),
    pytest.param(2, 1, id="2-worker-processes", marks=pytest.mark.slow),  # each session starts 2 processes
    pytest.param(0, 4, id="in-process-4-envs", marks=pytest.mark.slow),
    pytest.param(2, 2, id="2-workers-2-envs", marks=pytest.mark.slow),
])
@pytest.mark.parametrize("where", ["mid_run_checkpoint", "end_of_session"])
def test_resumed_batches_equal_those_of_an_uninterrupted_run(uninterrupted, tmp_path, workers, envs, where):
    kw = dict(KW, workers=workers, envs_per_worker=envs)
    ref = uninterrupted(workers, envs)

    run = tmp_path / "run"
    n_before = N_BEFORE
    if where == "mid_run_checkpoint":  # killed while training on batch 2: its checkpoint holds it
        run.mkdir()
        shutil.copy(ref.run_dir / "checkpoints" / f"ckpt_{n_before:06d}.pt", run / "checkpoint.pt")
    else:  # a session that stopped after 2 batches, then is continued
        first = RecordingTrainer(make_config("toy", run_dir=str(run), **kw))
        first.run(max_iterations=n_before)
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
    assert len(resumed.batches) == N_BATCHES - n_before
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


@pytest.mark.slow  # starts 2 worker processes
def test_a_changed_collector_layout_falls_back_to_fresh_episodes(tmp_path):
    first = PPOTrainer(make_config("toy", run_dir=str(tmp_path), workers=0, **KW))
    first.run(max_iterations=2)
    resumed = PPOTrainer(make_config("toy", run_dir=str(tmp_path), workers=2, **KW), resume=tmp_path)
    resumed.run(max_iterations=1)
    assert "the collector changed (['local', 0] -> ['local', 2])" in resumed.resume_note
    again = PPOTrainer(make_config("toy", run_dir=str(tmp_path), workers=0, envs_per_worker=2, **KW), resume=tmp_path)
    again.run(max_iterations=1)
    assert "the collector changed (['local', 2] -> ['local', 0, 2])" in again.resume_note
