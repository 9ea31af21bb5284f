"""Field-of-regard geometry (elevation <-> central angle <-> ground radius) and scan coverage."""

import math

import numpy as np
import pytest

from tipcue import mission, orbit
from tipcue.orbit import OMEGA_EARTH_RAD_S, R_EARTH_M as R

RNG = np.random.default_rng(20261214)


# ----------------------------------------------------------------------------- geometry
def test_max_central_angle_against_elevation_rad():
    n = 500
    r_sat = R + RNG.uniform(200e3, 2000e3, n)
    el = RNG.uniform(math.radians(1.0), math.radians(89.0), n)
    lam = mission.max_central_angle_rad(el, r_sat)
    # Satellite over the pole, ground point lam away along a meridian: elevation_rad must be el.
    sat = np.stack([np.zeros(n), np.zeros(n), r_sat], axis=1)
    ground = R * np.stack([np.sin(lam), np.zeros(n), np.cos(lam)], axis=1)
    np.testing.assert_allclose(orbit.elevation_rad(sat, ground), el, rtol=0.0, atol=1e-12)
    # And the inverse.
    np.testing.assert_allclose(mission.elevation_from_central_angle_rad(lam, r_sat), el, rtol=0.0, atol=1e-12)
    # Below the horizon too (negative elevations), against elevation_rad.
    gamma = RNG.uniform(0.0, 1.0, n)
    ground = R * np.stack([np.sin(gamma), np.zeros(n), np.cos(gamma)], axis=1)
    np.testing.assert_allclose(
        mission.elevation_from_central_angle_rad(gamma, r_sat), orbit.elevation_rad(sat, ground), atol=1e-12
    )


def test_paper_numbers_at_800_km():
    r = R + 800e3
    # 58 deg elevation is a 435 km ground radius; a 500 km radius is about 54 deg (docs/design.md).
    assert mission.min_elevation_to_ground_radius_m(math.radians(58.0), r) == pytest.approx(435e3, abs=1e3)
    assert math.degrees(mission.ground_radius_to_min_elevation_rad(500e3, r)) == pytest.approx(54.0, abs=0.5)
    lam = mission.ground_radius_to_central_angle_rad(500e3)
    assert mission.central_angle_to_ground_radius_m(lam) == pytest.approx(500e3, rel=1e-15)
    assert mission.chord_from_central_angle(lam) == pytest.approx(2 * math.sin(lam / 2))
    assert mission.max_central_angle_rad(math.pi / 2, r) == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: mission.max_central_angle_rad(-0.1, R + 800e3), "min_elevation_rad"),
        (lambda: mission.max_central_angle_rad(2.0, R + 800e3), "min_elevation_rad"),
        (lambda: mission.max_central_angle_rad(1.0, R - 1.0), "r_sat_m"),
        (lambda: mission.elevation_from_central_angle_rad(-1.0, R + 800e3), "central_angle_rad"),
        (lambda: mission.ground_radius_to_central_angle_rad(-5.0), "ground_radius_m"),
        (lambda: mission.ground_radius_to_central_angle_rad(1e9), "ground_radius_m"),
    ],
)
def test_geometry_bad_inputs(call, match):
    with pytest.raises(ValueError, match=match):
        call()


# ----------------------------------------------------------------------------- scan coverage
@pytest.fixture(scope="module")
def scan_case():
    c = orbit.ring(2)
    eph = orbit.Ephemeris.compute(*c.initial_state_eci(), duration_s=3000.0)
    theta0 = 1.1
    t = np.concatenate([np.arange(1000.0, 1090.0, 1.0), [1500.0, 1533.3, 2100.7]])  # a scan and stray instants
    r_eci, _ = eph.at_time_major(t)
    r_ecef = orbit.eci_to_ecef(r_eci[:, 1], theta0 + OMEGA_EARTH_RAD_S * t)
    # 20,000 uniform targets plus 3,000 scattered within ~700 km of the sampled ground track.
    u_uniform = mission.uniform_unit_vectors(RNG, 20000)
    p = r_ecef / np.linalg.norm(r_ecef, axis=1, keepdims=True)
    near = p[RNG.integers(0, t.size, 3000)] + RNG.normal(scale=0.07, size=(3000, 3))
    u = np.concatenate([u_uniform, near / np.linalg.norm(near, axis=1, keepdims=True)])
    appear = RNG.uniform(900.0, 1200.0, u.shape[0])  # many appear during the scan
    return r_ecef, t, u, appear


def _brute_force_seen(r_ecef, t, u, appear, radius_m):
    lat_s, lon_s, _ = orbit.ecef_to_latlon(r_ecef)
    lat_t, lon_t, _ = orbit.ecef_to_latlon(R * u)
    d = orbit.great_circle_distance_m(lat_s[:, None], lon_s[:, None], lat_t[None], lon_t[None])  # [K, T]
    return d, np.flatnonzero(np.any((d <= radius_m) & (appear[None] <= t[:, None]), axis=0))


@pytest.mark.slow  # 15 scans of 90 s against a brute force over 30,000 targets
@pytest.mark.parametrize("radius_m", [500e3, 1200e3])
def test_scan_in_a_z_band_reveals_what_the_full_pass_and_brute_force_see(radius_m):
    """The env's path (``ZIndex``: only targets in the scan's band of z are tested) over 90 s scans
    all around a polar orbit (equator to pole, where the band is widest in latitude)."""
    from tipcue.mission.geometry import ground_radius_to_central_angle_rad
    from tipcue.mission.scanning import ZIndex, scanned_targets_unchecked

    c = orbit.ring(1, inclination_deg=97.0)
    eph = orbit.Ephemeris.compute(*c.initial_state_eci(), duration_s=6000.0)
    u = mission.uniform_unit_vectors(np.random.default_rng(4), 30000)
    appear = np.random.default_rng(5).uniform(0.0, 6000.0, u.shape[0])
    lam = float(ground_radius_to_central_angle_rad(radius_m))
    index = ZIndex(u, appear)
    total = 0
    for t0 in np.arange(0.0, 5800.0, 400.0):
        t = t0 + np.arange(90.0)
        r_eci, _ = eph.at_time_major(t)
        r_ecef = orbit.eci_to_ecef(r_eci[:, 0], 0.4 + OMEGA_EARTH_RAD_S * t)
        got = scanned_targets_unchecked(u, appear, r_ecef, t, lam, index)
        np.testing.assert_array_equal(got, scanned_targets_unchecked(u, appear, r_ecef, t, lam))
        np.testing.assert_array_equal(got, _brute_force_seen(r_ecef, t, u, appear, radius_m)[1])
        total += got.size
    assert total > 300  # not vacuous


@pytest.mark.parametrize("radius_m", [500e3, 435e3, 1200e3])
def test_scan_reveals_exactly_what_a_brute_force_check_sees(scan_case, radius_m):
    r_ecef, t, u, appear = scan_case
    tree = mission.build_target_tree(u)
    got = mission.scanned_targets(tree, appear, r_ecef, t, ground_radius_m=radius_m)
    d, expected = _brute_force_seen(r_ecef, t, u, appear, radius_m)
    np.testing.assert_array_equal(got, expected)
    assert got.size > 200  # not vacuous
    # Nothing outside the radius at the instants it was credited.
    assert np.all(d[:, got].min(axis=0) <= radius_m)
    # Appearance matters: some targets were in the circle only before they appeared.
    geometric = np.flatnonzero(np.any(d <= radius_m, axis=0))
    assert geometric.size > got.size


def test_scan_edge_cases(scan_case):
    r_ecef, t, u, appear = scan_case
    tree = mission.build_target_tree(u)
    assert mission.scanned_targets(tree, appear, r_ecef[:0], t[:0]).size == 0
    # Before anything appeared, nothing is revealed.
    assert mission.scanned_targets(tree, appear + 1e6, r_ecef, t).size == 0
    # A target exactly at the sub-satellite point is revealed once it has appeared.
    p = r_ecef[5] / np.linalg.norm(r_ecef[5])
    one = mission.build_target_tree(p[None])
    assert mission.scanned_targets(one, [t[5]], r_ecef[5:6], t[5:6]).tolist() == [0]
    assert mission.scanned_targets(one, [t[5] + 1e-6], r_ecef[5:6], t[5:6]).size == 0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(ground_radius_m=0.0), "ground_radius_m"),
        (dict(ground_radius_m=-1.0), "ground_radius_m"),
        (dict(ground_radius_m=float("nan")), "ground_radius_m"),
        (dict(ground_radius_m=1e8), "ground_radius_m"),
        (dict(t_s=np.zeros(2)), "t_s"),
        (dict(r_sat_ecef_m=np.zeros((3, 2))), "r_sat_ecef_m"),
        (dict(r_sat_ecef_m=np.full((3, 3), 1e3)), "above the Earth"),
        (dict(appear_time_s=np.zeros(5)), "appear_time_s"),
        (dict(target_tree=np.zeros((4, 3))), "cKDTree"),
    ],
)
def test_scan_bad_inputs(kwargs, match):
    u = mission.uniform_unit_vectors(np.random.default_rng(0), 4)
    args = dict(target_tree=mission.build_target_tree(u), appear_time_s=np.zeros(4),
                r_sat_ecef_m=np.tile([R + 800e3, 0.0, 0.0], (3, 1)), t_s=np.arange(3.0)) | kwargs
    with pytest.raises(ValueError, match=match):
        mission.scanned_targets(**args)


def test_the_cap_ranges_hold_every_target_within_the_cap():
    """:class:`ZIndex`'s bands and longitudes: for caps all over the sphere (on the date line, at the
    poles, wide and narrow), every target within the cap's chord lies in the ranges found, against a
    brute force over all targets; and the ranges hold few targets more than the cap does."""
    from tipcue.mission.scanning import ZIndex, _cap_ranges

    rng = np.random.default_rng(8)
    u = mission.uniform_unit_vectors(rng, 50000)
    index = ZIndex(u, np.zeros(u.shape[0]))
    centres = np.vstack([mission.uniform_unit_vectors(rng, 300), [[-1.0, 1e-9, 0.0], [-1.0, -1e-9, 0.3],
                                                                  [0.0, 0.0, 1.0], [1e-3, 0.0, -1.0]]])
    centres /= np.linalg.norm(centres, axis=1, keepdims=True)
    held = inside = 0
    for c in centres:
        for cap in (0.01, 0.08, 0.3):
            ranges = _cap_ranges(c, cap, index.lon, index.band_start)
            members = np.zeros(u.shape[0], dtype=bool)
            for lo, hi in ranges:
                members[index.order[lo:hi]] = True
            within = np.linalg.norm(u - c, axis=1) <= cap
            assert members[within].all()
            held += members.sum()
            inside += within.sum()
    assert inside > 10000 and held < 3 * inside
