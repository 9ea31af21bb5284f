"""A collector worker that fails, while the collector starts or in the middle of a run, ends the
training run promptly with its error, and no process of the run is left behind."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tipcue.rl.toy import ToyAsyncEnv, ToyConfig, ToyEnvFault

ROOT = Path(__file__).resolve().parent.parent
BOUND_S = 90.0  # the run's whole life, imports of two spawned workers included, on a loaded 2-core machine


def test_the_toy_env_fails_at_the_step_it_is_told():
    with pytest.raises(ToyEnvFault, match="step 0"):
        ToyAsyncEnv(ToyConfig(fail_at_step=0, seed=0)).reset()
    env = ToyAsyncEnv(ToyConfig(fail_at_step=3, seed=0))
    obs, infos = env.reset()
    for _ in range(2):
        obs, *_, infos = env.step({a: env.config.n_slots for a in env.agents if infos[a]["needs_action"]})
    with pytest.raises(ToyEnvFault, match="step 3"):
        env.step({a: env.config.n_slots for a in env.agents if infos[a]["needs_action"]})
    with pytest.raises(ValueError, match="fail_at_step"):
        ToyConfig(fail_at_step=-1)


def _session_processes(sid: int) -> list[str]:
    """The command lines of the live processes of session ``sid`` (from /proc)."""
    out = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
            fields = stat[stat.rindex(")") + 2:].split()  # state ppid pgrp session ...
            if int(fields[3]) == sid and fields[0] != "Z":
                out.append(Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()[:120])
        except (FileNotFoundError, ProcessLookupError, ValueError):
            continue
    return out


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process table from /proc")
@pytest.mark.parametrize("fail_at_step, when", [(0, "at start"), (700, "mid-run, after the first update")])
def test_a_failing_worker_ends_the_run_with_its_error_and_no_process_left(tmp_path, fail_at_step, when):
    args = [sys.executable, str(ROOT / "train" / "ppo.py"), "--preset", "toy", "--workers", "2",
            "--frames-per-batch", "1024", "--total-frames", "4096", "--env-option", f"fail_at_step={fail_at_step}",
            "--run-dir", str(tmp_path / "run"), "--no-progress", "--no-plot", "--eval-episodes", "0"]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    t0 = time.monotonic()
    proc = subprocess.Popen(args, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        _, err = proc.communicate(timeout=BOUND_S)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, 9)
        proc.communicate()
        pytest.fail(f"the run did not end within {BOUND_S} s of a worker failing {when}")
    elapsed = time.monotonic() - t0
    assert proc.returncode != 0
    assert f"failing at step {fail_at_step} as configured" in err, err[-3000:]
    deadline = time.monotonic() + 5.0  # the run's process has exited; give the OS a moment to reap
    while (left := _session_processes(proc.pid)) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not left, left
    print(f"worker failure {when}: the run ended after {elapsed:.1f} s")


def test_the_session_scan_sees_a_live_child():
    """The test's own check that :func:`_session_processes` finds a process of the session."""
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"], start_new_session=True)
    try:
        for _ in range(50):
            if _session_processes(child.pid):
                break
            time.sleep(0.05)
        assert _session_processes(child.pid)
    finally:
        child.kill()
        child.wait()
    assert not _session_processes(child.pid)
