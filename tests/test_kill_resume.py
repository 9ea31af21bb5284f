"""Kill anywhere, resume intact: train/ppo.py in a subprocess, SIGKILLed (its whole process group, as
a machine would) at random moments and once while a checkpoint is being written, then resumed with
``--resume RUN_DIR`` until it finishes. The run folder must never be corrupt, the counters must go
on, and the CSV and TensorBoard curves must hold every iteration exactly once."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow  # four runs of train/ppo.py, three of them killed

ROOT = Path(__file__).resolve().parent.parent
TOTAL_FRAMES, BATCH = 6144, 512  # 12 iterations of the toy preset
# --threads 1: a second torch thread only slows the tiny updates on a loaded 2-core machine
FRESH = ["--preset", "toy", "--total-frames", str(TOTAL_FRAMES), "--frames-per-batch", str(BATCH),
         "--checkpoint-every", "1", "--workers", "0", "--threads", "1", "--no-progress", "--no-plot",
         "--eval-episodes", "0"]


def _iterations_logged(run: Path) -> int:
    f = run / "csv" / "scalars" / "counters" / "iteration.csv"
    return len(f.read_text().splitlines()) if f.exists() else 0


def _start(run: Path) -> subprocess.Popen:
    args = ["--resume", str(run)] if (run / "config.json").exists() else [*FRESH, "--run-dir", str(run)]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    return subprocess.Popen([sys.executable, str(ROOT / "train" / "ppo.py"), *args], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)


def _kill(proc: subprocess.Popen) -> None:
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=60)


def _wait(proc, until, timeout_s=240.0) -> bool:
    """Poll until ``until()`` (True) or the process ends (False)."""
    t0 = time.monotonic()
    while proc.poll() is None:
        if until():
            return True
        if time.monotonic() - t0 > timeout_s:
            _kill(proc)
            pytest.fail("train/ppo.py made no progress")
        time.sleep(0.002)
    return False


def test_sigkill_at_random_moments_and_during_a_checkpoint_write(tmp_path):
    import torch
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    run = tmp_path / "run"
    rng = np.random.default_rng(12345)
    kills = []
    # 1: at a random moment soon after the first logged iteration; 2: while checkpoint.pt's temp file
    # exists (os.replace not done yet); 3: at a random moment later on; then to the end.
    for plan in ("random", "checkpoint_write", "random"):
        proc = _start(run)
        done_before = _iterations_logged(run)
        if plan == "checkpoint_write":  # a later checkpoint, while an earlier one is on disk
            hit = _wait(proc, lambda: (run / "checkpoint.pt").exists() and any(run.glob(".checkpoint.pt.*.tmp")))
        else:
            hit = _wait(proc, lambda: _iterations_logged(run) > done_before + 1)
            if hit:
                time.sleep(rng.uniform(0.0, 1.5))
                hit = proc.poll() is None
        if not hit:  # it finished first: nothing left to kill
            break
        _kill(proc)
        kills.append((plan, _iterations_logged(run)))
        if (run / "checkpoint.pt").exists():  # never a torn checkpoint: the old or the new one
            torch.load(run / "checkpoint.pt", map_location="cpu", weights_only=True)
    assert [k[0] for k in kills][:2] == ["random", "checkpoint_write"]
    proc = _start(run)
    out, _ = proc.communicate(timeout=600)
    assert proc.returncode == 0, out.decode()[-3000:]

    state = torch.load(run / "checkpoint.pt", map_location="cpu", weights_only=True)
    n_iter = int(state["counters"]["iteration"])
    assert state["counters"]["frames"] >= TOTAL_FRAMES and n_iter == TOTAL_FRAMES // BATCH
    assert state["counters"]["sessions"] >= 2  # resumed from a checkpoint after the last two kills
    assert not list(run.glob(".*.tmp"))
    # CSV: every file parses; each iteration logged once, steps increasing, no gaps.
    for f in (run / "csv" / "scalars").rglob("*.csv"):
        rows = list(csv.reader(f.open()))
        steps = [float(r[0]) for r in rows]
        assert all(len(r) == 2 for r in rows) and steps == sorted(set(steps)), f
    with open(run / "csv" / "scalars" / "counters" / "iteration.csv") as f:
        iters = [float(r[1]) for r in csv.reader(f)]
    assert iters == list(range(1, n_iter + 1))
    # TensorBoard: the same, after the purges of the resumed sessions.
    acc = EventAccumulator(str(run / "tb"), size_guidance={"scalars": 0})
    acc.Reload()
    tb_iters = [e.value for e in acc.Scalars("counters/iteration")]
    assert tb_iters == list(range(1, n_iter + 1))
