"""Access windows: when each satellite sees each target at elevation >= a threshold.

For every (satellite, target) pair, :func:`compute_access_windows` finds the time intervals within
``[t_start_s, t_end_s]`` during which the satellite's elevation seen from the target is at least
``min_elevation_rad`` (default 58 deg), from a precomputed :class:`tipcue.orbit.Ephemeris`, with
both ends refined to within ``tolerance_s / 2`` (default 0.05 s) of the exact crossing on the
ephemeris' interpolated trajectory. Nothing loops over targets (the loops are over a handful of
iterations and over blocks of 16,384 pairs).

Representation (``AccessWindows``)
----------------------------------
One row per window, arrays of shape [W]: ``sat``, ``target``, ``t_open_s``, ``t_close_s``,
``open_clipped``, ``close_clipped``. Each row is a *usable* opportunity: the geometric window
intersected with ``[lower_j, t_end_s]``, where ``lower_j = max(t_start_s, appear_time_s[j])``
(``lower_j = t_start_s`` when no appearance times are given). So

* a window already open at ``t_start_s`` (or when its target appears) has ``t_open_s = lower_j``
  and ``open_clipped = True``; a geometric window that closes before ``lower_j`` is not stored;
* a window still open at ``t_end_s`` has ``t_close_s = t_end_s`` and ``close_clipped = True``;
* otherwise ``t_open_s`` / ``t_close_s`` lie inside the window, at most ``tolerance_s / 2`` from
  the exact rise / set (the refinement reports the inner end of its final bracket, so the
  elevation at both reported ends is >= the threshold).

Rows are sorted by (satellite, open time, target): ``sat_offsets`` slices each satellite's windows
in order of opening. A second index sorted by (satellite, target, open time) answers "the next
window of this pair that closes after t" with ``np.searchsorted``.

Algorithm
---------
1. *Ground-track samples.* Every satellite's sub-satellite unit vector ``p(t)`` (ECEF) on a uniform
   grid of step ``dt <= sample_step_s`` over the interval (``Ephemeris.at_time_major``).
2. *Spatial index.* A target can be in view at time ``t`` only if its central angle to ``p(t)`` is
   <= ``lam_max``, the cap angle of the threshold at the largest sampled satellite radius
   (``lam = arccos(R cos(el) / r) - el``). The nearest sample is within ``dt / 2`` of ``t`` and
   ``p`` moves at most ``omega_max dt / 2`` meanwhile (``omega_max``: the largest sampled
   ground-track rate, padded by 10 %), so every in-view instant lies within ``rho = lam_max +
   1.1 omega_max dt / 2 + 1e-3 rad`` of a sample: one ``cKDTree.sparse_distance_matrix`` between
   the target unit vectors and all samples (chord ``2 sin(rho / 2)``) lists every candidate
   (sample, satellite, target). A run of consecutive samples of one pair is one *pass* (a pass's
   central angle is unimodal; passes of one pair are about half an orbit apart). This is what makes
   the result independent of ``sample_step_s``: the step changes the cost, never the windows.
3. *Peak.* Per pass, from its middle sample, two Gauss-Newton steps on the along-track angle
   (target's along-track offset from the sub-satellite point over the ground-track rate, on the
   exact trajectory) find the closest approach ``t*``, clipped to ``[lower_j, t_end_s]`` (residual
   ~1e-4 s). The pass has a window iff the elevation at ``t*`` reaches the threshold. The closest
   approach is a few hundredths of a second off the elevation peak (radial velocity), so passes
   within 5 m (of the margin ``g`` below) of the threshold get one Newton step onto the true peak
   of ``g``: windows down to about a millisecond are found; no minimum duration comes from the
   sampling.
4. *Rise and set.* Each crossing is bracketed by ``t*`` and ``t* -/+ H`` (``H = 1.5 lam_max /
   omega_min + 1 s`` bounds a window's half-duration), cut to ``[lower_j, t_end_s]``; a cut bracket
   end in view is a clipped window end. All other crossings are refined at once: two safeguarded
   Newton steps from the spherical-triangle estimate ``t* -/+ arccos(cos(lam) / cos(gamma_min)) /
   rate``, one probe ``0.02 tolerance_s`` beyond the Newton iterate (closing the bracket), and
   bisection of the rare brackets still wider than ``tolerance_s / 2``. About three trajectory
   evaluations per crossing and two per pass.

In view means ``g = (r . u - R) - sin(el_min) |r - R u| >= 0`` (the sign of ``sin(el) -
sin(el_min)``), on the ephemeris' own quintic Hermite interpolant evaluated per (time, satellite)
pair (see ``_Trajectories``).
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import math
import os

import numba
import numpy as np

from tipcue.checks import check_real
from tipcue.orbit.constants import OMEGA_EARTH_RAD_S, R_EARTH_M
from tipcue.orbit.frames import eci_to_ecef
from tipcue.orbit.propagator import Ephemeris

from .geometry import chord_from_central_angle, max_central_angle_rad
from .targets import build_target_tree

#: Default imaging field of regard: elevation >= 58 deg (the paper; 435 km ground radius at 800 km).
DEFAULT_MIN_ELEVATION_RAD = math.radians(58.0)
#: Default bound on the error of the refined open / close times [s].
DEFAULT_TOLERANCE_S = 0.1
#: Default ground-track sample step [s] of the spatial index. Any step finds every window (the
#: KD-tree radius grows with the step). Tree hits scale as (lam + x)^2 / x with x = omega dt / 2
#: the motion margin (fewest at x = lam, dt ~ 120 s at 800 km) while passes to refine grow with
#: lam + x; measured over 15 orbits at 1000/h, 60 s is the fastest of 30/60/90/120/180 s
#: (ring-6: 0.29/0.28/0.28/0.29/0.31 s; ring-36: 1.83/1.67/1.71/1.78/1.91 s of CPU).
DEFAULT_SAMPLE_STEP_S = 60.0

_N_CLOSEST_APPROACH_STEPS = 2
_N_NEWTON_STEPS = 2
#: The closing probe's distance past the Newton iterate, as a fraction of the tolerance: the
#: reported (inner) ends lie within this of the crossings whenever Newton has converged.
_PROBE_FRACTION = 0.02
#: Passes out of view by less than this at their closest approach get a peak search [m].
_GRAZING_MARGIN_M = 5.0


# ----------------------------------------------------------------------------- the result
def _check_rows(cols, n_satellites: int, n_targets: int) -> None:
    """Window rows ``(sat, target, t_open_s, t_close_s, open_clipped, close_clipped)``: 1-D, of one
    length, integer indices in range, every window opening no later than it closes."""
    sat, target = cols[0], cols[1]
    if any(c.shape != (sat.size,) for c in cols):
        raise ValueError(f"window rows must be 1-D arrays of one length, got shapes {[c.shape for c in cols]}")
    if sat.size and not (np.issubdtype(sat.dtype, np.integer) and np.issubdtype(target.dtype, np.integer)):
        raise ValueError("sat and target must be integer arrays")
    if sat.size and (sat.min() < 0 or sat.max() >= n_satellites or target.min() < 0 or target.max() >= n_targets):
        raise ValueError(f"sat must be in [0, {n_satellites - 1}] and target in [0, {n_targets - 1}]")
    if not np.all(cols[2] <= cols[3]):
        raise ValueError("every window needs t_open_s <= t_close_s")


def _row_order(sat, target, t_open_s, t_end_s: float) -> np.ndarray:
    """The windows' order: by (sat, open time) as one float key (open times span < t_end_s + 1 s;
    its rounding is far below any time resolution here), then the target index for exact ties."""
    return np.lexsort((target, sat * (abs(float(t_end_s)) + 1.0) + t_open_s))


def _pair_order(sat, target, n_targets: int) -> np.ndarray:
    """Rows in :func:`_row_order` by (sat, target) pair, then open time (a stable sort by pair)."""
    return np.argsort(sat.astype(np.int64) * n_targets + target, kind="stable").astype(np.intp)


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class AccessWindows:
    """Access windows of S satellites to T targets, one row per window (arrays of shape [W]).

    See the module docstring for the semantics of the rows and flags. Construct with
    :func:`compute_access_windows` (or :meth:`from_rows`, which validates, sorts and indexes).
    All arrays are read-only.

    Attributes
    ----------
    n_satellites, n_targets : int
    t_start_s, t_end_s : float
        The interval the windows were computed over.
    min_elevation_rad : float
        The elevation threshold.
    sat, target : [W] intp
        Satellite and target of each window.
    t_open_s, t_close_s : [W] float
        Open and close times [s], ``t_open_s <= t_close_s``.
    open_clipped : [W] bool
        The satellite was already in view at ``t_open_s``, which is ``t_start_s`` or the target's
        appearance time (not a rise).
    close_clipped : [W] bool
        The satellite is still in view at ``t_close_s = t_end_s`` (not a set).
    sat_offsets : [S + 1] intp
        Satellite ``s``'s windows are rows ``sat_offsets[s]:sat_offsets[s + 1]``, by open time.
    pair_order : [W] intp
        Rows sorted by (sat, target, open time); ``pair_key`` [W] int64 (``sat * n_targets +
        target``) and ``pair_close_s`` [W] are the keys and close times in that order (the
        search index of :meth:`next_window`).
    """

    n_satellites: int
    n_targets: int
    t_start_s: float
    t_end_s: float
    min_elevation_rad: float
    sat: np.ndarray
    target: np.ndarray
    t_open_s: np.ndarray
    t_close_s: np.ndarray
    open_clipped: np.ndarray
    close_clipped: np.ndarray
    sat_offsets: np.ndarray
    pair_order: np.ndarray
    pair_key: np.ndarray
    pair_close_s: np.ndarray

    @classmethod
    def from_rows(
        cls,
        n_satellites: int,
        n_targets: int,
        t_start_s: float,
        t_end_s: float,
        min_elevation_rad: float,
        sat,
        target,
        t_open_s,
        t_close_s,
        open_clipped=None,
        close_clipped=None,
    ) -> "AccessWindows":
        """Validate rows, sort them by (sat, open time, target), build the indexes, freeze the arrays.
        ``open_clipped`` / ``close_clipped`` (default: all False) flag the rows whose open / close is
        the interval's edge or the target's appearance rather than a rise / set."""
        sat = np.asarray(sat)
        target = np.asarray(target)
        if open_clipped is None:
            open_clipped = np.zeros(sat.shape, dtype=bool)
        if close_clipped is None:
            close_clipped = np.zeros(sat.shape, dtype=bool)
        cols = [sat, target, np.asarray(t_open_s, dtype=float), np.asarray(t_close_s, dtype=float),
                np.asarray(open_clipped, dtype=bool), np.asarray(close_clipped, dtype=bool)]
        _check_rows(cols, n_satellites, n_targets)
        cols[0] = sat.astype(np.intp)
        cols[1] = target.astype(np.intp)
        order = _row_order(cols[0], cols[1], cols[2], t_end_s)
        sorted_cols = [np.ascontiguousarray(c[order]) for c in cols]
        return cls._indexed(n_satellites, n_targets, t_start_s, t_end_s, min_elevation_rad, sorted_cols,
                            _pair_order(sorted_cols[0], sorted_cols[1], n_targets))  # fmt: skip

    @classmethod
    def _from_sorted_blocks(cls, n_satellites, n_targets, t_start_s, t_end_s, min_elevation_rad, blocks):
        """:meth:`from_rows` of rows that come in blocks of ascending, disjoint satellite ranges, each
        block ``(sat, target, t_open_s, t_close_s, open_clipped, close_clipped, pair_order)`` already in
        :func:`_row_order` with its own :func:`_pair_order`: both orders are satellite-major, so the
        blocks' concatenation is the whole sort, bit for bit (each block sorted on its own thread by
        :func:`compute_access_windows`, not 38 M rows at once)."""
        cols = [np.concatenate([b[c] for b in blocks]) for c in range(6)]
        _check_rows(cols, n_satellites, n_targets)
        ranges = [(b[0][0], b[0][-1]) for b in blocks if b[0].size]
        if any(last >= first for (_, last), (first, _) in zip(ranges, ranges[1:])):
            raise ValueError("blocks must hold ascending, disjoint satellite ranges")
        offsets = np.cumsum([0] + [b[0].size for b in blocks])
        pair_order = np.concatenate([b[6] + offsets[i] for i, b in enumerate(blocks)]).astype(np.intp)
        return cls._indexed(n_satellites, n_targets, t_start_s, t_end_s, min_elevation_rad, cols, pair_order)

    @classmethod
    def _indexed(cls, n_satellites, n_targets, t_start_s, t_end_s, min_elevation_rad, cols, pair_order):
        """The windows of rows ``cols`` in :func:`_row_order` with their :func:`_pair_order`: the
        indexes built, the arrays frozen."""
        sat, target, t_open_s, t_close_s, open_clipped, close_clipped = cols
        sat_offsets = np.searchsorted(sat, np.arange(n_satellites + 1), side="left").astype(np.intp)
        pair_key_rows = sat.astype(np.int64) * n_targets + target
        arrays = dict(sat=sat, target=target, t_open_s=t_open_s, t_close_s=t_close_s, open_clipped=open_clipped,
                      close_clipped=close_clipped, sat_offsets=sat_offsets, pair_order=pair_order,
                      pair_key=pair_key_rows[pair_order], pair_close_s=t_close_s[pair_order])
        for a in arrays.values():
            a.flags.writeable = False
        return cls(n_satellites=int(n_satellites), n_targets=int(n_targets), t_start_s=float(t_start_s),
                   t_end_s=float(t_end_s), min_elevation_rad=float(min_elevation_rad), **arrays)

    def __repr__(self) -> str:
        return (f"AccessWindows(n_windows={self.n_windows}, n_satellites={self.n_satellites}, "
                f"n_targets={self.n_targets}, t_start_s={self.t_start_s}, t_end_s={self.t_end_s}, "
                f"min_elevation_deg={math.degrees(self.min_elevation_rad):.6g})")

    @property
    def n_windows(self) -> int:
        return int(self.sat.shape[0])

    def __len__(self) -> int:
        return self.n_windows

    def satellite_rows(self, sat: int) -> slice:
        """Rows of satellite ``sat``'s windows, in order of opening (then target index)."""
        if not 0 <= sat < self.n_satellites:
            raise ValueError(f"sat must be in [0, {self.n_satellites - 1}], got {sat}")
        return slice(int(self.sat_offsets[sat]), int(self.sat_offsets[sat + 1]))

    def has_opportunity(self, appear_time_s=None) -> np.ndarray:
        """[T] bool: the target has a window (with ``t_close_s > appear_time_s[target]`` when given).

        Windows computed with appearance times already start no earlier than the appearance, so
        without the argument this is "any opportunity after appearing" for them; pass the
        appearance times to ask the same of windows computed without them.
        """
        out = np.zeros(self.n_targets, dtype=bool)
        if appear_time_s is None:
            out[self.target] = True
            return out
        appear = np.asarray(appear_time_s, dtype=float)
        if appear.shape != (self.n_targets,):
            raise ValueError(f"appear_time_s must have shape [{self.n_targets}], got {appear.shape}")
        out[self.target[self.t_close_s > appear[self.target]]] = True
        return out

    def next_window(self, sat, target, t_s) -> np.ndarray:
        """Row of the first window of each (``sat``, ``target``) pair with ``t_close_s > t_s``, or -1.

        Arguments broadcast against each other (e.g. one satellite, an array of targets, one time);
        returns an intp array of the broadcast shape. A pair's windows never overlap, so they are
        ordered by close time as by open time: ``searchsorted`` finds each pair's block, then a
        binary search within the blocks (a few iterations, vectorized over the queries).
        """
        sat_a, tgt_a, t_a = np.broadcast_arrays(np.asarray(sat), np.asarray(target), np.asarray(t_s, dtype=float))
        if sat_a.size and not (np.issubdtype(sat_a.dtype, np.integer) and np.issubdtype(tgt_a.dtype, np.integer)):
            raise ValueError("sat and target must be integers")
        if np.any((sat_a < 0) | (sat_a >= self.n_satellites)):
            raise ValueError(f"sat must be in [0, {self.n_satellites - 1}]")
        if np.any((tgt_a < 0) | (tgt_a >= self.n_targets)):
            raise ValueError(f"target must be in [0, {self.n_targets - 1}]")
        return self.next_window_unchecked(sat_a, tgt_a, t_a)

    def next_window_unchecked(self, sat, target, t_s) -> np.ndarray:
        """:meth:`next_window` without argument checks, for callers that pass valid int arrays of one
        shape (the environment's per-step path)."""
        key = np.asarray(sat, dtype=np.int64) * self.n_targets + np.asarray(target)
        if np.ndim(t_s) == 0:  # one time for all (the usual call): no broadcast copies
            t = np.full(1, t_s, dtype=float)
        else:
            shape = np.broadcast_shapes(key.shape, np.shape(t_s))
            key = np.broadcast_to(key, shape)
            t = np.ascontiguousarray(np.broadcast_to(np.asarray(t_s, dtype=float), shape)).ravel()
        rows = np.empty(key.shape, dtype=np.intp)
        _next_window_kernel(self.pair_key, self.pair_close_s, self.pair_order, np.ascontiguousarray(key).ravel(), t,
                            rows.reshape(-1))
        return rows


@numba.njit(cache=True, nogil=True)
def _next_window_kernel(pair_key, pair_close_s, pair_order, key, t_s, out):
    """Per query q: the row of the first window of pair ``key[q]`` whose close is after ``t_s[q]``
    (``t_s[0]`` for all when it has one element; -1 if none). A pair's windows are contiguous in ``pair_key`` order and sorted by close time:
    two binary searches find the pair's block, a third the first window still open."""
    one_time = t_s.size == 1
    for q in range(key.size):
        out[q] = next_window_row(pair_key, pair_close_s, pair_order, key[q], t_s[0] if one_time else t_s[q])


@numba.njit(cache=True, nogil=True)
def next_window_row(pair_key, pair_close_s, pair_order, key, t_s):
    """The row of the first window of pair ``key`` (``sat * n_targets + target``) whose close is
    after ``t_s``, or -1 (compiled callers: :mod:`tipcue.mission.upcoming`)."""
    lo = np.searchsorted(pair_key, key, side="left")
    end = np.searchsorted(pair_key, key, side="right")
    hi = end
    while lo < hi:
        mid = (lo + hi) // 2
        if pair_close_s[mid] <= t_s:
            lo = mid + 1
        else:
            hi = mid
    return pair_order[lo] if lo < end else -1


# ----------------------------------------------------------------------------- validation
def _check_inputs(ephemeris, theta0_rad, target_u_ecef, t_start_s, t_end_s, appear_time_s, min_elevation_rad,
                  tolerance_s, sample_step_s):
    if not isinstance(ephemeris, Ephemeris):
        raise ValueError(f"ephemeris must be a tipcue.orbit.Ephemeris, got {type(ephemeris).__name__}")
    theta0 = check_real(theta0_rad, "theta0_rad")
    u = np.asarray(target_u_ecef, dtype=float)
    if u.ndim != 2 or u.shape[1] != 3:
        raise ValueError(f"target_u_ecef must have shape [T, 3], got {u.shape}")
    if u.shape[0] and not np.allclose(np.linalg.norm(u, axis=1), 1.0, rtol=0.0, atol=1e-9):
        raise ValueError("target_u_ecef must hold unit vectors (finite, norm 1)")
    t0 = check_real(t_start_s, "t_start_s")
    t1 = ephemeris.duration_s if t_end_s is None else check_real(t_end_s, "t_end_s")
    if not 0.0 <= t0 < t1 <= ephemeris.duration_s:
        raise ValueError(
            f"need 0 <= t_start_s < t_end_s <= ephemeris.duration_s = {ephemeris.duration_s} s, "
            f"got t_start_s = {t0}, t_end_s = {t1}"
        )
    if appear_time_s is not None:
        appear = np.asarray(appear_time_s, dtype=float)
        if appear.shape != (u.shape[0],):
            raise ValueError(f"appear_time_s must have shape [{u.shape[0]}] (one per target), got {appear.shape}")
        if np.any(np.isnan(appear)):
            raise ValueError("appear_time_s must not contain NaN")
    else:
        appear = None
    el = check_real(min_elevation_rad, "min_elevation_rad")
    if not 0.0 < el < 0.5 * math.pi:
        raise ValueError(f"min_elevation_rad must be in (0, pi/2) rad, got {el}")
    tol = check_real(tolerance_s, "tolerance_s")
    if not 1e-6 <= tol <= 10.0:
        raise ValueError(f"tolerance_s must be in [1e-6, 10] s, got {tol}")
    step = check_real(sample_step_s, "sample_step_s")
    if not 1.0 <= step <= 300.0:
        raise ValueError(f"sample_step_s must be in [1, 300] s, got {step}")
    return theta0, u, t0, t1, appear, el, tol, step


# ----------------------------------------------------------------------------- exact geometry
@dataclasses.dataclass(frozen=True, eq=False)
class _Trajectories:
    """The satellites' states from the ephemeris' interpolant, per (time, satellite) pair.

    Arrays here are component-major (``[3, N]``: numpy is several times faster on long rows than on
    rows of 3). Geometry is done in the ECI components of the instant: the target is rotated into ECI
    (one vector instead of two) and the velocity is the Earth-relative one, ``v_eci - omega_E x r_eci``;
    dot products are the same in either frame.
    """

    ephemeris: Ephemeris
    theta0_rad: float

    def at(self, t_s, sat, u_ecef):
        """ECI position [3, N], Earth-relative velocity [3, N] and the target unit vectors rotated into
        ECI [3, N], for satellite ``sat[i]`` and target ``u_ecef[:, i]`` ([3, N]) at time ``t_s[i]``."""
        r, v = self.ephemeris.states_at(t_s, sat)
        v[0] += OMEGA_EARTH_RAD_S * r[1]  # minus omega_E x r
        v[1] -= OMEGA_EARTH_RAD_S * r[0]
        theta = self.theta0_rad + OMEGA_EARTH_RAD_S * t_s
        cos_t, sin_t = np.cos(theta), np.sin(theta)
        u_eci = np.stack([cos_t * u_ecef[0] - sin_t * u_ecef[1], sin_t * u_ecef[0] + cos_t * u_ecef[1], u_ecef[2]])
        return r, v, u_eci


def _dot(a, b):
    """Row-wise dot product of component-major vectors [3, N]."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _elevation_margin(r_m, v_m_s, u, sin_el_min):
    """``g = (r . u - R) - sin(el_min) |r - R u|`` [m] (>= 0 iff elevation >= el_min) and dg/dt [m/s].

    ``r``, ``v`` (Earth-relative) and the target unit vector ``u`` in one frame, component-major [3, N].
    """
    d = r_m - R_EARTH_M * u
    dn = np.sqrt(_dot(d, d))
    g = _dot(r_m, u) - R_EARTH_M - sin_el_min * dn
    g_dot = _dot(v_m_s, u) - sin_el_min * _dot(d, v_m_s) / dn
    return g, g_dot


def _track_frame(r_m, v_m_s):
    """Sub-satellite unit vector p, its rate |dp/dt| [rad/s], the along-track unit vector and |r| [m]
    (Earth-relative velocity; any frame; component-major [3, N])."""
    r_norm = np.sqrt(_dot(r_m, r_m))
    p = r_m / r_norm
    w = (v_m_s - p * _dot(p, v_m_s)) / r_norm
    rate = np.sqrt(_dot(w, w))
    return p, rate, w / rate, r_norm


def _time_to_closest_approach(r_m, v_m_s, u):
    """Along-track angle from the sub-satellite point to ``u`` over the ground-track rate [s]."""
    p, rate, along, _ = _track_frame(r_m, v_m_s)
    phi = np.arctan2(_dot(u, along), _dot(u, p))
    return phi / rate


#: Satellites per KD-tree join (bounds the join's output: ~100,000 hits per satellite at 1000/h).
_SATS_PER_JOIN = 6
#: Pairs evaluated per block: temporaries of a block ([3, 16384] floats, 384 kB) stay in cache,
#: which makes the evaluation about twice as fast as on whole arrays of 10^6 pairs (measured).
_CHUNK = 16384


def _map_chunks(fn, n_out: int, *arrays):
    """``fn`` over blocks of the last axis of ``arrays`` ([N] or [3, N]); concatenates its ``n_out``
    outputs (each [block])."""
    n = arrays[0].shape[-1]
    outs = [np.empty(n) for _ in range(n_out)]
    for a in range(0, n, _CHUNK):
        res = fn(*(x[..., a:a + _CHUNK] for x in arrays))
        for o, r in zip(outs, res):
            o[a:a + _CHUNK] = r
    return outs


def _closest_approach(traj, t_s, r_m, v_m_s, sat, u_ecef, lo_s, hi_s, el_min):
    """Time of closest approach in [lo, hi], the elevation margin there and the half-duration estimate.

    Gauss-Newton on the along-track angle from a first state (r, v, in the frame of ``u_ecef``);
    then, at ``t*``, the spherical-triangle estimate of the window's half-duration
    ``alpha / rate`` with ``cos(lam) = cos(gamma_min) cos(alpha)`` (0 when out of view).
    """
    u_i = u_ecef
    for _ in range(_N_CLOSEST_APPROACH_STEPS):
        t_s = np.clip(t_s + _time_to_closest_approach(r_m, v_m_s, u_i), lo_s, hi_s)
        r_m, v_m_s, u_i = traj.at(t_s, sat, u_ecef)
    g, _ = _elevation_margin(r_m, v_m_s, u_i, math.sin(el_min))
    p, rate, _, r_norm = _track_frame(r_m, v_m_s)
    lam = np.arccos(np.clip(R_EARTH_M * math.cos(el_min) / r_norm, -1.0, 1.0)) - el_min
    cos_gamma = np.clip(_dot(p, u_i), -1.0, 1.0)
    half = np.arccos(np.clip(np.cos(lam) / cos_gamma, -1.0, 1.0)) / rate
    return t_s, g, half


# ----------------------------------------------------------------------------- the pipeline
def _ground_track_samples(ephemeris, theta0, t0, t1, step):
    """Uniform samples (step <= ``step``) over [t0, t1]: times [K], ECEF r, v [K, S, 3]."""
    n_int = max(1, int(math.ceil((t1 - t0) / step - 1e-9)))
    t = np.linspace(t0, t1, n_int + 1)
    r_eci, v_eci = ephemeris.at_time_major(t)
    r_ecef, v_ecef = eci_to_ecef(r_eci, theta0 + OMEGA_EARTH_RAD_S * t[:, None], v_eci)
    return t, r_ecef, v_ecef


def _candidate_passes(t_samp, r_samp, u, lower, rho_rad):
    """One row per pass candidate: (sat, target, sample index at the middle of the pass), sorted
    by sample index, via KD-tree joins.

    Candidates are (sample, satellite, target) triples with central angle <= ``rho_rad``
    (``sparse_distance_matrix`` between a tree of the target unit vectors and a tree of the
    samples of a group of satellites: the groups bound the memory of the join's output). Those
    whose sample precedes the target's lower bound by more than half a step cannot be the sample
    nearest to a usable in-view instant and are dropped. A run of consecutive samples of one pair
    is one pass; its middle sample (within about a step of the closest approach) seeds the
    closest-approach search. Rows come ordered by (sample, satellite) so that later gathers from
    the ephemeris are nearly sequential.
    """
    n_k, n_sat = r_samp.shape[:2]
    p_samp = r_samp / np.linalg.norm(r_samp, axis=-1, keepdims=True)
    earliest = np.where(lower <= t_samp[-1], lower - 0.5 * (t_samp[1] - t_samp[0]), np.inf)
    chord = float(chord_from_central_angle(rho_rad))
    target_tree = build_target_tree(u)
    keys = []
    for s0 in range(0, n_sat, _SATS_PER_JOIN):
        s1 = min(n_sat, s0 + _SATS_PER_JOIN)
        points = np.ascontiguousarray(np.swapaxes(p_samp[:, s0:s1], 0, 1)).reshape(-1, 3)  # q = (s - s0) K + k
        hits = target_tree.sparse_distance_matrix(build_target_tree(points), chord, output_type="ndarray")
        j, q = hits["i"], hits["j"]
        keep = t_samp[q % n_k] >= earliest[j]
        # key = (target * S + sat) * K + k: sorted, a pass is a run of keys increasing by 1 within a pair.
        keys.append(j[keep].astype(np.int64) * (n_sat * n_k) + (q[keep] + s0 * n_k))
    key = np.sort(np.concatenate(keys))
    if key.size == 0:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty, empty
    new_run = np.ones(key.shape, dtype=bool)
    new_run[1:] = (key[1:] != key[:-1] + 1) | (key[1:] % n_k == 0)
    starts = np.flatnonzero(new_run)
    ends = np.append(starts[1:], key.size)
    mid = key[(starts + ends - 1) // 2]
    k = mid % n_k
    s = (mid // n_k) % n_sat
    j = mid // (n_k * n_sat)
    order = np.argsort(k * n_sat + s, kind="stable")
    return s[order].astype(np.intp), j[order].astype(np.intp), k[order].astype(np.intp)


def _climb_to_peak(margin_at, t_star, g_star, sat, u, lo_s, hi_s):
    """Move ``t*`` to the elevation peak for passes just out of view there (in place).

    The closest approach (minimum central angle) precedes or follows the elevation peak by a few
    hundredths of a second (the radial velocity, ~10 m/s, tilts the elevation curve), so a pass
    whose margin at ``t*`` is in [-5 m, 0) may still hold a window of a few milliseconds. One
    Newton step on ``dg/dt = 0``, with a finite-difference second derivative over 0.5 s (g is
    quadratic near its peak to far better than that), finds the peak; ``g_star`` takes the margin
    there when higher. Costs nothing measurable: such passes are a few in 10^5.
    """
    near = np.flatnonzero((g_star < 0.0) & (g_star >= -_GRAZING_MARGIN_M))
    if near.size == 0:
        return
    t, lo, hi = t_star[near], lo_s[near], hi_s[near]
    t_a, t_b = np.clip(t - 0.25, lo, hi), np.clip(t + 0.25, lo, hi)
    g_dot = margin_at(np.concatenate([t, t_a, t_b]), np.tile(sat[near], 3), np.tile(u[:, near], 3))[1]
    g_dot, g_dot_a, g_dot_b = np.split(g_dot, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        g_ddot = (g_dot_b - g_dot_a) / (t_b - t_a)
        t_peak = np.where(g_ddot < 0.0, np.clip(t - g_dot / g_ddot, lo, hi), t)
    g_peak, _ = margin_at(t_peak, sat[near], u[:, near])
    better = g_peak > g_star[near]
    t_star[near[better]] = t_peak[better]
    g_star[near[better]] = g_peak[better]


def _refine_crossings(g_at, t_out, t_in, t_guess, tol):
    """Vectorized root refinement of ``g`` between ``t_out`` (g < 0) and ``t_in`` (g >= 0).

    ``g_at(t, idx)`` evaluates (g, dg/dt) of crossings ``idx`` (None: all) at times ``t``. Safeguarded Newton
    from ``t_guess`` (every evaluation also shrinks the bracket; a step leaving the bracket is
    replaced by its midpoint), then one probe ``0.02 tol`` past the last Newton iterate on the
    side opposite the last evaluated point (which closes the bracket to under ``tol / 2`` when
    Newton has converged), then bisection of whatever bracket is still wider than ``tol / 2``.
    Returns the inner ends ``t_in`` (elevation >= the threshold there), within ``tol / 2`` of the
    crossings.
    """
    t_out = t_out.copy()
    t_in = t_in.copy()
    out_evaluated = np.zeros(t_out.size, dtype=bool)

    def update(t, idx=None):  # idx None: every crossing (no gathers)
        g, g_dot = g_at(t, idx)
        inside = g >= 0.0
        rows = np.arange(t_out.size) if idx is None else idx
        t_in[rows[inside]] = t[inside]
        t_out[rows[~inside]] = t[~inside]
        out_evaluated[rows[~inside]] = True
        return g, g_dot, inside

    t = np.clip(t_guess, np.minimum(t_out, t_in), np.maximum(t_out, t_in))
    inside = np.zeros(t.size, dtype=bool)
    for _ in range(_N_NEWTON_STEPS):
        g, g_dot, inside = update(t)
        lo, hi = np.minimum(t_out, t_in), np.maximum(t_out, t_in)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_new = t - g / g_dot
        ok = np.isfinite(t_new) & (t_new >= lo) & (t_new <= hi)
        t = np.where(ok, t_new, 0.5 * (lo + hi))
    toward_in = np.sign(t_in - t_out)
    probe = t + np.where(inside, -toward_in, toward_in) * (_PROBE_FRACTION * tol)
    update(np.clip(probe, np.minimum(t_out, t_in), np.maximum(t_out, t_in)))
    while True:
        idx = np.flatnonzero(np.abs(t_in - t_out) > 0.5 * tol)
        if idx.size == 0:
            break
        update(0.5 * (t_out[idx] + t_in[idx]), idx)
    unchecked = np.flatnonzero(~out_evaluated)  # bracket ends never evaluated: check they are outside
    if unchecked.size and np.any(g_at(t_out[unchecked], unchecked)[0] >= 0.0):
        raise RuntimeError("access windows: a window outlasted its bracket (internal error, please report)")
    return t_in


def compute_access_windows(
    ephemeris: Ephemeris,
    theta0_rad: float,
    target_u_ecef,
    *,
    t_start_s: float = 0.0,
    t_end_s: float | None = None,
    appear_time_s=None,
    min_elevation_rad: float = DEFAULT_MIN_ELEVATION_RAD,
    tolerance_s: float = DEFAULT_TOLERANCE_S,
    sample_step_s: float = DEFAULT_SAMPLE_STEP_S,
) -> AccessWindows:
    """Every access window of every satellite of ``ephemeris`` to every target, in ``[t_start_s, t_end_s]``.

    Parameters
    ----------
    ephemeris : Ephemeris
        The precomputed trajectories of the S satellites (ECI).
    theta0_rad : float
        Earth rotation angle at t = 0 (ECEF = ECI rotated by ``theta0 + omega_E t`` about z).
    target_u_ecef : [T, 3]
        Target unit vectors (ECEF) on the spherical Earth of radius ``R_EARTH_M``.
    t_start_s : float
        The interval's start, ``0 <= t_start_s < t_end_s`` (default 0).
    t_end_s : float or None
        The interval's end, ``t_end_s <= ephemeris.duration_s`` (default None: the ephemeris's end).
    appear_time_s : [T] or None
        Appearance times: windows are cut to start no earlier than the appearance and windows
        that close before it are dropped (see the module docstring). None: all targets exist.
    min_elevation_rad : float
        Elevation threshold in (0, pi/2) (default 58 deg).
    tolerance_s : float
        Open/close times are within ``tolerance_s / 2`` of the exact crossings (default 0.1 s).
    sample_step_s : float
        Ground-track sample step of the spatial index, in [1, 300] s (default 60 s); it changes
        the cost, not the windows found.

    Returns
    -------
    AccessWindows

    Raises
    ------
    ValueError
        Naming the argument and its allowed range, for bad input.

    Examples
    --------
    An episode of the environment::

        eph = orbit.Ephemeris.compute(*constellation.initial_state_eci(), duration_s=episode_s)
        targets = mission.sample_targets(rng, 1000.0, eph.duration_s)
        windows = mission.compute_access_windows(eph, theta0, targets.u_ecef,
                                                 appear_time_s=targets.appear_time_s)
        counted = windows.has_opportunity()                  # the targets K% and I% count
        rows = windows.next_window(sat, known_ids, t_now)    # [len(known_ids)], -1: none left
        upcoming = known_ids[rows >= 0][np.argsort(windows.t_open_s[rows[rows >= 0]], kind="stable")]
    """
    theta0, u, t0, t1, appear, el_min, tol, step = _check_inputs(
        ephemeris, theta0_rad, target_u_ecef, t_start_s, t_end_s, appear_time_s, min_elevation_rad,
        tolerance_s, sample_step_s)
    n_sat = ephemeris.n_satellites
    n_tgt = u.shape[0]
    lower = np.full(n_tgt, t0) if appear is None else np.maximum(t0, appear)
    sin_el = math.sin(el_min)

    def empty():
        z_i, z_f, z_b = np.zeros(0, np.intp), np.zeros(0), np.zeros(0, bool)
        return AccessWindows.from_rows(n_sat, n_tgt, t0, t1, el_min, z_i, z_i, z_f, z_f, z_b, z_b)

    if n_tgt == 0:
        return empty()

    # 1. Ground-track samples; the bounds of every pass, from all satellites.
    t_samp, r_samp, v_samp = _ground_track_samples(ephemeris, theta0, t0, t1, step)
    _, rate, _, r_norm = _track_frame(r_samp.reshape(-1, 3).T, v_samp.reshape(-1, 3).T)
    lam_max = float(max_central_angle_rad(el_min, r_norm.max()))
    dt = t_samp[1] - t_samp[0]
    rho = lam_max + 1.1 * rate.max() * 0.5 * dt + 1e-3
    half_window_s = 1.5 * lam_max / rate.min() + 1.0
    traj = _Trajectories(ephemeris, theta0)
    # 2-6 by blocks of satellites: each pass is found and refined on its own, and the windows' order
    # is satellite-major, so each block sorts its own rows and their concatenation is the whole
    # order; the blocks bound the memory of the passes in work (at 10,000 satellites and 160,000
    # targets, 38 M windows: all at once peaked at 17.6 GB) and the sorts run on the blocks' threads.
    def block(b0):
        b1 = min(n_sat, b0 + _SATS_PER_BLOCK)
        return _block_windows(traj, t_samp, r_samp[:, b0:b1], v_samp[:, b0:b1], b0, u, lower, rho, t1, el_min,
                              sin_el, half_window_s, tol)  # fmt: skip

    starts = range(0, n_sat, _SATS_PER_BLOCK)
    workers = min(len(starts), _block_threads())
    if workers > 1:  # the blocks' numpy and KD-tree work releases the GIL; results in block order
        with concurrent.futures.ThreadPoolExecutor(max_workers=workers) as pool:
            parts = [part for part in pool.map(block, starts) if part is not None]
    else:
        parts = [part for part in map(block, starts) if part is not None]
    if not parts:
        return empty()
    return AccessWindows._from_sorted_blocks(n_sat, n_tgt, t0, t1, el_min, parts)


#: Satellites per block of :func:`compute_access_windows` (its passes in work at once).
_SATS_PER_BLOCK = 500


def _block_threads() -> int:
    """Threads for the blocks: the cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _block_windows(traj, t_samp, r_samp, v_samp, first_sat, u, lower, rho, t1, el_min, sin_el, half_window_s, tol):
    """Steps 2-6 of :func:`compute_access_windows` for the satellites ``first_sat ..`` whose samples
    are ``r_samp`` / ``v_samp [K, B, 3]``: ``(sat, target, t_open, t_close, open_clipped,
    close_clipped, pair_order)`` of their windows in :func:`_row_order`, or None."""
    # 2. The KD-tree join.
    s, j, k = _candidate_passes(t_samp, r_samp, u, lower, rho)
    if s.size == 0:
        return None
    k_sat = s  # the block's own index of the samples
    s = s + first_sat

    # 3. Closest approach of each pass, clipped to [lower, t1]; a pass has a window iff in view there.
    def margin_at(t, sat, uu):
        return _map_chunks(lambda tc, sc, uc: _elevation_margin(*traj.at(tc, sc, uc), sin_el), 2, t, sat, uu)

    lo_p = lower[j]
    hi_p = np.full(j.size, t1)
    u_w = np.ascontiguousarray(u[j].T)  # [3, N] component-major from here on
    t_star, g_star, half_est = _map_chunks(
        lambda t, r, v, sat, uu, lo_c: _closest_approach(traj, t, r, v, sat, uu, lo_c, t1, el_min), 3,
        t_samp[k], r_samp[k, k_sat].T, v_samp[k, k_sat].T, s, u_w, lo_p)  # from the closest sample, in ECEF
    _climb_to_peak(margin_at, t_star, g_star, s, u_w, lo_p, hi_p)
    has = g_star >= 0.0
    s, j, t_star, half_est, lo_p, u_w = s[has], j[has], t_star[has], half_est[has], lo_p[has], u_w[:, has]
    if s.size == 0:
        return None

    # 4. Brackets [t* - H, t*] and [t*, t* + H], cut to [lower, t1]. Only a cut end can be in view
    #    (H bounds a window's half-duration): evaluate those; in view there means a clipped end.
    lo = np.maximum(lo_p, t_star - half_window_s)
    hi = np.minimum(t1, t_star + half_window_s)
    open_clipped = np.zeros(s.size, dtype=bool)
    close_clipped = np.zeros(s.size, dtype=bool)
    for t_end_cut, cut, clipped in ((lo, lo == lo_p, open_clipped), (hi, hi == t1, close_clipped)):
        idx = np.flatnonzero(cut)
        clipped[idx] = margin_at(t_end_cut[idx], s[idx], u_w[:, idx])[0] >= 0.0

    # 5. Refine every unclipped crossing at once: opens rise before t*, closes set after it.
    ref_open = np.flatnonzero(~open_clipped)
    ref_close = np.flatnonzero(~close_clipped)
    which = np.concatenate([ref_open, ref_close])
    sat_c, u_c = s[which], u_w[:, which]

    def g_at(t, idx):
        if idx is None:
            return margin_at(t, sat_c, u_c)
        return margin_at(t, sat_c[idx], u_c[:, idx])

    t_cross = _refine_crossings(
        g_at,
        t_out=np.concatenate([lo[ref_open], hi[ref_close]]),
        t_in=t_star[which],
        t_guess=np.concatenate([t_star[ref_open] - half_est[ref_open], t_star[ref_close] + half_est[ref_close]]),
        tol=tol,
    )
    t_open = lo.copy()
    t_close = hi.copy()
    t_open[ref_open] = t_cross[: ref_open.size]
    t_close[ref_close] = t_cross[ref_open.size:]
    # A window shorter than the tolerance could report open > close; t* is inside every window.
    t_open = np.minimum(t_open, t_star)
    t_close = np.maximum(t_close, t_star)
    # 6. The block's rows in the windows' order, with its pair order (on this block's thread).
    order = _row_order(s, j, t_open, t1)
    cols = [np.ascontiguousarray(c[order]) for c in (s, j, t_open, t_close, open_clipped, close_clipped)]
    return (*cols, _pair_order(cols[0], cols[1], u.shape[0]))
