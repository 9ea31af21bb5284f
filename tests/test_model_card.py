"""train/model_card.py's fine-tune card: every number it states comes from the run folder and the
evaluations, checked here against numbers worked out by hand."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from train.model_card import _paired, finetune_card  # noqa: E402


def _run(tmp_path: Path) -> Path:
    run = tmp_path / "ring6-land-ft"
    counters = run / "csv" / "scalars" / "counters"
    counters.mkdir(parents=True)
    (counters / "decisions.csv").write_text("100,100\n512000,512000\n")
    (counters / "wall_s.csv").write_text("100,1.0\n512000,640.0\n")
    cfg = {"n_obs_targets": 32, "hidden": [64, 64], "activation": "tanh", "policy_arch": "slots",
           "env_options": {"targets": "land"}, "env_mixture": "constellation=ring,string n_satellites=6 rate=100-1000",
           "mixture_weighting": "satellite", "episode_orbits": 15.0, "value_warmup_updates": 20, "gamma": 0.995,
           "lmbda": 0.95, "clip_eps": 0.2, "epochs": 8, "minibatch_size": 512, "frames_per_batch": 4096,
           "lr": 1e-4, "lr_final": 1e-5, "total_frames": 500000, "workers": 2, "envs_per_worker": 4}
    (run / "config.json").write_text(json.dumps(cfg))
    return run


def _evaluation(rewards: dict) -> dict:
    """train/evaluate.py's JSON for rewards ``{policy: [per seed]}`` against greedy (summary by hand)."""
    seeds = list(range(900000, 900000 + len(rewards["greedy"])))
    rows = [{"policy": p, "seed": s, "total_reward": v, "rate": 100.0 + 100 * i}
            for p, values in rewards.items() for i, (s, v) in enumerate(zip(seeds, values))]
    stats = {}
    g = rewards["greedy"]
    for p, values in rewards.items():
        d = [a - b for a, b in zip(values, g)]
        m = sum(d) / len(d)
        mean = sum(values) / len(values)
        stats[p] = {"mean": mean, "std": math.sqrt(sum((v - mean) ** 2 for v in values) / (len(values) - 1)),
                    "n": len(values), "share_of_reference_pct": 100 * sum(values) / sum(g), "paired_diff_mean": m,
                    "paired_diff_se": math.sqrt(sum((x - m) ** 2 for x in d) / (len(d) - 1)) / math.sqrt(len(d)),
                    "episodes_better": sum(x > 0 for x in d)}
    return {"summary": {"reference": "greedy", "seeds": seeds, "stats": stats}, "rows": rows}


def test_paired_difference_by_hand():
    rows = [{"policy": "a", "seed": 1, "total_reward": 12.0}, {"policy": "b", "seed": 1, "total_reward": 10.0},
            {"policy": "a", "seed": 2, "total_reward": 9.0}, {"policy": "b", "seed": 2, "total_reward": 10.0},
            {"policy": "a", "seed": 3, "total_reward": 5.0}]  # seed 3: only a, left out
    d = _paired(rows, "a", "b")
    assert d["n"] == 2 and d["better"] == 1
    assert math.isclose(d["mean"], 0.5) and math.isclose(d["se"], math.sqrt(4.5) / math.sqrt(2))
    assert math.isclose(d["share_pct"], 105.0)


def test_finetune_card_states_the_runs_numbers(tmp_path):
    run = _run(tmp_path)
    ring = _evaluation({"checkpoint:runs/ring6-land-ft/checkpoint.pt": [1200.0, 900.0, 1500.0],
                        "ring6": [1100.0, 950.0, 1400.0], "greedy": [1000.0, 800.0, 1300.0]})
    text = finetune_card("ring6-land", "land", run, {"Ring-6": ring})
    assert "`EnvConfig(targets='land')`" in text
    assert "512,000 by PPO under `land`" in text
    assert "10.7 min of PPO loop" in text and "800 decisions/s" in text  # 640 s; 512,000 / 640
    assert "lr from 0.0001 to 1e-05 on a line to 500,000 frames" in text
    # the fine-tune: 3,600 of greedy's 3,100 = 116.1 %; against ring6 (3,450): +50 mean of (100, -50, 100)
    assert "| **ring6-land** | 1,200.0 ± 300.0 | 116.1 % |" in text
    se = math.sqrt(((100 - 50) ** 2 + (-50 - 50) ** 2 + (100 - 50) ** 2) / 2) / math.sqrt(3)
    assert f"Against `ring6` on the same episodes: +50.0 ± {se:.1f} (s.e.), 104.3 % of its reward, better in 2/3." in text
    assert "rates 100-300/h" in text
