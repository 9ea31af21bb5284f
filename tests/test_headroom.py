"""bench/headroom.py: the reward ceiling above a reference, against a hand computation."""

from __future__ import annotations

import pytest

from scripts import load_script


def _module():
    return load_script("bench/headroom.py")


def test_ceiling_and_headroom_taken_by_hand():
    rows = [
        {"policy": "greedy", "seed": 1, "total_reward": 80.0, "imaged_pct": 80.0, "rate": 100.0},  # ceiling 100
        {"policy": "greedy", "seed": 2, "total_reward": 50.0, "imaged_pct": 50.0, "rate": 900.0},  # ceiling 100
        {"policy": "rl", "seed": 1, "total_reward": 85.0, "imaged_pct": 85.0, "rate": 100.0},
        {"policy": "rl", "seed": 2, "total_reward": 65.0, "imaged_pct": 65.0, "rate": 900.0},
    ]
    h = _module().headroom({"rows": rows})
    assert h["n"] == 2 and h["ceiling_pct"] == pytest.approx(100 * 200 / 130)
    assert h["by_rate"] == [(100.0, 80.0), (900.0, 50.0)]
    rl = h["policies"]["rl"]
    assert rl["share_pct"] == pytest.approx(100 * 150 / 130)
    assert rl["headroom_taken_pct"] == pytest.approx(100 * (150 - 130) / (200 - 130))


def test_a_missing_reference_names_the_policies():
    with pytest.raises(ValueError, match=r"reference 'greedy'.*\['rl'\]"):
        _module().headroom({"rows": [{"policy": "rl", "seed": 1, "total_reward": 1.0, "imaged_pct": 5.0, "rate": 1.0}]})
