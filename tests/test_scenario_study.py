"""bench/scenario_study.py's conditions as --env-option words: what train/scenario_finetune.sh passes on."""

from __future__ import annotations

import json
import math

import pytest

from tipcue.argtypes import key_value
from tipcue.env.config import EnvConfig

from scripts import load_script


def _study():
    return load_script("bench/scenario_study.py")


def test_every_condition_reads_back_as_its_own_fields():
    study = _study()
    for name, _, options in study.CONDITIONS:
        words = study.env_option_words(name)
        read = dict(key_value(w) for w in words)
        assert read == dict(options), name
        assert all(type(read[k]) is type(v) for k, v in options), name  # None stays None, 60.0 a float
        config = EnvConfig(**read)  # every condition is a valid env
        for key, value in options:
            assert getattr(config, key) == value


def test_unknown_condition_names_the_conditions(capsys):
    study = _study()
    with pytest.raises(ValueError, match="unknown condition 'sunset'.*daylight"):
        study.env_option_words("sunset")
    with pytest.raises(SystemExit):
        study.main(["--print-env-options", "sunset"])
    assert "the conditions are" in capsys.readouterr().err


def test_heldout_summary_against_a_hand_computation(tmp_path):
    study = _study()
    rewards = {  # seed: (fine-tune, ring6, greedy)
        1: (110.0, 100.0, 90.0),
        2: (95.0, 100.0, 80.0),
        3: (130.0, 120.0, 100.0),
    }
    rows = [{"policy": policy, "seed": seed, "total_reward": value}
            for seed, values in rewards.items()
            for policy, value in zip(("checkpoint:runs/ring6-land-ft/checkpoint.pt", "ring6", "greedy"), values)]
    path = tmp_path / "ring6-land_heldout_ring6.json"
    path.write_text(json.dumps({"summary": {}, "rows": rows}))
    h = study.heldout_summary(path)
    diffs = [10.0, -5.0, 10.0]
    mean = sum(diffs) / 3
    se = math.sqrt(sum((d - mean) ** 2 for d in diffs) / 2) / math.sqrt(3)
    assert h["n"] == 3 and h["better"] == 2
    assert h["diff_mean"] == pytest.approx(mean) and h["diff_se"] == pytest.approx(se)
    assert h["ft_pct"] == pytest.approx(100 * 335 / 270) and h["base_pct"] == pytest.approx(100 * 320 / 270)
    assert study.heldout_summary(tmp_path / "absent.json") is None
    path.write_text(json.dumps({"summary": {}, "rows": [r for r in rows if r["policy"] != "ring6"]}))
    with pytest.raises(ValueError, match="expected the fine-tune, ring6 and greedy"):
        study.heldout_summary(path)


def test_a_conditions_grid_adds_only_a_shipped_finetune():
    study = _study()
    from tipcue.policies import available_policies

    assert study.finetuned_name("daylight") == "ring6-daylight"
    assert study.finetuned_name("los-relay") == "ring6-los"  # the same episodes as `los` on Ring-6 and String-6
    for name, _, _ in study.CONDITIONS:
        played = study.condition_policies(name, ["greedy", "ring6"])
        extra = [study.finetuned_name(name)] if name != "paper" and study.finetuned_name(name) in available_policies() else []
        assert played == ["greedy", "ring6"] + extra
        assert study.condition_policies(name, ["greedy"], with_finetuned=False) == ["greedy"]
