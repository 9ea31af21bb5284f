"""Scan coverage: which targets a nadir-pointed scan reveals.

The scanning instrument sees the ground within ``ground_radius_m`` (default 500 km, great-circle)
of the sub-satellite point. Given the instants at which a satellite was actively scanning with its
boresight near nadir (which instants qualify is the environment's business), a target is revealed
when it lies inside that circle at one of those instants *and* had already appeared then.

The check is exact at the given instants (a compiled pass over the target unit vectors proposes
candidates, the exact central angle decides); pass instants as dense as the scan's time
resolution (the environment's control step, e.g. 1 s: the ground track moves 6.6 km/s).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from scipy.spatial import cKDTree

from tipcue.checks import check_real
from tipcue.orbit.constants import R_EARTH_M

from .geometry import chord_from_central_angle, ground_radius_to_central_angle_rad

#: Default scan field of regard: 500 km ground radius around the sub-satellite point (the paper).
DEFAULT_SCAN_RADIUS_M = 500e3
#: Instants per group of the coverage pass's second filter (:func:`_scan_pairs`).
_GROUP = 8


def scanned_targets(
    target_tree: cKDTree,
    appear_time_s,
    r_sat_ecef_m,
    t_s,
    ground_radius_m: float = DEFAULT_SCAN_RADIUS_M,
) -> np.ndarray:
    """Indices of the targets revealed by scanning at the instants ``t_s``.

    Parameters
    ----------
    target_tree : cKDTree
        Tree over the target unit vectors (ECEF), from :func:`tipcue.mission.build_target_tree`;
        build it once per episode.
    appear_time_s : [T]
        Appearance times [s] of the targets (any order).
    r_sat_ecef_m : [K, 3]
        The satellite's ECEF positions [m] at the scanning instants (above the Earth's surface).
    t_s : [K]
        The instants [s].
    ground_radius_m : float
        Great-circle radius [m] of the scanned circle around the sub-satellite point, in (0, pi R).

    Returns
    -------
    [M] intp, sorted and unique: targets ``j`` with ``central_angle(u_j, r_sat[k]) * R_EARTH_M <=
    ground_radius_m`` and ``appear_time_s[j] <= t_s[k]`` for some ``k``.
    """
    if not isinstance(target_tree, cKDTree) or target_tree.m != 3:
        raise ValueError("target_tree must be a scipy.spatial.cKDTree over [T, 3] unit vectors (build_target_tree)")
    n_tgt = target_tree.n
    appear = np.asarray(appear_time_s, dtype=float)
    if appear.shape != (n_tgt,):
        raise ValueError(f"appear_time_s must have shape [{n_tgt}] (one per target in the tree), got {appear.shape}")
    r = np.asarray(r_sat_ecef_m, dtype=float)
    if r.ndim != 2 or r.shape[1] != 3:
        raise ValueError(f"r_sat_ecef_m must have shape [K, 3], got {r.shape}")
    t = np.asarray(t_s, dtype=float)
    if t.shape != (r.shape[0],):
        raise ValueError(f"t_s must have shape [{r.shape[0]}] (one time per position), got {t.shape}")
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(t))):
        raise ValueError("r_sat_ecef_m and t_s must be finite")
    r_norm = np.linalg.norm(r, axis=1)
    if np.any(r_norm <= R_EARTH_M):
        raise ValueError(f"every r_sat_ecef_m must lie above the Earth's surface (|r| > {R_EARTH_M} m)")
    ground_radius_m = check_real(ground_radius_m, "ground_radius_m (up to pi R_EARTH_M)", 0.0,
                                 math.pi * R_EARTH_M, low_open=True, unit="m")
    if r.shape[0] == 0 or n_tgt == 0:
        return np.zeros(0, dtype=np.intp)
    return scanned_targets_unchecked(target_tree.data, appear, r, t, float(ground_radius_to_central_angle_rad(ground_radius_m)))


#: Bands of equal width in z (so of equal area) of :class:`ZIndex`.
Z_BANDS = 256


class ZIndex:
    """The targets ordered by band of their unit vector's z component (:data:`Z_BANDS` bands of equal
    width, hence area), then by longitude: ``order [T]`` (target indices), ``u [T, 3]``, ``lon [T]``
    [rad] and ``appear_time_s [T]`` in that order, ``band_start [Z_BANDS + 1]`` the first of each
    band. A scan's candidates lie within the cap around its ground track: in the bands its z range
    meets and, in each, in the cap's longitude range, both found by binary search, instead of
    testing every target (:func:`scanned_targets_unchecked`). A band of z alone held 2-5 % of the
    targets per scan; with longitude, about 0.1 %: the cost of a scan then grows with the targets
    near its track, not with all of them (:func:`_scan_pairs_in_band`)."""

    def __init__(self, u_ecef: np.ndarray, appear_time_s: np.ndarray):
        u = np.asarray(u_ecef, dtype=float)
        band = np.minimum((0.5 * (u[:, 2] + 1.0) * Z_BANDS).astype(np.intp), Z_BANDS - 1) if u.size else np.zeros(0, np.intp)
        lon = np.arctan2(u[:, 1], u[:, 0]) if u.size else np.zeros(0)
        self.order = np.lexsort((lon, band)).astype(np.intp)
        self.u = np.ascontiguousarray(u[self.order], dtype=float)
        self.lon = np.ascontiguousarray(lon[self.order])
        self.appear_time_s = np.ascontiguousarray(np.asarray(appear_time_s, dtype=float)[self.order])
        self.band_start = np.searchsorted(band[self.order], np.arange(Z_BANDS + 1), side="left").astype(np.intp)


def scanned_targets_unchecked(u_ecef, appear_time_s, r_sat_ecef_m, t_s, central_angle_rad_max: float,
                              z_index: ZIndex | None = None) -> np.ndarray:  # fmt: skip
    """:func:`scanned_targets` without argument checks, for the environment's per-scan path: the
    target unit vectors ``u_ecef [T, 3]`` (any subset of the targets: the result indexes it), the
    radius as a central angle; the other arguments valid as there (at least one instant). With
    ``z_index`` (a :class:`ZIndex` of ``u_ecef``) only the targets in the scan's band of z are tested:
    the same result."""
    lam = central_angle_rad_max
    p = r_sat_ecef_m / np.linalg.norm(r_sat_ecef_m, axis=1)[:, None]
    # A chord 1e-9 (relative) inside the circle's decides a pair at once (seen: the rounding of
    # the squared chord of unit vectors and of the exact angle is ~1e-15); a chord 1e-9 outside it
    # bounds the candidates. Pairs in between (about none) take the exact great-circle test.
    chord = float(chord_from_central_angle(lam))
    u = np.ascontiguousarray(u_ecef, dtype=float)
    appear = np.ascontiguousarray(appear_time_s, dtype=float)
    t = np.ascontiguousarray(t_s, dtype=float)
    if z_index is None:
        sure, j, k = _scan_pairs(u, appear, p, t, chord * (1.0 - 1e-9), chord * (1.0 + 1e-9), 0, u.shape[0])
        return _decided(sure, j, k, u, appear, p, t, lam)
    zi = z_index
    return scanned_in_band(zi.u, zi.appear_time_s, zi.lon, zi.band_start, zi.order, u, appear, p, t,
                           chord * (1.0 - 1e-9), chord * (1.0 + 1e-9), lam)  # fmt: skip


@numba.njit(cache=True, nogil=True)
def scanned_in_band(z_u, z_appear, z_lon, z_band_start, z_order, u, appear, p, t, chord_in, chord_out, lam):
    """The targets a scan reveals (ascending), compiled: :func:`scanned_targets_unchecked` with a
    :class:`ZIndex` (its arrays ``z_*``), given the unit vectors ``p [K, 3]`` of the sub-satellite
    points at the scanned instants ``t [K]``, the radius ``lam`` [rad] and the chords that decide a
    pair at once (``chord_in``) or bound the candidates (``chord_out``). The env's compiled scan
    completion (:func:`tipcue.env._instants.complete_scans`) and the Python path both call it."""
    sure, maybe_j, maybe_k = _scan_pairs_in_band(z_u, z_appear, p, t, chord_in, chord_out, z_lon, z_band_start, z_order)
    return _decided(sure, maybe_j, maybe_k, u, appear, p, t, lam)


@numba.njit(cache=True, nogil=True)
def _decided(sure, maybe_j, maybe_k, u, appear, p, t, lam):
    """The revealed targets, ascending and unique: ``sure`` (ascending) and the targets of the
    undecided pairs ``(maybe_j, maybe_k)`` whose exact central angle (:func:`_central_angle`) is at
    most ``lam``, appeared by their instant."""
    if maybe_j.size == 0:
        return sure
    extra = np.empty(maybe_j.size, dtype=np.intp)
    m = 0
    for i in range(maybe_j.size):
        j, k = maybe_j[i], maybe_k[i]
        if appear[j] <= t[k] and _central_angle(u, j, p, k) <= lam:
            extra[m] = j
            m += 1
    return np.unique(np.concatenate((sure, extra[:m])))


@numba.njit(cache=True, nogil=True, inline="always")
def _central_angle(u, j, p, k):
    """The angle [rad] between ``u[j]`` and ``p[k]``: ``atan2(|a x b|, a . b)``, accurate near 0 and
    pi (:func:`tipcue.orbit.frames.central_angle_rad`, one pair)."""
    a0, a1, a2 = u[j, 0], u[j, 1], u[j, 2]
    b0, b1, b2 = p[k, 0], p[k, 1], p[k, 2]
    c0, c1, c2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    return math.atan2(math.sqrt(c0 * c0 + c1 * c1 + c2 * c2), a0 * b0 + a1 * b1 + a2 * b2)


@numba.njit(cache=True, nogil=True)
def _cap(p, t, chord_out):
    """The middle instant, the cap's chord radius around its point that holds every instant's
    circle, and the last instant's time."""
    n_k = p.shape[0]
    mid = n_k // 2
    spread = 0.0
    t_max = t[0]
    for k in range(n_k):
        spread = max(spread, math.sqrt(_chord2(p, k, p, mid)))
        t_max = max(t_max, t[k])
    return mid, (chord_out + spread) * (1.0 + 1e-9), t_max


@numba.njit(cache=True, nogil=True)
def _cap_ranges(p_mid, cap, lon_sorted, band_start):
    """The ranges ``[lo, hi)`` of :class:`ZIndex` order that hold every target within chord ``cap`` of
    the unit vector ``p_mid``: in each z band the cap's z range meets, the targets whose longitude
    is within the cap's longitude half-width (all of the band when the cap holds a pole), one range
    or two across the date line. Returns ``ranges [R, 2]``."""
    n_bands = band_start.size - 1
    band = cap * (1.0 + 1e-9) + 1e-12  # a chord bounds the difference of any coordinate
    b_lo = max(0, int(math.floor(0.5 * (p_mid[2] - band + 1.0) * n_bands)))
    b_hi = min(n_bands - 1, int(math.floor(0.5 * (p_mid[2] + band + 1.0) * n_bands)))
    rho = 2.0 * math.asin(min(1.0, 0.5 * band))  # the cap's angular radius
    lat = math.asin(max(-1.0, min(1.0, p_mid[2])))
    all_lon = abs(lat) + rho >= 0.5 * math.pi - 1e-9
    half = math.pi
    if not all_lon:
        ratio = math.sin(rho) / math.cos(lat)
        if ratio >= 1.0:
            all_lon = True
        else:
            half = math.asin(ratio) * (1.0 + 1e-9) + 1e-12
    lon_c = math.atan2(p_mid[1], p_mid[0])
    ranges = np.empty((2 * max(0, b_hi - b_lo + 1), 2), dtype=np.intp)
    n = 0
    for b in range(b_lo, b_hi + 1):
        first, last = band_start[b], band_start[b + 1]
        if first == last:
            continue
        if all_lon:
            ranges[n, 0], ranges[n, 1] = first, last
            n += 1
            continue
        lons = lon_sorted[first:last]
        lo_lon, hi_lon = lon_c - half, lon_c + half  # wrapped into [-pi, pi] (half < pi / 2 here)
        if lo_lon < -math.pi:
            lo_lon += 2.0 * math.pi
        if hi_lon > math.pi:
            hi_lon -= 2.0 * math.pi
        lo = first + np.searchsorted(lons, lo_lon, side="left")
        hi = first + np.searchsorted(lons, hi_lon, side="right")
        if lo_lon <= hi_lon:
            ranges[n, 0], ranges[n, 1] = lo, hi
            n += 1
        else:  # across the date line: [lo, pi] and [-pi, hi]
            ranges[n, 0], ranges[n, 1] = lo, last
            ranges[n + 1, 0], ranges[n + 1, 1] = first, hi
            n += 2
    return ranges[:n]


@numba.njit(cache=True, nogil=True)
def _scan_pairs_in_band(u_sorted, appear_sorted, p, t, chord_in, chord_out, lon_sorted, band_start, z_order):
    """:func:`_scan_pairs` over the targets of :func:`_cap_ranges` (the cap around the middle point
    that holds every instant's circle), read in :class:`ZIndex` order (``*_sorted``); the results as
    target indices, ``sure`` ascending."""
    mid, cap, _ = _cap(p, t, chord_out)
    sure, maybe_j, maybe_k = _scan_pairs_ranges(u_sorted, appear_sorted, p, t, chord_in, chord_out,
                                                _cap_ranges(p[mid], cap, lon_sorted, band_start))  # fmt: skip
    for i in range(sure.size):
        sure[i] = z_order[sure[i]]
    for i in range(maybe_j.size):
        maybe_j[i] = z_order[maybe_j[i]]
    return np.sort(sure), maybe_j, maybe_k


@numba.njit(cache=True, nogil=True)
def _scan_pairs(u, appear, p, t, chord_in, chord_out, lo, hi):
    """:func:`_scan_pairs_ranges` over the targets ``lo <= j < hi``."""
    ranges = np.empty((1, 2), dtype=np.intp)
    ranges[0, 0], ranges[0, 1] = lo, hi
    return _scan_pairs_ranges(u, appear, p, t, chord_in, chord_out, ranges)


@numba.njit(cache=True, nogil=True)
def _scan_pairs_ranges(u, appear, p, t, chord_in, chord_out, ranges):
    """Over the pairs (j, k) of targets ``j`` in the ranges ``[lo, hi)`` (rows of ``ranges``, disjoint
    and ascending within a row) with ``appear[j] <= t[k]``: the
    targets ``j`` (ascending) with a pair
    ``|u_j - p_k| <= chord_in``, and the other pairs with ``|u_j - p_k| <= chord_out`` (to be
    decided exactly). One pass over the targets tests them against the cap around the middle instant's point that holds
    every instant's circle (the triangle inequality of chords: radius ``chord_out + max_k |p_mid -
    p_k|``), then the few inside against each instant: a scan's instants are a short arc of the
    ground track, so the cap holds a small fraction of the targets (the KD-tree this replaces cost
    more to query than this pass over all of them)."""
    n_k = p.shape[0]
    mid, cap, t_max = _cap(p, t, chord_out)
    cap2, in2, out2 = cap * cap, chord_in * chord_in, chord_out * chord_out
    # The instants in groups of _GROUP: a target farther than chord_out + the group's radius from
    # its centre instant's point is farther than chord_out from every point of the group (the
    # triangle inequality again), so its pairs there need no test.
    n_groups = (n_k + _GROUP - 1) // _GROUP
    g_centre = np.empty(n_groups, dtype=np.intp)
    g_reach2 = np.empty(n_groups)
    for g in range(n_groups):
        first, last = g * _GROUP, min((g + 1) * _GROUP, n_k)
        c = (first + last - 1) // 2
        radius = 0.0
        for k in range(first, last):
            radius = max(radius, math.sqrt(_chord2(p, k, p, c)))
        g_centre[g] = c
        reach = (chord_out + radius) * (1.0 + 1e-9)
        g_reach2[g] = reach * reach
    n_cand = 0
    for r in range(ranges.shape[0]):
        n_cand += max(ranges[r, 1] - ranges[r, 0], 0)
    sure = np.empty(n_cand, dtype=np.intp)
    n_sure = 0
    maybe_j = np.empty(16, dtype=np.intp)
    maybe_k = np.empty(16, dtype=np.intp)
    n_maybe = 0
    for r in range(ranges.shape[0]):
        for j in range(ranges[r, 0], ranges[r, 1]):
            if appear[j] > t_max:
                continue
            if _chord2(u, j, p, mid) > cap2:
                continue
            near = False
            for g in range(n_groups):
                if _chord2(u, j, p, g_centre[g]) <= g_reach2[g]:
                    near = True
                    break
            if not near:
                continue
            first_maybe = n_maybe
            for k in range(n_k):
                if appear[j] > t[k]:  # not there yet at k: the pair cannot count
                    continue
                d2 = _chord2(u, j, p, k)
                if d2 <= in2:
                    sure[n_sure] = j
                    n_sure += 1
                    n_maybe = first_maybe  # decided: its undecided pairs are not needed
                    break
                if d2 <= out2:
                    if n_maybe == maybe_j.size:
                        maybe_j = np.concatenate((maybe_j, np.empty_like(maybe_j)))
                        maybe_k = np.concatenate((maybe_k, np.empty_like(maybe_k)))
                    maybe_j[n_maybe] = j
                    maybe_k[n_maybe] = k
                    n_maybe += 1
    return sure[:n_sure].copy(), maybe_j[:n_maybe].copy(), maybe_k[:n_maybe].copy()


@numba.njit(cache=True, nogil=True, inline="always")
def _chord2(u, j, p, k):
    """Squared chord between unit vectors ``u[j]`` and ``p[k]``."""
    return (u[j, 0] - p[k, 0]) ** 2 + (u[j, 1] - p[k, 1]) ** 2 + (u[j, 2] - p[k, 2]) ** 2
