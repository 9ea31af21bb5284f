"""Access windows against an independent brute-force 1 s elevation scan, plus the look-ups.

The reference samples every satellite's elevation from every target once a second with
``Ephemeris.at_time_major`` and ``orbit.elevation_rad`` (nothing from ``tipcue.mission``), places
each crossing by linear interpolation of the elevation between the two samples around it, and
cuts windows at the interval ends and at appearance times.
"""

import math

import numpy as np
import pytest

from tipcue import mission, orbit
from tipcue.orbit import OMEGA_EARTH_RAD_S, R_EARTH_M as R

EL_MIN = math.radians(58.0)
THETA0 = 0.83
T_START = 1234.5


# ----------------------------------------------------------------------------- the reference
def _elevations(eph, u, t):
    """Elevation of every satellite from every target at times t: float32 [N, S, T] (1e-7 rad, for
    the interpolation) and the exact in-view test ``elevation >= EL_MIN`` in float64."""
    el = np.empty((t.size, eph.n_satellites, u.shape[0]), dtype=np.float32)
    geo = np.empty(el.shape, dtype=bool)
    for a in range(0, t.size, 400):
        tc = t[a:a + 400]
        r_eci, _ = eph.at_time_major(tc)
        r_ecef = orbit.eci_to_ecef(r_eci, THETA0 + OMEGA_EARTH_RAD_S * tc[:, None])
        el64 = orbit.elevation_rad(r_ecef[:, :, None, :], R * u[None, None])
        el[a:a + 400] = el64
        geo[a:a + 400] = el64 >= EL_MIN
    return el, geo


def _interpolate(t, el, i, s, j):
    """Time where the elevation crosses EL_MIN between samples i - 1 and i (linear in time)."""
    e0, e1 = float(el[i - 1, s, j]), float(el[i, s, j])
    return t[i - 1] + (EL_MIN - e0) / (e1 - e0) * (t[i] - t[i - 1])


def brute_force_windows(eph, u, t0, t1, appear=None):
    """Rows (sat, target, open, close, open_clipped, close_clipped) from a 1 s elevation scan."""
    t = np.append(np.arange(t0, t1, 1.0), t1)
    el, geo = _elevations(eph, u, t)
    appear = np.full(u.shape[0], -np.inf) if appear is None else np.asarray(appear)
    vis = geo & (t[:, None, None] >= appear[None, None, :])
    pad = np.zeros((1,) + vis.shape[1:], dtype=bool)
    edges = np.diff(np.concatenate([pad, vis, pad]).astype(np.int8), axis=0)  # +1 rise at i, -1 set after i - 1
    rows = []
    for i, s, j in zip(*np.nonzero(edges == 1)):
        if i == 0:
            t_open, clipped = t0, True
        elif geo[i - 1, s, j]:  # in view before, hidden only by the appearance
            t_open, clipped = appear[j], True
        else:
            t_cross = _interpolate(t, el, i, s, j)
            t_open, clipped = max(t_cross, appear[j]), appear[j] > t_cross
        rows.append([s, j, t_open, clipped])
    closes = {}
    for i, s, j in zip(*np.nonzero(edges == -1)):
        if i == t.size:
            closes.setdefault((s, j), []).append((t1, True))
        else:
            closes.setdefault((s, j), []).append((_interpolate(t, el, i, s, j), False))
    out = []
    for s, j, t_open, clipped in sorted(rows, key=lambda r: (r[0], r[1], r[2])):
        t_close, close_clipped = closes[(s, j)].pop(0)
        out.append((int(s), int(j), float(t_open), float(t_close), bool(clipped), bool(close_clipped)))
    assert all(not v for v in closes.values())
    return out, t


def _elevation_at(eph, sat, u, t):
    r_eci, _ = eph.at_time_major(np.atleast_1d(t))
    r_ecef = orbit.eci_to_ecef(r_eci[np.arange(np.size(t)), sat], THETA0 + OMEGA_EARTH_RAD_S * np.atleast_1d(t))
    return orbit.elevation_rad(r_ecef, R * u)


# ----------------------------------------------------------------------------- the scenario
@pytest.fixture(scope="module")
def case():
    """Ring-6, two orbits from t = 1234.5 s: 200 random targets plus targets under satellites at
    the interval ends (clipped windows) and targets at the edge of the field of regard (grazing)."""
    rng = np.random.default_rng(20261215)
    c = orbit.ring(6)
    eph = orbit.Ephemeris.compute(*c.initial_state_eci(), duration_s=T_START + 2 * float(c.period_s[0]) + 100.0)
    t1 = T_START + 2 * float(c.period_s[0])
    u_random = mission.uniform_unit_vectors(rng, 200)
    # Sub-satellite points at the ends, slightly offset so that they are not exactly at nadir.
    t_ends = np.array([T_START, T_START, t1, t1])
    r_eci, _ = eph.at_time_major(t_ends)
    r_ends = orbit.eci_to_ecef(r_eci[np.arange(4), [0, 3, 1, 4]], THETA0 + OMEGA_EARTH_RAD_S * t_ends)
    u_ends = r_ends / np.linalg.norm(r_ends, axis=1, keepdims=True) + rng.normal(scale=0.01, size=(4, 3))
    # Grazing targets: cross-track offsets of 0.985-1.0 of the cap angle from satellite 2's track.
    t_g = rng.uniform(T_START + 500.0, t1 - 500.0, 12)
    r_g, v_g = eph.at_time_major(t_g)
    r_g, v_g = orbit.eci_to_ecef(r_g[:, 2], THETA0 + OMEGA_EARTH_RAD_S * t_g, v_g[:, 2])
    p = r_g / np.linalg.norm(r_g, axis=1, keepdims=True)
    normal = np.cross(p, v_g)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    lam = mission.max_central_angle_rad(EL_MIN, np.linalg.norm(r_g, axis=1)) * np.linspace(0.985, 1.0, 12)
    u_graze = np.cos(lam)[:, None] * p + np.sin(lam)[:, None] * normal
    u = np.concatenate([u_random, u_ends, u_graze])
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return eph, u, t1


@pytest.fixture(scope="module")
def geometric(case):
    eph, u, t1 = case
    windows = mission.compute_access_windows(eph, THETA0, u, t_start_s=T_START, t_end_s=t1)
    reference, t_samples = brute_force_windows(eph, u, T_START, t1)
    return windows, reference, t_samples


def _match(windows, reference, t_samples, max_dt=0.5):
    """Every reference window is found once, with ends within max_dt and the same flags; return the
    per-end errors and the rows of computed windows the 1 s scan cannot see."""
    rows_of = {}
    for w in range(windows.n_windows):
        rows_of.setdefault((int(windows.sat[w]), int(windows.target[w])), []).append(w)
    used = set()
    errors = []
    for s, j, t_open, t_close, open_clipped, close_clipped in reference:
        hits = [w for w in rows_of.get((s, j), [])
                if windows.t_open_s[w] <= t_close + max_dt and windows.t_close_s[w] >= t_open - max_dt]
        assert len(hits) == 1, f"brute-force window sat {s} target {j} [{t_open}, {t_close}] matched {hits}"
        w = hits[0]
        used.add(w)
        errors.append((windows.t_open_s[w] - t_open, windows.t_close_s[w] - t_close, t_close - t_open))
        assert abs(windows.t_open_s[w] - t_open) <= max_dt and abs(windows.t_close_s[w] - t_close) <= max_dt
        assert bool(windows.open_clipped[w]) == open_clipped and bool(windows.close_clipped[w]) == close_clipped
    unmatched = np.array(sorted(set(range(windows.n_windows)) - used), dtype=int)
    return np.array(errors), unmatched


def test_every_brute_force_window_is_found_and_nothing_else(case, geometric):
    eph, u, t1 = case
    windows, reference, t_samples = geometric
    assert len(reference) > 150  # ~160 random-target windows, 12 grazing, 4 at the ends
    errors, unmatched = _match(windows, reference, t_samples)
    # A window the 1 s scan cannot see must be shorter than 1 s and hold no sample...
    for w in unmatched:
        assert windows.t_close_s[w] - windows.t_open_s[w] < 1.0
        assert not np.any((t_samples >= windows.t_open_s[w]) & (t_samples <= windows.t_close_s[w]))
    # ...and real: in view at its middle.
    if unmatched.size:
        mid = 0.5 * (windows.t_open_s[unmatched] + windows.t_close_s[unmatched])
        assert np.all(_elevation_at(eph, windows.sat[unmatched], u[windows.target[unmatched]], mid) >= EL_MIN - 1e-12)
    # Tighter than the required 0.5 s: the ends agree with the interpolated scan to the tolerance
    # (0.05 s) plus the linear interpolation's error (grazing windows have flat elevation curves).
    long = errors[:, 2] > 20.0
    assert np.all(np.abs(errors[long, :2]) < 0.06)


def test_the_ends_are_within_half_the_tolerance_of_the_crossing(case, geometric):
    """Check the refinement contract with the exact elevation: in view at each reported end, out of
    view tolerance / 2 beyond it (unless the end is clipped)."""
    eph, u, t1 = case
    windows = geometric[0]
    tol = mission.DEFAULT_TOLERANCE_S
    sat, uu = windows.sat, u[windows.target]
    for t_end, clipped, outward in ((windows.t_open_s, windows.open_clipped, -1.0),
                                    (windows.t_close_s, windows.close_clipped, 1.0)):
        assert np.all(_elevation_at(eph, sat, uu, t_end) >= EL_MIN - 1e-9)
        beyond = np.clip(t_end + outward * 0.5 * tol, 0.0, eph.duration_s)
        assert np.all(_elevation_at(eph, sat[~clipped], uu[~clipped], beyond[~clipped]) < EL_MIN)


def test_clipped_and_grazing_windows_are_represented(case, geometric):
    eph, u, t1 = case
    windows = geometric[0]
    at_start = windows.open_clipped
    assert np.all(windows.t_open_s[at_start] == T_START)
    assert set(windows.target[at_start].tolist()) >= {200, 201}
    assert np.all(windows.t_close_s[windows.close_clipped] == t1)
    assert set(windows.target[windows.close_clipped].tolist()) >= {202, 203}
    # Grazing targets 204..215 (0.985..1.0 of the cap angle): short windows, all found.
    grazing = np.isin(windows.target, np.arange(204, 216)) & (windows.sat == 2)
    assert grazing.sum() >= 11
    assert (windows.t_close_s - windows.t_open_s)[grazing].min() < 10.0


def test_windows_start_at_appearance(case, geometric):
    eph, u, t1 = case
    windows, reference, _ = geometric
    rng = np.random.default_rng(5)
    appear = rng.uniform(T_START - 2000.0, t1 + 500.0, u.shape[0])
    # Some targets appear in the middle of a window, one of them of a window open at the start.
    long = [r for r in reference if r[3] - r[2] > 30.0]
    for s, j, t_open, t_close, _, _ in long[:25]:
        appear[j] = 0.5 * (t_open + t_close)
    appear[200] = T_START + 3.0
    cut = mission.compute_access_windows(eph, THETA0, u, t_start_s=T_START, t_end_s=t1, appear_time_s=appear)
    ref_cut, t_samples = brute_force_windows(eph, u, T_START, t1, appear=appear)
    errors, unmatched = _match(cut, ref_cut, t_samples)
    assert np.all(cut.t_open_s >= np.maximum(T_START, appear[cut.target]))
    assert np.all(cut.t_open_s[cut.open_clipped] == np.maximum(T_START, appear[cut.target[cut.open_clipped]]))
    assert np.sum(cut.open_clipped & (cut.t_open_s > T_START)) >= 20
    for w in unmatched:
        assert cut.t_close_s[w] - cut.t_open_s[w] < 1.0
    # The cut windows are the geometric ones intersected with [appearance, t1].
    keep = windows.t_close_s > appear[windows.target]
    assert cut.n_windows == keep.sum()
    np.testing.assert_array_equal(cut.has_opportunity(), windows.has_opportunity(appear))


def test_sample_step_does_not_change_the_windows(case, geometric):
    eph, u, t1 = case
    windows = geometric[0]
    for step in (5.0, 150.0, 300.0):
        other = mission.compute_access_windows(eph, THETA0, u, t_start_s=T_START, t_end_s=t1, sample_step_s=step)
        assert other.n_windows == windows.n_windows
        a = np.lexsort((windows.t_open_s, windows.target, windows.sat))
        b = np.lexsort((other.t_open_s, other.target, other.sat))
        np.testing.assert_array_equal(other.target[b], windows.target[a])
        np.testing.assert_allclose(other.t_open_s[b], windows.t_open_s[a], atol=mission.DEFAULT_TOLERANCE_S / 2)
        np.testing.assert_allclose(other.t_close_s[b], windows.t_close_s[a], atol=mission.DEFAULT_TOLERANCE_S / 2)


def test_blocks_of_satellites_change_nothing(case, geometric, monkeypatch):
    """The windows are computed by blocks of satellites (to bound memory): blocks of one satellite
    give every row of the one-block computation, bit for bit."""
    from tipcue.mission import access

    eph, u, t1 = case
    windows = geometric[0]
    assert eph.n_satellites > 1 and windows.n_windows > 0
    monkeypatch.setattr(access, "_SATS_PER_BLOCK", 1)
    blocked = mission.compute_access_windows(eph, THETA0, u, t_start_s=T_START, t_end_s=t1)
    for name in ("sat", "target", "t_open_s", "t_close_s", "open_clipped", "close_clipped", "sat_offsets", "pair_key"):
        np.testing.assert_array_equal(getattr(blocked, name), getattr(windows, name), err_msg=name)


def test_tight_tolerance(case, geometric):
    eph, u, t1 = case
    fine = mission.compute_access_windows(eph, THETA0, u, t_start_s=T_START, t_end_s=t1, tolerance_s=1e-4)
    sat, uu = fine.sat, u[fine.target]
    opened = ~fine.open_clipped
    assert np.all(_elevation_at(eph, sat, uu, fine.t_open_s) >= EL_MIN - 1e-9)
    assert np.all(_elevation_at(eph, sat[opened], uu[opened], fine.t_open_s[opened] - 5e-5) < EL_MIN)


# ----------------------------------------------------------------------------- the look-ups
def test_rows_are_sorted_per_satellite(geometric):
    windows = geometric[0]
    assert np.all(windows.t_open_s <= windows.t_close_s)
    for s in range(windows.n_satellites):
        rows = windows.satellite_rows(s)
        assert np.all(windows.sat[rows] == s)
        assert np.all(np.diff(windows.t_open_s[rows]) >= 0.0)
    assert windows.sat_offsets[-1] == windows.n_windows
    with pytest.raises(ValueError, match="sat"):
        windows.satellite_rows(6)


def test_next_window_against_a_loop(case, geometric):
    eph, u, t1 = case
    windows = geometric[0]
    rng = np.random.default_rng(9)
    # Pairs that have windows (most queries) and random ones; times spread over the interval.
    w = rng.integers(0, windows.n_windows, 300)
    sat = np.concatenate([windows.sat[w], rng.integers(0, 6, 200)])
    tgt = np.concatenate([windows.target[w], rng.integers(0, u.shape[0], 200)])
    t = np.concatenate([windows.t_close_s[w] + rng.choice([-1.0, 0.0, 1.0], 300) * rng.uniform(0, 3000, 300),
                        rng.uniform(T_START, t1, 200)])
    got = windows.next_window(sat, tgt, t)
    for q in range(sat.size):
        rows = [r for r in range(windows.n_windows)
                if windows.sat[r] == sat[q] and windows.target[r] == tgt[q] and windows.t_close_s[r] > t[q]]
        expected = min(rows, key=lambda r: windows.t_open_s[r]) if rows else -1
        assert got[q] == expected
    assert 100 < np.sum(got >= 0) < sat.size  # found and not-found both exercised
    # Broadcasting: one satellite, many targets, one time.
    one_by_one = [windows.next_window(1, x, T_START) for x in tgt]
    np.testing.assert_array_equal(windows.next_window(1, tgt, T_START), one_by_one)


def test_has_opportunity(case, geometric):
    eph, u, t1 = case
    windows = geometric[0]
    expected = np.zeros(u.shape[0], dtype=bool)
    expected[np.unique(windows.target)] = True
    np.testing.assert_array_equal(windows.has_opportunity(), expected)
    assert 0 < expected.sum() < u.shape[0]
    late = np.full(u.shape[0], t1 + 1.0)
    assert not windows.has_opportunity(late).any()


def test_no_targets_and_no_windows(case):
    eph, u, t1 = case
    empty = mission.compute_access_windows(eph, THETA0, np.zeros((0, 3)))
    assert empty.n_windows == 0 and empty.has_opportunity().shape == (0,)
    # Targets that appear after the interval have no windows.
    none = mission.compute_access_windows(eph, THETA0, u, t_start_s=T_START, t_end_s=t1,
                                          appear_time_s=np.full(u.shape[0], t1 + 1.0))
    assert none.n_windows == 0
    assert np.all(none.next_window(0, np.arange(u.shape[0]), T_START) == -1)


# ----------------------------------------------------------------------------- bad inputs
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(ephemeris="eph"), "ephemeris"),
        (dict(theta0_rad=float("nan")), "theta0_rad"),
        (dict(target_u_ecef=np.zeros((3, 2))), "target_u_ecef"),
        (dict(target_u_ecef=np.ones((3, 3))), "unit vectors"),
        (dict(t_start_s=-1.0), "t_start_s"),
        (dict(t_start_s=500.0, t_end_s=400.0), "t_start_s < t_end_s"),
        (dict(t_end_s=1e9), "duration_s"),
        (dict(appear_time_s=np.zeros(2)), "appear_time_s"),
        (dict(appear_time_s=np.full(3, np.nan)), "appear_time_s"),
        (dict(min_elevation_rad=0.0), "min_elevation_rad"),
        (dict(min_elevation_rad=2.0), "min_elevation_rad"),
        (dict(tolerance_s=0.0), "tolerance_s"),
        (dict(tolerance_s=100.0), "tolerance_s"),
        (dict(sample_step_s=0.5), "sample_step_s"),
        (dict(sample_step_s=1000.0), "sample_step_s"),
        (dict(sample_step_s=True), "sample_step_s"),
    ],
)
def test_bad_inputs_raise(case, kwargs, match):
    eph, u, t1 = case
    args = dict(ephemeris=eph, theta0_rad=THETA0, target_u_ecef=u[:3]) | kwargs
    with pytest.raises(ValueError, match=match):
        mission.compute_access_windows(**args)


def test_millisecond_grazing_windows():
    """Targets a hair inside or outside the field of regard of satellite 0: every window of at
    least 2 ms (dense 0.5 ms scan around the pass) is found, and no window is reported where the
    scan sees none."""
    rng = np.random.default_rng(11)
    eph = orbit.Ephemeris.compute(*orbit.ring(3).initial_state_eci(), duration_s=8000.0)
    n = 40
    t_g = rng.uniform(1000.0, 7000.0, n)
    r_g, v_g = eph.at_time_major(t_g)
    r_g, v_g = orbit.eci_to_ecef(r_g[:, 0], THETA0 + OMEGA_EARTH_RAD_S * t_g, v_g[:, 0])
    p = r_g / np.linalg.norm(r_g, axis=1, keepdims=True)
    normal = np.cross(p, v_g)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    lam = mission.max_central_angle_rad(EL_MIN, np.linalg.norm(r_g, axis=1))
    lam = lam * (1.0 - 10.0 ** rng.uniform(-13.0, -7.0, n) * rng.choice([-1.0, 1.0], n))
    u = np.cos(lam)[:, None] * p + np.sin(lam)[:, None] * normal * rng.choice([-1.0, 1.0], (n, 1))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    windows = mission.compute_access_windows(eph, THETA0, u, t_start_s=0.0, t_end_s=8000.0)
    # Dense scan of every target's pass: times [n, 12000] around t_g, all targets at once.
    step = 5e-4
    t = t_g[:, None] + np.arange(-3.0, 3.0, step)[None, :]
    r_eci, _ = eph.at_time_major(t.ravel())
    r_ecef = orbit.eci_to_ecef(r_eci[:, 0], THETA0 + OMEGA_EARTH_RAD_S * t.ravel()).reshape(t.shape + (3,))
    in_view = orbit.elevation_rad(r_ecef, R * u[:, None, :]) >= EL_MIN  # [n, 12000]
    duration = in_view.sum(axis=1) * step
    first = np.where(in_view.any(axis=1), t[np.arange(n), np.argmax(in_view, axis=1)], np.nan)
    last = np.where(in_view.any(axis=1), t[np.arange(n), t.shape[1] - 1 - np.argmax(in_view[:, ::-1], axis=1)], np.nan)
    # The computed windows of satellite 0 near each t_g (at most one per target).
    near = (windows.sat == 0) & (np.abs(windows.t_open_s - t_g[windows.target]) < 5.0)
    count = np.bincount(windows.target[near], minlength=n)
    assert count.max() <= 1
    row = np.full(n, -1)
    row[windows.target[near]] = np.flatnonzero(near)
    long_enough = duration >= 2e-3
    none = duration == 0.0
    assert np.sum(long_enough & (duration < 0.1)) >= 10 and none.sum() >= 5  # both kinds exercised
    assert np.all(count[long_enough] == 1), f"missed windows of {duration[long_enough & (count == 0)]} s"
    slack = 0.5 * mission.DEFAULT_TOLERANCE_S + step
    assert np.all(np.abs(windows.t_open_s[row[long_enough]] - first[long_enough]) <= slack)
    assert np.all(np.abs(windows.t_close_s[row[long_enough]] - last[long_enough]) <= slack)
    reported = row[none & (count == 1)]
    assert np.all(windows.t_close_s[reported] - windows.t_open_s[reported] < step)


@pytest.mark.parametrize(
    "constellation", [orbit.string(3), orbit.walker(6, 3, 1, 55.0, 550.0)], ids=["string-3", "walker-6"]
)
def test_other_geometries_against_the_brute_force(constellation):
    """Prograde orbits at other altitudes (ground-track rate and Earth rotation differ)."""
    period = float(constellation.period_s[0])
    eph = orbit.Ephemeris.compute(*constellation.initial_state_eci(), duration_s=1.5 * period + 50.0)
    u = mission.uniform_unit_vectors(np.random.default_rng(4), 200)
    windows = mission.compute_access_windows(eph, THETA0, u, t_start_s=10.0, t_end_s=1.5 * period)
    reference, t_samples = brute_force_windows(eph, u, 10.0, 1.5 * period)
    assert len(reference) > 40
    errors, unmatched = _match(windows, reference, t_samples)
    assert unmatched.size == 0 or np.all(windows.t_close_s[unmatched] - windows.t_open_s[unmatched] < 1.0)
    assert np.abs(errors[:, :2]).max() < 0.06


def _random_windows(rng, n_sat, n_tgt, n_rows):
    """Random disjoint windows per (satellite, target) pair."""
    sat, tgt, t_open, t_close = [], [], [], []
    for _ in range(n_rows):
        s, j = int(rng.integers(n_sat)), int(rng.integers(n_tgt))
        start = float(rng.uniform(0, 1000))
        sat.append(s), tgt.append(j), t_open.append(start), t_close.append(start + float(rng.uniform(0, 30)))
    keep = []  # drop overlaps within a pair (windows of one pair are disjoint)
    for i in np.argsort(t_open):
        if all(not (sat[i] == sat[k] and tgt[i] == tgt[k] and t_open[i] <= t_close[k]) for k in keep):
            keep.append(i)
    pick = lambda a: np.asarray(a)[keep]  # noqa: E731
    return mission.AccessWindows.from_rows(n_sat, n_tgt, 0.0, 1100.0, 1.0, pick(sat), pick(tgt), pick(t_open),
                                           pick(t_close), np.zeros(len(keep), bool), np.zeros(len(keep), bool))


@pytest.mark.parametrize("row_of_dtype", [np.int16, np.int32])
def test_upcoming_lists_against_a_plain_loop(row_of_dtype, monkeypatch):
    """Random adds, removes (one target and several), broadcasts' news and reads as time goes on,
    against lists kept by a plain loop over the window rows, with ``row_of`` as int16 (the default
    while one satellite's windows fit) and int32; the lists grow past their initial capacity; a
    pickled copy, and a state pickled when ``row_of`` held the rows themselves, go on the same."""
    import pickle

    from tipcue.mission import upcoming
    from tipcue.mission.upcoming import UpcomingTargets

    rng = np.random.default_rng(5)
    n_sat, n_tgt = 3, 300
    w = _random_windows(rng, n_sat, n_tgt, 3000)
    assert upcoming.row_of_dtype(int(np.diff(w.sat_offsets).max())) == np.int16  # the default here
    assert upcoming.row_of_dtype(32767) == np.int16 and upcoming.row_of_dtype(32768) == np.int32
    monkeypatch.setattr(upcoming, "row_of_dtype", lambda most_rows: row_of_dtype)
    up = UpcomingTargets(w)
    assert up._row_of.dtype == row_of_dtype and w.sat_offsets[1] > 0  # places differ from rows past satellite 0
    listed = [set() for _ in range(n_sat)]  # the reference: targets in each list
    pair_rows = {}
    for r in range(w.n_windows):
        pair_rows.setdefault((int(w.sat[r]), int(w.target[r])), []).append(r)

    def next_row(s, j, t):
        rows = [r for r in pair_rows.get((s, j), []) if w.t_close_s[r] > t]
        return min(rows, key=lambda r: w.t_close_s[r]) if rows else None

    def expected(s, t):
        rows = []
        for j in sorted(listed[s]):
            r = next_row(s, j, t)
            if r is None:
                listed[s].discard(j)
            else:
                rows.append(r)
        return sorted(rows)

    t = 0.0
    for step in range(150):
        t += float(rng.uniform(0, 8))
        s = int(rng.integers(n_sat))
        op = rng.random()
        if op < 0.5:  # targets joining (never held ones), each with its next window
            new = [j for j in rng.choice(n_tgt, size=int(rng.integers(1, 12)), replace=False).tolist()
                   if j not in listed[s]]
            up.add(s, np.array(new, dtype=np.intp), t)
            listed[s] |= {j for j in new if next_row(s, j, t) is not None}
        elif op < 0.7:
            j = int(rng.integers(n_tgt))
            up.remove(s, j)
            listed[s].discard(j)
        elif op < 0.85:
            gone = rng.integers(n_tgt, size=int(rng.integers(1, 20)))
            up.remove(s, gone)
            listed[s] -= set(gone.tolist())
        else:  # a broadcast's news: per receiver, targets leaving then targets joining
            imaged = [np.unique(rng.integers(n_tgt, size=3)) for _ in range(n_sat)]
            known = [np.array(sorted(set(rng.integers(n_tgt, size=4).tolist()) - listed[r] - set(imaged[r].tolist())),
                              dtype=np.intp) for r in range(n_sat)]
            off = lambda parts: np.r_[0, np.cumsum([p.size for p in parts])].astype(np.intp)  # noqa: E731
            up.apply_news(off(imaged), np.concatenate(imaged), off(known), np.concatenate(known), t)
            for r in range(n_sat):
                listed[r] -= set(imaged[r].tolist())
                listed[r] |= {j for j in known[r].tolist() if next_row(r, j, t) is not None}
        if step % 6 == 0:
            for r in range(n_sat):
                assert up.rows(r, t).tolist() == expected(r, t)
        elif step % 3 == 0:  # the observation's read: the first 5 rows of some lists, -1 padded
            sats = np.array([2, 0])
            first, counts = up.first_rows(sats, t, 5)
            for i, r in enumerate(sats.tolist()):
                want = expected(r, t)
                assert counts[i] == len(want) and first[i].tolist() == (want + [-1] * 5)[:5]
    assert up._rows.shape[1] > 64  # grown
    # A copy goes on as the original does; so does a state from before row_of held places (the rows).
    loaded = pickle.loads(pickle.dumps(up))
    state = up.__getstate__()
    del state["_row_of_places"]
    held = state["_row_of"] >= 0
    state["_row_of"] = np.where(held, state["_row_of"] + w.sat_offsets[:-1, None], -1).astype(np.int32)
    old = UpcomingTargets.__new__(UpcomingTargets)
    old.__setstate__(pickle.loads(pickle.dumps(state)))
    t += 50.0
    j = int(np.flatnonzero(held[1])[0])  # a held target of satellite 1 leaves, in both
    for lists in (up, loaded, old):
        lists.remove(1, j)
    listed[1].discard(j)
    for r in range(n_sat):
        assert old.rows(r, t).tolist() == loaded.rows(r, t).tolist() == up.rows(r, t).tolist() == expected(r, t)


def test_blocks_sorted_on_their_own_are_the_whole_sort(case, geometric, monkeypatch):
    """Each block sorts its own rows (AccessWindows._from_sorted_blocks): the same arrays, bit for
    bit, as AccessWindows.from_rows sorting all the rows at once, given them in a shuffled order."""
    from tipcue.mission import access

    eph, u, t1 = case
    monkeypatch.setattr(access, "_SATS_PER_BLOCK", 2)
    blocked = mission.compute_access_windows(eph, THETA0, u, t_start_s=T_START, t_end_s=t1)
    assert blocked.n_windows > 0
    shuffle = np.random.default_rng(0).permutation(blocked.n_windows)
    whole = mission.AccessWindows.from_rows(
        blocked.n_satellites, blocked.n_targets, blocked.t_start_s, blocked.t_end_s, blocked.min_elevation_rad,
        *(getattr(blocked, c)[shuffle] for c in ("sat", "target", "t_open_s", "t_close_s", "open_clipped",
                                                  "close_clipped")))  # fmt: skip
    for name in ("sat", "target", "t_open_s", "t_close_s", "open_clipped", "close_clipped", "sat_offsets",
                 "pair_order", "pair_key", "pair_close_s"):
        np.testing.assert_array_equal(getattr(blocked, name), getattr(whole, name), err_msg=name)
    with pytest.raises(ValueError, match="ascending, disjoint"):
        part = tuple(getattr(blocked, c) for c in ("sat", "target", "t_open_s", "t_close_s", "open_clipped",
                                                   "close_clipped")) + (blocked.pair_order,)  # fmt: skip
        mission.AccessWindows._from_sorted_blocks(blocked.n_satellites, blocked.n_targets, blocked.t_start_s,
                                                  blocked.t_end_s, blocked.min_elevation_rad, [part, part])  # fmt: skip
