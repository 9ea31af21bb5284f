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
