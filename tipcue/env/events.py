"""The episode's event log: every decision, image, failed action and scan, as plain rows.

Rows are appended as tuples during the episode (cheap) and turned into numpy structured arrays by
:meth:`EventLog.tables`; :meth:`EventLog.to_json` and :meth:`EventLog.to_csv` save them.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

DECISION_DTYPE = np.dtype([("t_s", "f8"), ("sat", "i4"), ("action", "i4"), ("target", "i8")])
IMAGE_DTYPE = np.dtype([("t_s", "f8"), ("sat", "i4"), ("target", "i8"), ("reward", "f8"), ("first", "?")])
FAILURE_DTYPE = np.dtype([("t_s", "f8"), ("sat", "i4"), ("target", "i8"), ("reason", "U16")])
SCAN_DTYPE = np.dtype([
    ("t_start_s", "f8"), ("t_end_s", "f8"), ("sat", "i4"), ("scanned_instants", "i4"),
    ("revealed", "i4"), ("new", "i4"), ("complete", "?"),
])
#: Why an action ended unpaid: a padded (masked) slot was chosen, the target's window closed before
#: the image, or the satellite heard that the target was already imaged.
FAILURE_REASONS = ("masked", "window_closed", "already_imaged")
FAILED_MASKED, FAILED_WINDOW_CLOSED, FAILED_ALREADY_IMAGED = FAILURE_REASONS


class EventLog:
    def __init__(self, n_satellites: int):
        self.n_satellites = n_satellites
        self.decisions: list[tuple] = []
        self.images: list[tuple] = []
        self.failures: list[tuple] = []
        self.scans: list[tuple] = []
        self.t_end_s: float | None = None

    def decision(self, t_s, sat, action, target) -> None:
        self.decisions.append((t_s, sat, action, target))

    def image(self, t_s, sat, target, reward, first) -> None:
        self.images.append((t_s, sat, target, reward, first))

    def failure(self, t_s, sat, target, reason) -> None:
        self.failures.append((t_s, sat, target, reason))

    def scan(self, t_start_s, t_end_s, sat, scanned_instants, revealed, new, complete=True) -> None:
        self.scans.append((t_start_s, t_end_s, sat, scanned_instants, revealed, new, complete))

    def finish(self, t_s: float, scanning: np.ndarray, scan_start_s: np.ndarray) -> None:
        """Close the log at the end of the episode (scans still running are logged as incomplete)."""
        self.t_end_s = float(t_s)
        for s in np.flatnonzero(scanning):
            self.scan(float(scan_start_s[s]), float(t_s), int(s), 0, 0, 0, complete=False)

    def images_at(self, t_s: float) -> dict[int, int]:
        """``{satellite: target}`` of the images taken at time ``t_s`` (the latest rows)."""
        out = {}
        for t, sat, target, _reward, _first in reversed(self.images):
            if t != t_s:
                break
            out[int(sat)] = int(target)
        return out

    def tables(self) -> dict[str, np.ndarray]:
        return {
            "decisions": np.array(self.decisions, dtype=DECISION_DTYPE),
            "images": np.array(self.images, dtype=IMAGE_DTYPE),
            "failures": np.array(self.failures, dtype=FAILURE_DTYPE),
            "scans": np.array(self.scans, dtype=SCAN_DTYPE),
        }

    def to_json(self, path) -> Path:
        path = Path(path)
        tables = self.tables()
        doc = {name: [dict(zip(t.dtype.names, row.tolist())) for row in t] for name, t in tables.items()}
        doc["t_end_s"] = self.t_end_s
        path.write_text(json.dumps(doc))
        return path

    def to_csv(self, directory) -> list[Path]:
        """One CSV file per table in ``directory`` (created if needed)."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        written = []
        for name, table in self.tables().items():
            path = directory / f"{name}.csv"
            with path.open("w", newline="") as fh:
                writer = csv.writer(fh)
                writer.writerow(table.dtype.names)
                writer.writerows(row.tolist() for row in table)
            written.append(path)
        return written
