"""Each satellite's current action, as one table: what it is doing and the instants at which that changes.

Instants are control-period indices ``k`` (``t = k Tc``). A satellite runs one action at a time:

* ``SCAN`` started at ``k0``: warm-up ``[k0, k0 + w)``, active ``[k0 + w, k0 + w + a)`` (the instants
  at which the boresight is on nadir are recorded), processing until ``k0 + w + a + p``, when the
  scan completes (:class:`ScanPhases`);
* ``IMAGE`` of a target: the image is taken at the first instant of ``[k_open, k_last]`` at which
  the attitude is settled; the action fails at ``k_last + 1`` if none was;
* ``MASKED`` (a padded slot chosen): ends, unpaid, one period after it started;
* ``IDLE``: between an action's end and the satellite's next decision.

``k_events [S, 3]`` holds the instants at which each action changes phase or ends (the event loop
never skips one of them); unused columns are :data:`NEVER`.
"""

from __future__ import annotations

import dataclasses
import enum

import numpy as np

#: An instant that never comes.
NEVER = np.iinfo(np.int64).max


class ActionKind(enum.IntEnum):
    """What a satellite is doing (also the renderer's activity codes)."""

    IDLE = 0
    SCAN = 1
    IMAGE = 2
    MASKED = 3


# Plain ints for the per-instant queries (an IntEnum member lookup costs a Python call each time).
_IDLE, _SCAN, _IMAGE, _MASKED = (int(k) for k in ActionKind)


@dataclasses.dataclass(frozen=True)
class ScanPhases:
    """The scan action's phases in control periods: warm-up, active (recording) and processing."""

    warmup_k: int
    active_k: int
    processing_k: int

    @property
    def duration_k(self) -> int:
        return self.warmup_k + self.active_k + self.processing_k


class ActionTable:
    """The current action of S satellites (arrays ``[S]``), started and ended through its methods."""

    def __init__(self, n_satellites: int, scan: ScanPhases):
        n = int(n_satellites)
        self.scan = scan
        self.kind = np.full(n, ActionKind.IDLE, dtype=np.int8)
        self.k_start = np.zeros(n, dtype=np.int64)
        self.k_end = np.full(n, NEVER, dtype=np.int64)  # scan end / masked end
        self.k_open = np.full(n, NEVER, dtype=np.int64)  # image: first valid instant
        self.k_last = np.full(n, -1, dtype=np.int64)  # image: last valid instant
        self.target = np.full(n, -1, dtype=np.intp)  # image: the target
        self.k_events = np.full((n, 3), NEVER, dtype=np.int64)

    # ------------------------------------------------------------------ starting and ending
    def _start(self, s: int, k: int, kind: ActionKind) -> np.ndarray:
        self.kind[s] = kind
        self.k_start[s] = k
        self.k_end[s] = NEVER
        self.k_open[s] = NEVER
        self.k_last[s] = -1
        self.target[s] = -1
        ev = self.k_events[s]
        ev[:] = NEVER
        return ev

    def start_scan(self, s: int, k: int) -> None:
        ev = self._start(s, k, _SCAN)
        p = self.scan
        self.k_end[s] = k + p.duration_k
        ev[0], ev[1], ev[2] = k + p.warmup_k, k + p.warmup_k + p.active_k, self.k_end[s]

    def start_masked(self, s: int, k: int) -> None:
        ev = self._start(s, k, _MASKED)
        self.k_end[s] = k + 1
        ev[0] = k + 1

    def start_image(self, s: int, k: int, target: int, k_open: int, k_last: int) -> None:
        ev = self._start(s, k, _IMAGE)
        self.target[s] = target
        self.k_open[s] = k_open
        self.k_last[s] = k_last
        ev[0], ev[1] = k_open, k_last + 1

    def end(self, sats) -> None:
        """The actions of ``sats`` (indices or a mask) are over: the satellites are idle."""
        self.kind[sats] = _IDLE
        self.k_events[sats] = NEVER

    # ------------------------------------------------------------------ who is where at instant k
    def imaging_window_open(self, k: int) -> np.ndarray:
        """``IMAGE`` satellites whose target's window holds ``k`` [S] (bool)."""
        return (self.kind == _IMAGE) & (self.k_open <= k) & (self.k_last >= k)

    def scan_active(self, k: int) -> np.ndarray:
        """``SCAN`` satellites in their active phase at ``k`` [S] (bool)."""
        ks, p = self.k_start, self.scan
        return (self.kind == _SCAN) & (ks + p.warmup_k <= k) & (k < ks + p.warmup_k + p.active_k)

    def imaging(self) -> np.ndarray:
        """``IMAGE`` satellites [S] (bool)."""
        return self.kind == _IMAGE

    def scanning(self) -> np.ndarray:
        """``SCAN`` satellites [S] (bool)."""
        return self.kind == _SCAN

    def scans_ending(self, k: int) -> np.ndarray:
        return (self.kind == _SCAN) & (self.k_end == k)

    def windows_closed(self, k: int) -> np.ndarray:
        """``IMAGE`` satellites whose window closed before ``k`` without an image [S] (bool)."""
        return (self.kind == _IMAGE) & (self.k_last < k)

    def masked_ending(self, k: int) -> np.ndarray:
        return (self.kind == _MASKED) & (self.k_end <= k)

    def next_event_after(self, k: int) -> int:
        """The first phase change or action end after ``k`` (:data:`NEVER` if none)."""
        ev = self.k_events
        return int(np.where(ev > k, ev, NEVER).min())
