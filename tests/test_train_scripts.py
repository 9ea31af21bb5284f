"""The recipe scripts in train/ parse as bash (they run for hours, so a syntax error would show late)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")
@pytest.mark.parametrize("script", sorted(p.name for p in (ROOT / "train").glob("*.sh")))
def test_recipe_script_parses(script):
    out = subprocess.run(["bash", "-n", str(ROOT / "train" / script)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr


@pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")
def test_recipe_steps_skip_done_resume_interrupted_and_start_new(tmp_path):
    """train/recipe_steps.sh's ppo_step: a new run when the folder is empty, a resume when a checkpoint
    exists without ``done``, nothing once ``done``; clone_step and eval_step skip what exists. ``$py`` is
    a recorder here (the steps' logic, not the trainer, is under test)."""
    calls = tmp_path / "calls.txt"
    recorder = tmp_path / "py"
    recorder.write_text(f'#!/usr/bin/env bash\necho "$*" >> {calls}\n')
    recorder.chmod(0o755)
    run = tmp_path / "run"
    script = f"""
set -euo pipefail
py={recorder}
source {ROOT / 'train' / 'recipe_steps.sh'}
ppo_step {run} 1000 --lr 1e-4        # empty: a new run
rm {run}/done; touch {run}/checkpoint.pt
ppo_step {run} 2000 --lr 1e-4        # interrupted: a resume
ppo_step {run} 3000 --lr 1e-4        # done: nothing
clone_step {tmp_path}/bc.pt --episodes 2
touch {tmp_path}/bc2.pt; clone_step {tmp_path}/bc2.pt --episodes 2
eval_step {tmp_path}/ev.json --policies greedy
"""
    out = subprocess.run(["bash", "-c", f"mkdir -p {run}; " + script], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    lines = calls.read_text().splitlines()
    assert lines == [
        f"train/ppo.py --lr 1e-4 --total-frames 1000 --no-progress --eval-episodes 0 --run-dir {run}",
        f"train/ppo.py --resume {run} --total-frames 2000 --no-progress --eval-episodes 0",
        f"train/bc.py --episodes 2 --out {tmp_path}/bc.pt",
        f"train/evaluate.py --policies greedy --jobs 2 --out {tmp_path}/ev.json",
    ]
    assert (run / "done").exists()
