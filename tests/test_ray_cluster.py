"""Training on a Ray cluster of two nodes on this machine (a head and a worker node, each a raylet of
its own with 1 CPU, on loopback), started and stopped by the test: the two remote collectors are
placed one per node, PPO iterates, every batch holds rows from both nodes, and a run resumed from a
checkpoint (whose env states were fetched from the Ray actors) collects what an uninterrupted run
does."""

from __future__ import annotations

import shutil

import pytest
import ray
import torch
from recording import RecordingTrainer, comparable

from tipcue.rl.checkpoint import load_checkpoint
from tipcue.rl.config import make_config
from tipcue.rl.ray_local import local_cluster

pytestmark = pytest.mark.slow  # a Ray cluster of two nodes, and Ray actors that import torch


@pytest.fixture(scope="module")
def two_node_cluster():
    with local_cluster(nodes=2, cpus_per_node=1) as cluster:
        yield cluster
    assert not ray.is_initialized()


def _config(run_dir, total_batches):
    return make_config(
        "toy", backend="ray", ray_collectors=2, ray_cpus_per_collector=1.0, ray_memory_gb=0.25,
        frames_per_batch=512, total_frames=512 * total_batches, run_dir=str(run_dir), progress=False,
        loggers="csv", checkpoint_every=1, keep_checkpoints=True, seed=5, threads=1,
    )


def test_ppo_on_two_nodes_collects_from_both_and_resumes_exactly(two_node_cluster, tmp_path):
    alive = [n for n in ray.nodes() if n["Alive"]]
    nodes = {n["NodeID"] for n in alive}
    assert len(nodes) == 2 and {n["NodeManagerAddress"] for n in alive} == {"127.0.0.1"}

    ref = RecordingTrainer(_config(tmp_path / "ref", 3))
    summary = ref.run()
    assert summary["counters"]["iteration"] == 3 and summary["counters"]["updates"] == 3
    placed = summary["collector_nodes"]
    assert len(placed) == 2 and set(placed) == nodes  # one remote collector on each node
    for batch in ref.batches:  # row w of a batch is remote collector w's: both nodes, every batch
        assert batch.shape == (2, 256)
        decided = batch["agents", "mask"].sum(dim=(1, 2))
        assert (decided > 0).all(), decided

    # the checkpoint the uninterrupted run wrote at batch 2 (its env states fetched from the live Ray
    # actors), resumed in a new session on the cluster: batch 3 and the weights equal the reference's
    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(tmp_path / "ref" / "checkpoints" / "ckpt_000002.pt", run / "checkpoint.pt")
    state = load_checkpoint(run / "checkpoint.pt")
    assert state["collection"]["layout"] == ["ray", 2] and len(state["collection"]["envs"]) == 2
    resumed = RecordingTrainer(_config(run, 3), resume=run)
    resumed.run()
    assert resumed.resume_note.startswith("exact resume")
    assert len(resumed.batches) == 1
    got, want = comparable(resumed.batches[0]), comparable(ref.batches[2])
    for key in want.keys(True, True):
        assert torch.equal(got[key], want[key]), key
    flat = lambda m: torch.cat([p.detach().flatten() for p in m.parameters()])  # noqa: E731
    assert torch.equal(flat(resumed.model), flat(ref.model))
