"""What each satellite knows, and how it hears what the others did.

Each satellite s holds its own known set K_s and imaged set I_s (boolean masks [S, T]). Its own
scans and images enter them at once; the others' arrive only through the communication model:

* ``free`` (the paper): every ``period_s`` seconds each satellite broadcasts the targets it newly
  scanned and imaged since its previous broadcast, and every other satellite hears it.
* ``none``: nothing is ever shared; K_s and I_s evolve only through s's own work.
* ``range``: as ``free``, but a satellite hears a broadcast only when the two satellites are within
  ``range_km`` of each other and the line between them clears the Earth (plus ``grazing_height_km``).

Broadcasts carry only the sender's own new work (nothing is relayed), so in ``range`` mode knowledge
spreads one hop per contact. Broadcast instants are the multiples of ``period_s`` from the epoch.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..checks import check_real
from ..orbit.constants import R_EARTH_M

COMM_MODES = ("free", "none", "range")


@dataclasses.dataclass(frozen=True)
class CommConfig:
    mode: str = "free"
    period_s: float = 50.0
    range_km: float | None = None
    grazing_height_km: float = 100.0

    def __post_init__(self):
        if self.mode not in COMM_MODES:
            raise ValueError(f"comm mode must be one of {COMM_MODES}, got {self.mode!r}")
        check_real(self.period_s, "comm period_s", 0.0, low_open=True, unit="s")
        if self.mode == "range":
            if self.range_km is None:
                raise ValueError("comm mode 'range' needs range_km, a finite number > 0 (got None)")
            check_real(self.range_km, "comm range_km (mode 'range')", 0.0, low_open=True, unit="km")
        elif self.range_km is not None:
            raise ValueError(f"comm range_km is only used with mode 'range' (mode is {self.mode!r})")
        if not (math.isfinite(self.grazing_height_km) and self.grazing_height_km >= 0):
            raise ValueError(f"comm grazing_height_km must be finite and >= 0, got {self.grazing_height_km!r}")


def line_of_sight_links(r_eci_m: np.ndarray, range_m: float, grazing_radius_m: float = R_EARTH_M) -> np.ndarray:
    """Boolean [S, S]: pairs closer than ``range_m`` whose joining segment stays above ``grazing_radius_m``.

    The diagonal is False (a satellite does not talk to itself).
    """
    r = np.asarray(r_eci_m, dtype=float)
    d = r[None, :, :] - r[:, None, :]  # d[i, j] = r_j - r_i
    dist2 = np.sum(d * d, axis=-1)
    # Closest approach of the segment r_i + s d, s in [0, 1], to the Earth's centre.
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.clip(-np.einsum("ik,ijk->ij", r, d) / dist2, 0.0, 1.0)
    s = np.nan_to_num(s)
    closest = r[:, None, :] + s[..., None] * d
    clear = np.sum(closest * closest, axis=-1) > grazing_radius_m**2
    links = (dist2 <= range_m**2) & clear
    np.fill_diagonal(links, False)
    return links


class Knowledge:
    """Per-satellite known and imaged sets with the communication model that updates them."""

    def __init__(self, n_satellites: int, n_targets: int, comm: CommConfig):
        self.comm = comm
        self.n_satellites = n_satellites
        self.known = np.zeros((n_satellites, n_targets), dtype=bool)  # K_s
        self.imaged = np.zeros((n_satellites, n_targets), dtype=bool)  # I_s
        self._pending_known: list[list[np.ndarray]] = [[] for _ in range(n_satellites)]
        self._pending_imaged: list[list[np.ndarray]] = [[] for _ in range(n_satellites)]
        self.broadcasts = 0

    def learn_scanned(self, sat: int, targets: np.ndarray) -> np.ndarray:
        """Add scanned ``targets`` to K_sat at once; returns those that were new to it (queued for broadcast)."""
        targets = np.unique(np.asarray(targets, dtype=np.intp))
        new = targets[~self.known[sat, targets]]
        self.known[sat, new] = True
        if new.size:
            self._pending_known[sat].append(new)
        return new

    def reveal_to_all(self, targets: slice) -> None:
        """Clairvoyant knowledge: ``targets`` join every satellite's K_s at once (nothing to broadcast:
        everyone knows them)."""
        self.known[:, targets] = True

    def learn_imaged(self, sat: int, targets) -> np.ndarray:
        """Add targets (an int or an array) that ``sat`` imaged itself to its I_sat (and K_sat) at once; queued for broadcast.

        Returns those that were not yet in I_sat."""
        if isinstance(targets, (int, np.integer)):  # one image (the event loop's call)
            if self.imaged[sat, targets]:
                return np.zeros(0, dtype=np.intp)
            self.known[sat, targets] = self.imaged[sat, targets] = True
            new = np.array([targets], dtype=np.intp)
            self._pending_imaged[sat].append(new)
            return new
        targets = np.asarray(targets, dtype=np.intp)
        if targets.size > 1:
            targets = np.unique(targets)
        new = targets[~self.imaged[sat, targets]]
        self.known[sat, new] = True
        self.imaged[sat, new] = True
        if new.size:
            self._pending_imaged[sat].append(new)
        return new

    def has_pending(self) -> bool:
        return any(self._pending_known) or any(self._pending_imaged)

    def next_broadcast_time_s(self, t_s: float) -> float:
        """The first broadcast instant strictly after ``t_s`` (inf when nothing is ever shared)."""
        if self.comm.mode == "none":
            return math.inf
        p = self.comm.period_s
        return (math.floor(t_s / p + 1e-9) + 1) * p

    def links(self, r_eci_m: np.ndarray | None = None) -> np.ndarray:
        """Boolean [S, S] (sender, receiver): who hears whom at a broadcast instant."""
        n = self.n_satellites
        if self.comm.mode == "none":
            return np.zeros((n, n), dtype=bool)
        if self.comm.mode == "free":
            return ~np.eye(n, dtype=bool)
        if r_eci_m is None:
            raise ValueError("range-limited communication needs the satellites' positions r_eci_m [S, 3]")
        return line_of_sight_links(r_eci_m, self.comm.range_km * 1e3, R_EARTH_M + self.comm.grazing_height_km * 1e3)

    def broadcast(self, r_eci_m: np.ndarray | None = None):
        """Deliver every satellite's pending news to the satellites that hear it.

        Returns ``(new_known, new_imaged)``: per receiver, the targets that became known-and-not-imaged
        to it, and those that became imaged to it, through this broadcast (sorted, unique).
        """
        n = self.n_satellites
        if self.comm.mode == "range" and r_eci_m is None:
            raise ValueError("range-limited communication needs the satellites' positions r_eci_m [S, 3]")
        self.broadcasts += 1
        empty = np.zeros(0, dtype=np.intp)
        new_known = [empty] * n
        new_imaged = [empty] * n
        if not self.has_pending():
            return new_known, new_imaged
        links = self.links(r_eci_m)
        kinds = ((self._pending_imaged, True), (self._pending_known, False))
        for pending, is_image in kinds:  # images first: a target heard imaged never joins the upcoming list
            senders = [np.full(sum(a.size for a in p), s, dtype=np.intp) for s, p in enumerate(pending) if p]
            if not senders:
                continue
            sender = np.concatenate(senders)
            target = np.concatenate([np.concatenate(p) for p in pending if p])
            heard = links[sender].T  # [receiver, entry]
            for r in np.flatnonzero(heard.any(axis=1)):
                news = np.unique(target[heard[r]])
                if is_image:
                    news = news[~self.imaged[r, news]]
                    self.imaged[r, news] = True
                    self.known[r, news] = True
                    new_imaged[r] = news
                else:
                    news = news[~self.known[r, news]]
                    self.known[r, news] = True
                    new_known[r] = news[~self.imaged[r, news]]
        self._pending_known = [[] for _ in range(n)]
        self._pending_imaged = [[] for _ in range(n)]
        return new_known, new_imaged
