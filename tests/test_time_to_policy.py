"""train/time_to_policy.py: each point's wall time is the PPO log's at its decisions plus the cloning
time, its share the evaluation's; the figure is drawn from the points file."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from train import time_to_policy  # noqa: E402


def _run(tmp_path: Path) -> Path:
    run = tmp_path / "run"
    (run / "csv/scalars/counters").mkdir(parents=True)
    (run / "csv/scalars/counters/wall_s.csv").write_text("1000,10.5\n2000,21.0\n3000,33.0\n")
    return run


def test_points_take_the_logged_wall_time_and_the_evaluated_share(tmp_path):
    run, data = _run(tmp_path), tmp_path / "points.json"
    (tmp_path / "bc.json").write_text(json.dumps({"collect_wall_s": 100.0, "wall_s": 20.0}))
    curve = {"seeds": [900000, 900001], "curve": [
        {"decisions": 0, "policy": "checkpoint:bc.pt", "share_pct": 99.0},
        {"decisions": 2000, "policy": "checkpoint:c2.pt", "share_pct": 104.0},
        {"decisions": 3000, "policy": "checkpoint:c3.pt", "share_pct": 111.0}]}
    (tmp_path / "curve.json").write_text(json.dumps(curve))
    time_to_policy.main(["--data", str(data), "from-curve", "--name", "new", "--bc-report", str(tmp_path / "bc.json"),
                         "--run", str(run), "--curve", str(tmp_path / "curve.json")])
    ev = {"summary": {"seeds": [900000], "stats": {"ckpt": {"share_of_reference_pct": 107.5, "n": 10}}}}
    (tmp_path / "eval.json").write_text(json.dumps(ev))
    time_to_policy.main(["--data", str(data), "from-eval", "--name", "old", "--bc-s", "700", "--decisions", "5000",
                         "--wall-s", "4000", "--eval", str(tmp_path / "eval.json"), "--policy", "ckpt"])
    doc = json.loads(data.read_text())
    new, old = doc["recipes"]
    assert new["bc_s"] == 120.0
    assert [(p["decisions"], p["ppo_wall_s"], p["share_pct"]) for p in new["points"]] == [
        (0, 0.0, 99.0), (2000, 21.0, 104.0), (3000, 33.0, 111.0)]
    assert (old["bc_s"], old["points"][0]["share_pct"], old["points"][0]["episodes"]) == (700.0, 107.5, 10)
    out = tmp_path / "fig.png"
    time_to_policy.main(["--data", str(data), "plot", "--out", str(out)])
    assert out.stat().st_size > 10_000


def test_a_decision_count_the_log_lacks_and_an_unknown_policy_are_refused(tmp_path):
    run = _run(tmp_path)
    with pytest.raises(SystemExit, match="no row at 1500"):
        time_to_policy.wall_s_at(run, 1500)
    (tmp_path / "eval.json").write_text(json.dumps({"summary": {"seeds": [1], "stats": {"a": {}}}}))
    with pytest.raises(SystemExit, match="no policy 'b'"):
        time_to_policy.main(["--data", str(tmp_path / "p.json"), "from-eval", "--name", "x", "--bc-s", "1",
                             "--decisions", "1", "--wall-s", "1", "--eval", str(tmp_path / "eval.json"), "--policy", "b"])
