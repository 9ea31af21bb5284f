"""The env's default configuration replays the recorded fixed-seed episodes bit for bit.

``tests/data/golden_eventlogs_paper.json`` (see ``tests/eventlog_cases.py``) was recorded before the
house redesign and the decision-path work; refactors and speed-ups must not change one decision,
image, failure or scan, nor a float in them. Cases: ring and string, free and no comm, S = 1, 3, 6,
36, the greedy, scan-when-few and random heuristics and the shipped ``ring6-mlp`` policy.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from eventlog_cases import PAPER_CASES, play

GOLDEN = Path(__file__).parent / "data" / "golden_eventlogs_paper.json"


@pytest.mark.parametrize("case", PAPER_CASES, ids=[c[0] for c in PAPER_CASES])
def test_default_configuration_replays_the_recorded_episodes(case):
    name, fields, policy, seed = case
    expected = json.loads(GOLDEN.read_text())[name]
    got = json.loads(json.dumps(play(fields, policy, seed)))
    assert set(got) == set(expected)
    for table in sorted(expected):
        assert len(got[table]) == len(expected[table]), f"{name}: {table}: {len(got[table])} rows, recorded {len(expected[table])}"
        for i, (row, want) in enumerate(zip(got[table], expected[table])):
            assert row == want, f"{name}: {table} row {i} differs: {row} != recorded {want}"
