"""Each satellite's upcoming targets: its known, not-yet-imaged targets whose next access window
has not closed, ordered by that window's open time (the paper's N upcoming targets).

Held incrementally: one sorted array of window rows per satellite, updated when targets join or
leave K_s \\ I_s and when a held window closes (the target moves on to its next window, if any).
Window rows of one satellite are numbered in order of opening (:class:`AccessWindows` sorts them by
satellite, open time, target), so sorting rows sorts by open time.
"""

from __future__ import annotations

import numpy as np

from .access import AccessWindows


class UpcomingTargets:
    def __init__(self, windows: AccessWindows):
        self.windows = windows
        self._rows = [np.zeros(0, dtype=np.intp) for _ in range(windows.n_satellites)]
        # Earliest close time of each satellite's held windows: nothing to move on before it.
        self._next_close_s = np.full(windows.n_satellites, np.inf)
        # held[s, j]: target j is in satellite s's list (cheap rejection in remove()).
        self._held = np.zeros((windows.n_satellites, windows.n_targets), dtype=bool)

    def _set(self, sat: int, rows: np.ndarray) -> None:
        self._held[sat, self.windows.target[self._rows[sat]]] = False
        self._rows[sat] = rows
        self._held[sat, self.windows.target[rows]] = True
        self._next_close_s[sat] = self.windows.t_close_s[rows].min() if rows.size else np.inf

    def add(self, sat: int, targets: np.ndarray, t_s: float) -> None:
        """Targets that just joined K_sat \\ I_sat (not already held) enter with their next window."""
        targets = np.asarray(targets, dtype=np.intp)
        if targets.size == 0:
            return
        rows = self.windows.next_window_unchecked(np.full(targets.size, sat), targets, t_s)
        rows = rows[rows >= 0]
        if rows.size:  # new targets, so new rows: a sort of both is their union
            self._rows[sat] = np.sort(np.concatenate((self._rows[sat], rows)))
            self._held[sat, self.windows.target[rows]] = True
            self._next_close_s[sat] = min(self._next_close_s[sat], self.windows.t_close_s[rows].min())

    def remove(self, sat: int, targets: np.ndarray) -> None:
        """Targets (an int or an array) that left K_sat \\ I_sat (imaged, by ``sat`` or as it heard)."""
        rows = self._rows[sat]
        if isinstance(targets, (int, np.integer)):  # one image (the event loop's call)
            if not self._held[sat, targets]:
                return
            kept = rows[self.windows.target[rows] != targets]
        else:
            targets = np.asarray(targets, dtype=np.intp)
            if not (targets.size and self._held[sat, targets].any()):
                return
            held = self.windows.target[rows]
            if targets.size <= 16:  # a few targets: one broadcast comparison beats np.isin's set-up
                drop = (held[:, None] == targets[None, :]).any(axis=1)
            else:
                drop = np.isin(held, targets)
            kept = rows[~drop]
        self._rows[sat] = kept
        self._held[sat, targets] = False  # none of them is held now
        self._next_close_s[sat] = self.windows.t_close_s[kept].min() if kept.size else np.inf

    def rows(self, sat: int, t_s: float) -> np.ndarray:
        """All held window rows of ``sat`` at time ``t_s``, in order of opening (closed ones moved on)."""
        rows = self._rows[sat]
        if self._next_close_s[sat] <= t_s:
            closed = self.windows.t_close_s[rows] <= t_s
            moving = self.windows.target[rows[closed]]
            nxt = self.windows.next_window_unchecked(np.full(moving.size, sat), moving, t_s)
            rows = np.sort(np.concatenate((rows[~closed], nxt[nxt >= 0])))  # other targets: disjoint
            self._set(sat, rows)
        return rows
