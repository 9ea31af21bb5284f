"""The episode's event log: every decision, image, failed action and scan, as plain rows.

Each table's rows live in growable numpy buffers (:class:`EventRows`: float columns and int
columns), appended by the event loop in Python or by its compiled kernel (:mod:`tipcue.env._instants`)
in the same buffers, so the rows keep the order in which they happened. :meth:`EventLog.tables`
gives them as numpy structured arrays, the ``decisions`` / ``images`` / ``failures`` / ``scans``
properties as lists of tuples; :meth:`EventLog.to_json` and :meth:`EventLog.to_csv` save them.
"""

from __future__ import annotations

import collections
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
#: A failure's reason as the int the failures buffer holds (its index in FAILURE_REASONS).
FAILURE_CODE = {reason: code for code, reason in enumerate(FAILURE_REASONS)}

#: Each table's columns, in its dtype's order, as (name, "f" float buffer | "i" int buffer).
_COLUMNS = {
    "decisions": (DECISION_DTYPE, ("f", "i", "i", "i")),
    "images": (IMAGE_DTYPE, ("f", "i", "i", "f", "i")),
    "failures": (FAILURE_DTYPE, ("f", "i", "i", "i")),
    "scans": (SCAN_DTYPE, ("f", "f", "i", "i", "i", "i", "i")),
}
_INITIAL_ROWS = 256
#: The tables' slots in :attr:`EventLog.counts` (the fill counts the compiled loop updates).
TABLES = tuple(_COLUMNS)
N_DECISIONS, N_IMAGES, N_FAILURES, N_SCANS = range(len(TABLES))

#: The log's buffers as the compiled kernels take them (:meth:`EventLog.kernel_rows`): each table's
#: float and int rows and ``counts`` (int64 [4]), the fill count of each, which a kernel advances.
LogRows = collections.namedtuple(
    "LogRows", "decision_f decision_i image_f image_i failure_f failure_i scan_f scan_i counts"
)


class EventRows:
    """One table's rows: ``floats [capacity, F]`` (float64) and ``ints [capacity, I]`` (int64) of
    which the first ``n`` rows are filled; the columns of the table's dtype, split by kind in order.
    ``n`` is ``counts[slot]`` of the log's counts (which compiled kernels advance)."""

    def __init__(self, n_float: int, n_int: int, counts: np.ndarray, slot: int):
        self.floats = np.zeros((_INITIAL_ROWS, n_float))
        self.ints = np.zeros((_INITIAL_ROWS, n_int), dtype=np.int64)
        self._counts = counts
        self._slot = slot

    @property
    def n(self) -> int:
        return int(self._counts[self._slot])

    @n.setter
    def n(self, value: int) -> None:
        self._counts[self._slot] = value

    def reserve(self, k: int) -> None:
        """Room for ``k`` more rows."""
        if self.n + k > len(self.floats):
            size = max(2 * self.floats.shape[0], self.n + k)
            for name in ("floats", "ints"):
                old = getattr(self, name)
                new = np.zeros((size, old.shape[1]), dtype=old.dtype)
                new[: self.n] = old[: self.n]
                setattr(self, name, new)

    def append(self, floats: tuple, ints: tuple) -> None:
        if self.n == self.floats.shape[0]:
            self.reserve(1)
        self.floats[self.n] = floats
        self.ints[self.n] = ints
        self.n += 1


class EventLog:
    def __init__(self, n_satellites: int):
        self.n_satellites = n_satellites
        self.counts = np.zeros(len(TABLES), dtype=np.int64)  # each table's rows so far
        self.rows = {name: EventRows(kinds.count("f"), kinds.count("i"), self.counts, slot)
                     for slot, (name, (_, kinds)) in enumerate(_COLUMNS.items())}  # fmt: skip
        self.t_end_s: float | None = None

    def kernel_rows(self, room: int = 0) -> LogRows:
        """The buffers as the compiled kernels write them, with room for ``room`` more rows in each
        table (a buffer's growth replaces it: ask again after a growth)."""
        rows = self.rows
        decisions, images, failures, scans = rows["decisions"], rows["images"], rows["failures"], rows["scans"]
        if room:
            for table in (decisions, images, failures, scans):
                table.reserve(room)
        cached = self.__dict__.get("_kernel_rows")
        if (cached is None or cached.decision_f is not decisions.floats or cached.image_f is not images.floats
                or cached.failure_f is not failures.floats or cached.scan_f is not scans.floats):  # fmt: skip
            cached = self._kernel_rows = LogRows(decisions.floats, decisions.ints, images.floats, images.ints,
                                                 failures.floats, failures.ints, scans.floats, scans.ints,
                                                 self.counts)  # fmt: skip
        return cached

    # ------------------------------------------------------------------ appending
    def decision(self, t_s, sat, action, target) -> None:
        self.rows["decisions"].append((t_s,), (sat, action, target))

    def image(self, t_s, sat, target, reward, first) -> None:
        self.rows["images"].append((t_s, reward), (sat, target, first))

    def failure(self, t_s, sat, target, reason) -> None:
        self.rows["failures"].append((t_s,), (sat, target, FAILURE_CODE[reason]))

    def scan(self, t_start_s, t_end_s, sat, scanned_instants, revealed, new, complete=True) -> None:
        self.rows["scans"].append((t_start_s, t_end_s), (sat, scanned_instants, revealed, new, complete))

    def finish(self, t_s: float, scanning: np.ndarray, scan_start_s: np.ndarray) -> None:
        """Close the log at the end of the episode (scans still running are logged as incomplete)."""
        self.t_end_s = float(t_s)
        for s in np.flatnonzero(scanning):
            self.scan(float(scan_start_s[s]), float(t_s), int(s), 0, 0, 0, complete=False)

    # ------------------------------------------------------------------ reading
    def table(self, name: str) -> np.ndarray:
        """One table (``"decisions"``, ``"images"``, ``"failures"`` or ``"scans"``) as a structured array."""
        if name not in _COLUMNS:
            raise ValueError(f"unknown event table {name!r}; the tables are {list(_COLUMNS)}")
        dtype, kinds = _COLUMNS[name]
        rows = self.rows[name]
        n = rows.n
        out = np.zeros(n, dtype=dtype)
        i_float = i_int = 0
        for field, kind in zip(dtype.names, kinds):
            if kind == "f":
                out[field] = rows.floats[:n, i_float]
                i_float += 1
            else:
                col = rows.ints[:n, i_int]
                i_int += 1
                out[field] = np.asarray(FAILURE_REASONS)[col] if field == "reason" else col
        return out

    def tables(self) -> dict[str, np.ndarray]:
        return {name: self.table(name) for name in _COLUMNS}

    def count(self, name: str) -> int:
        """The number of rows of one table so far."""
        if name not in _COLUMNS:
            raise ValueError(f"unknown event table {name!r}; the tables are {list(_COLUMNS)}")
        return self.rows[name].n

    @property
    def decisions(self) -> list[tuple]:
        """``(t_s, sat, action, target)`` rows (a new list)."""
        return self.table("decisions").tolist()

    @property
    def images(self) -> list[tuple]:
        """``(t_s, sat, target, reward, first)`` rows (a new list)."""
        return self.table("images").tolist()

    @property
    def failures(self) -> list[tuple]:
        """``(t_s, sat, target, reason)`` rows (a new list)."""
        return self.table("failures").tolist()

    @property
    def scans(self) -> list[tuple]:
        """``(t_start_s, t_end_s, sat, scanned_instants, revealed, new, complete)`` rows (a new list)."""
        return self.table("scans").tolist()

    def images_at(self, t_s: float) -> dict[int, int]:
        """``{satellite: target}`` of the images taken at time ``t_s`` (the latest rows)."""
        rows = self.rows["images"]
        out = {}
        for i in range(rows.n - 1, -1, -1):
            if rows.floats[i, 0] != t_s:
                break
            out[int(rows.ints[i, 0])] = int(rows.ints[i, 1])
        return out

    def to_json(self, path) -> Path:
        """The tables as one JSON document at ``path`` (its folder created if needed)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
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
