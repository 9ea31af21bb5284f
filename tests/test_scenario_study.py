"""bench/scenario_study.py's conditions as --env-option words: what train/scenario_finetune.sh passes on."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from tipcue.argtypes import key_value
from tipcue.env.config import EnvConfig

ROOT = Path(__file__).resolve().parent.parent


def _study():
    spec = importlib.util.spec_from_file_location("scenario_study", ROOT / "bench" / "scenario_study.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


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
