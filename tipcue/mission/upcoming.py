"""Each satellite's upcoming targets: its known, not-yet-imaged targets whose next access window
has not closed, ordered by that window's open time (the paper's N upcoming targets).

Held incrementally: one sorted list of window rows per satellite, updated when targets join or
leave K_s \\ I_s and when a held window closes (the target moves on to its next window, if any).
Window rows of one satellite are numbered in order of opening (:class:`AccessWindows` sorts them by
satellite, open time, target), so sorting rows sorts by open time.

The lists are flat arrays updated by compiled kernels (the event loop's per-image and
per-broadcast calls): ``rows [S, capacity]`` of which row ``s`` holds satellite s's list in its
first ``n[s]`` entries (ascending), ``row_of [S, T]`` (the row of target j in s's list, -1: none;
a removal finds its place by binary search) and the earliest close time of each list (nothing
moves on before it). The capacity grows as lists do. ``row_of`` holds a row as its place among
the satellite's own windows (``row - sat_offsets[s]``, below the most windows of one satellite), so
int16 where that fits: it is the largest of the env's dense satellite x target arrays (at 10,000
satellites and 159,000 targets, 3.2 GB as int16, 6.4 GB as int32).
"""

from __future__ import annotations

import collections

import numba
import numpy as np

from .access import AccessWindows, next_window_row

_INITIAL_CAPACITY = 64

#: The upcoming lists as the compiled kernels take them (:meth:`UpcomingTargets.kernel_rows`): the
#: lists ``rows [S, capacity]``, their lengths ``n [S]``, ``row_of [S, T]`` (int16 or int32: a row's
#: place among its satellite's windows, :func:`_held_row`), each list's least close time
#: ``next_close_s [S]``, and the windows' lookup (:class:`AccessWindows`' arrays, ``n_targets``, the
#: longest a list can be ``most_rows``, each satellite's first row ``sat_offsets [S + 1]``).
UpcomingRows = collections.namedtuple(
    "UpcomingRows",
    "rows n row_of next_close_s window_target window_t_close_s pair_key pair_close_s pair_order n_targets most_rows "
    "sat_offsets",
    defaults=(None,),  # a record pickled before sat_offsets (UpcomingTargets.__setstate__ makes it again)
)


def _most_rows(windows: AccessWindows) -> int:
    """The longest a list can be: one row per target, each with a window of the satellite, so at most
    the satellite's windows (the room of a broadcast's worst case, all its news to one list)."""
    return int(np.diff(windows.sat_offsets).max(initial=0))


class UpcomingTargets:
    def __init__(self, windows: AccessWindows):
        self.windows = windows
        n_sat = windows.n_satellites
        self._rows = np.zeros((n_sat, _INITIAL_CAPACITY), dtype=np.intp)
        self._n = np.zeros(n_sat, dtype=np.intp)
        # Earliest close time of each satellite's held windows: nothing to move on before it.
        self._next_close_s = np.full(n_sat, np.inf)
        self.most_rows = _most_rows(windows)
        # row_of[s, j]: the row of target j in satellite s's list, as its place among s's windows
        # (-1: not in it); int16 when the most windows of one satellite fit.
        self._row_of = np.full((n_sat, windows.n_targets), -1, dtype=row_of_dtype(self.most_rows))
        self._row_of_places = True  # (a state pickled before held the rows themselves: __setstate__)

    def __getstate__(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k != "_kernel_rows"}  # a cache, made again

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if "most_rows" not in state:  # pickled before the bound existed
            self.most_rows = _most_rows(self.windows)
        if state["_row_of"].dtype == np.int32 and "_row_of_places" not in state:  # pickled holding the rows
            rows = state["_row_of"]
            places = rows - self.windows.sat_offsets[:-1, None]
            self._row_of = np.where(rows >= 0, places, -1).astype(row_of_dtype(self.most_rows))
        self._row_of_places = True
        self._kernel_rows = None

    def _grow(self, need: int) -> None:
        """Room for ``need`` rows in every list (a kernel that found too little room changed nothing)."""
        cap = self._rows.shape[1]
        grown = np.zeros((self._rows.shape[0], max(min(2 * cap, self.most_rows), need)), dtype=np.intp)
        grown[:, :cap] = self._rows
        self._rows = grown
        self._kernel_rows = None

    def reserve(self, k: int) -> None:
        """Room for ``k`` more rows in every list (before a compiled call that may add as many)."""
        need = min(int(self._n.max(initial=0)) + int(k), self.most_rows)
        if need > self._rows.shape[1]:
            self._grow(need)

    def kernel_rows(self) -> "UpcomingRows":
        """The lists' arrays and the windows' lookup as the compiled kernels read and update them
        (this module's; the env's compiled event loop: :func:`remove_held`, :func:`first_rows_into`).
        A list's growth replaces ``rows``: ask again after any call here."""
        rows = self.__dict__.get("_kernel_rows")
        if rows is None:  # made again after a growth
            w = self.windows
            rows = self._kernel_rows = UpcomingRows(self._rows, self._n, self._row_of, self._next_close_s, w.target,
                                                    w.t_close_s, w.pair_key, w.pair_close_s, w.pair_order,
                                                    w.n_targets, self.most_rows, w.sat_offsets)  # fmt: skip
        return rows

    def add(self, sat: int, targets: np.ndarray, t_s: float) -> None:
        """Targets that just joined K_sat \\ I_sat (not already held) enter with their next window."""
        targets = np.asarray(targets, dtype=np.intp)
        if targets.size == 0:
            return
        while need := _add(self.kernel_rows(), int(sat), targets, float(t_s)):
            self._grow(need)

    def remove(self, sat: int, targets) -> None:
        """Targets (an int or an array) that left K_sat \\ I_sat (imaged, by ``sat`` or as it heard)."""
        if isinstance(targets, (int, np.integer)):  # one image (the event loop's call)
            if self._row_of[sat, targets] >= 0:  # held (the place, not the row: test only its sign)
                remove_held(self.kernel_rows(), int(sat), int(targets))
            return
        targets = np.asarray(targets, dtype=np.intp)
        if targets.size:
            _remove(self.kernel_rows(), int(sat), targets)

    def apply_news(self, imaged_offsets, imaged_targets, known_offsets, known_targets, t_s: float) -> None:
        """A broadcast's news (:meth:`tipcue.mission.Knowledge.broadcast_arrays`), every receiver at
        once: receiver r's heard-imaged targets ``imaged_targets[imaged_offsets[r]:imaged_offsets[r +
        1]]`` leave its list, then its newly known, not imaged ones (``known_*`` alike) enter it."""
        args = (imaged_offsets, imaged_targets, known_offsets, known_targets, float(t_s))
        while need := _apply_news(self.kernel_rows(), *args):
            self._grow(need)

    def first_rows(self, sats: np.ndarray, t_s: float, n: int):
        """For satellites ``sats [M]`` at ``t_s``: the first ``n`` rows of each list ``[M, n]``
        (-1 past its end) and each list's length ``[M]`` (one compiled call; closed ones moved on)."""
        sats = np.asarray(sats, dtype=np.intp)
        out = np.empty((sats.size, n), dtype=np.intp)
        counts = np.empty(sats.size, dtype=np.intp)
        first_rows_into(self.kernel_rows(), sats, float(t_s), out, counts)
        return out, counts

    def rows(self, sat: int, t_s: float) -> np.ndarray:
        """All held window rows of ``sat`` at time ``t_s``, in order of opening (closed ones moved
        on; a copy)."""
        if self._next_close_s[sat] <= t_s:
            _move_on(self.kernel_rows(), int(sat), float(t_s))
        return self._rows[sat, : self._n[sat]].copy()


def row_of_dtype(most_rows: int) -> type:
    """``row_of``'s dtype for lists of at most ``most_rows`` rows: int16 when a place among one
    satellite's windows fits, else int32."""
    return np.int16 if most_rows <= np.iinfo(np.int16).max else np.int32


# ----------------------------------------------------------------------------- compiled updates
# Every kernel keeps the invariants: rows[s, :n[s]] ascending, row_of[s, j] the row of target j
# there (-1: none; :func:`_held_row`, :func:`_hold`), next_close[s] the least close time of those
# rows (inf when none).
@numba.njit(cache=True, nogil=True)
def _held_row(up, s, j):
    """The window row of target ``j`` in s's list, -1: not in it."""
    place = up.row_of[s, j]
    return up.sat_offsets[s] + place if place >= 0 else -1


@numba.njit(cache=True, nogil=True)
def _hold(up, s, j, row):
    """Target ``j`` is in s's list with window row ``row`` (-1: not in it)."""
    up.row_of[s, j] = row - up.sat_offsets[s] if row >= 0 else -1


@numba.njit(cache=True, nogil=True)
def _least_close(rows, n, win_close, s):
    least = np.inf
    for i in range(n[s]):
        least = min(least, win_close[rows[s, i]])
    return least


@numba.njit(cache=True, nogil=True)
def _merge_in(rows, s, m, new):
    """``rows[s, :m]`` (ascending) and ``new`` (ascending, disjoint from it) into ``rows[s, :m +
    new.size]``, ascending: a merge from the back, in place."""
    i, k = m - 1, new.size - 1
    for out in range(m + new.size - 1, -1, -1):
        if k < 0:
            break
        if i >= 0 and rows[s, i] > new[k]:
            rows[s, out] = rows[s, i]
            i -= 1
        else:
            rows[s, out] = new[k]
            k -= 1


@numba.njit(cache=True, nogil=True)
def _add(up, s, targets, t_s):
    """Returns 0, or (changing nothing) the capacity the list needs first."""
    rows, n, next_close, win_close = up.rows, up.n, up.next_close_s, up.window_t_close_s
    pair_key, pair_close, pair_order, n_targets = up.pair_key, up.pair_close_s, up.pair_order, up.n_targets
    need = min(n[s] + targets.size, up.most_rows)  # one row per target with a window: most_rows bounds a list
    if need > rows.shape[1]:
        return need
    new = np.empty(targets.size, dtype=np.intp)
    k = 0
    for q in range(targets.size):
        row = next_window_row(pair_key, pair_close, pair_order, s * n_targets + targets[q], t_s)
        if row >= 0:
            new[k] = row
            k += 1
            _hold(up, s, targets[q], row)
            next_close[s] = min(next_close[s], win_close[row])
    if k:  # new targets, so new rows: merged into the list
        _merge_in(rows, s, n[s], np.sort(new[:k]))
        n[s] += k
    return 0


@numba.njit(cache=True, nogil=True)
def _remove(up, s, targets):
    """The held ones of ``targets`` leave s's list: one pass over the list (not one shift of it per
    target, as :func:`remove_held` does), the least close time looked up once."""
    rows, n, next_close, win_close = up.rows, up.n, up.next_close_s, up.window_t_close_s
    gone = np.empty(targets.size, dtype=np.intp)
    m = 0
    for q in range(targets.size):
        row = _held_row(up, s, targets[q])
        if row >= 0:
            _hold(up, s, targets[q], -1)
            gone[m] = row
            m += 1
    if m == 0:
        return
    gone = np.sort(gone[:m])
    kept = i_gone = 0
    least_gone = np.inf
    for i in range(n[s]):
        row = rows[s, i]
        if i_gone < m and row == gone[i_gone]:
            i_gone += 1
            least_gone = min(least_gone, win_close[row])
        else:
            rows[s, kept] = row
            kept += 1
    n[s] = kept
    if least_gone == next_close[s]:
        next_close[s] = _least_close(rows, n, win_close, s)


@numba.njit(cache=True, nogil=True)
def remove_held(up, s, target):
    """Held target ``target`` leaves s's list (compiled callers: ``up`` is
    :meth:`UpcomingTargets.kernel_rows`): its row is found by binary search (the list is sorted) and
    the least close time is looked up again only if that row held it."""
    rows, n, next_close, win_close = up.rows, up.n, up.next_close_s, up.window_t_close_s
    row = _held_row(up, s, target)
    _hold(up, s, target, -1)
    m = n[s]
    i = np.searchsorted(rows[s, :m], row)
    for q in range(i, m - 1):  # shift the tail left (in place: each entry moves to a read one)
        rows[s, q] = rows[s, q + 1]
    n[s] = m - 1
    if win_close[row] == next_close[s]:
        next_close[s] = _least_close(rows, n, win_close, s)


@numba.njit(cache=True, nogil=True)
def _move_on(up, s, t_s):
    """The targets whose held window closed by ``t_s`` move on to their next window (or leave)."""
    rows, n, next_close, win_target, win_close = up.rows, up.n, up.next_close_s, up.window_target, up.window_t_close_s
    pair_key, pair_close, pair_order, n_targets = up.pair_key, up.pair_close_s, up.pair_order, up.n_targets
    m = n[s]
    moved = np.empty(m, dtype=np.intp)
    n_moved = kept = 0
    for i in range(m):
        row = rows[s, i]
        if win_close[row] <= t_s:
            target = win_target[row]
            nxt = next_window_row(pair_key, pair_close, pair_order, s * n_targets + target, t_s)
            _hold(up, s, target, nxt)  # -1: no window left, it leaves the list
            if nxt >= 0:
                moved[n_moved] = nxt
                n_moved += 1
        else:
            rows[s, kept] = row
            kept += 1
    _merge_in(rows, s, kept, np.sort(moved[:n_moved]))  # other targets: disjoint rows
    n[s] = kept + n_moved
    next_close[s] = _least_close(rows, n, win_close, s)


@numba.njit(cache=True, nogil=True)
def _apply_news(up, imaged_offsets, imaged_targets, known_offsets, known_targets, t_s):
    """Returns 0, or (changing nothing) the capacity the lists need first."""
    rows, n, most_rows = up.rows, up.n, up.most_rows
    need = 0
    for r in range(n.size):  # at most one row per target with a window: most_rows bounds every list
        need = max(need, min(n[r] + known_offsets[r + 1] - known_offsets[r], most_rows))
    if need > rows.shape[1]:
        return need
    for r in range(n.size):
        lo, hi = imaged_offsets[r], imaged_offsets[r + 1]
        if hi > lo:
            _remove(up, r, imaged_targets[lo:hi])
        lo, hi = known_offsets[r], known_offsets[r + 1]
        if hi > lo:
            _add(up, r, known_targets[lo:hi], t_s)
    return 0


@numba.njit(cache=True, nogil=True)
def first_rows_into(up, sats, t_s, out, counts):
    """:meth:`UpcomingTargets.first_rows` into ``out [M, n]`` and ``counts [M]`` (closed ones moved on)."""
    rows, n, next_close = up.rows, up.n, up.next_close_s
    for i in range(sats.size):
        s = sats[i]
        if next_close[s] <= t_s:
            _move_on(up, s, t_s)
        counts[i] = n[s]
        for k in range(out.shape[1]):
            out[i, k] = rows[s, k] if k < n[s] else -1
