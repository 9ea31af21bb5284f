"""Frames, elements and ground geometry: round trips and hand-worked cases."""

import datetime as dt
import math

import numpy as np
import pytest

from tipcue import orbit
from tipcue.orbit import OMEGA_EARTH_RAD_S, R_EARTH_M as R

RNG = np.random.default_rng(20261213)


def _random_leo_states(n):
    r = RNG.normal(size=(n, 3))
    r *= (R + RNG.uniform(300e3, 2000e3, size=(n, 1))) / np.linalg.norm(r, axis=1, keepdims=True)
    v = RNG.normal(size=(n, 3)) * 4e3
    return r, v


def test_eci_ecef_round_trip_positions_and_velocities():
    r, v = _random_leo_states(200)
    theta = RNG.uniform(-10.0, 10.0, size=200)
    r_e, v_e = orbit.eci_to_ecef(r, theta, v)
    r_back, v_back = orbit.ecef_to_eci(r_e, theta, v_e)
    np.testing.assert_allclose(r_back, r, rtol=1e-12, atol=1e-9 * 1e3)
    np.testing.assert_allclose(v_back, v, rtol=1e-12, atol=1e-9)


def test_ecef_is_eci_rotated_by_the_earth_rotation_angle():
    # A point fixed on the equator at longitude 0 appears at ECI longitude theta, at rest in ECEF.
    theta = 0.7
    r_e = np.array([R, 0.0, 0.0])
    r_n, v_n = orbit.ecef_to_eci(r_e, theta, np.zeros(3))
    np.testing.assert_allclose(r_n, R * np.array([math.cos(theta), math.sin(theta), 0.0]), atol=1e-6)
    # Its inertial velocity is omega x r: eastward at omega R.
    np.testing.assert_allclose(v_n, OMEGA_EARTH_RAD_S * R * np.array([-math.sin(theta), math.cos(theta), 0.0]), atol=1e-9)
    dcm = orbit.rotation_eci_to_ecef(theta)
    np.testing.assert_allclose(dcm @ r_n, r_e, atol=1e-6)


def test_earth_rotation_angle_from_the_epoch():
    j2000 = dt.datetime(2000, 1, 1, 12, tzinfo=dt.timezone.utc)
    assert orbit.earth_rotation_angle_rad(j2000) == pytest.approx(math.radians(280.46061837504), abs=1e-9)
    # The angle advances at the sidereal rate: one solar day adds 360.9856 deg.
    later = orbit.earth_rotation_angle_rad(j2000 + dt.timedelta(days=1))
    advance = (later - orbit.earth_rotation_angle_rad(j2000)) % (2 * math.pi)
    assert math.degrees(advance) == pytest.approx(0.98561, abs=1e-4)
    # OMEGA_EARTH_RAD_S (Basilisk's, the mean sidereal rate) exceeds the ERA rate by the precession
    # in right ascension, 1.2e-7 relative: 0.6 arcsec over a 15-orbit episode.
    assert advance / 86400.0 + 2 * math.pi / 86400.0 == pytest.approx(OMEGA_EARTH_RAD_S, rel=2e-7)
    with pytest.raises(ValueError, match="timezone-aware"):
        orbit.earth_rotation_angle_rad(dt.datetime(2025, 1, 1))


def test_elements_state_round_trip():
    n = 300
    a = RNG.uniform(R + 200e3, 4e7, n)
    e = RNG.uniform(0.001, 0.8, n)
    e = np.minimum(e, 1.0 - (R + 100e3) / a)  # perigee above the ground
    i = RNG.uniform(0.01, math.pi - 0.01, n)
    raan, argp, nu = (RNG.uniform(0.0, 2 * math.pi, n) for _ in range(3))
    r, v = orbit.elements_to_state(a, e, i, raan, argp, nu)
    el = orbit.state_to_elements(r, v)
    np.testing.assert_allclose(el.a_m, a, rtol=1e-9)
    np.testing.assert_allclose(el.e, e, rtol=0, atol=1e-9)
    np.testing.assert_allclose(el.i_rad, i, rtol=0, atol=1e-9)

    def wrapped_diff(x, y):
        return np.abs((x - y + math.pi) % (2 * math.pi) - math.pi)

    for got, want in ((el.raan_rad, raan), (el.argp_rad, argp), (el.nu_rad, nu)):
        assert np.max(wrapped_diff(got, want)) < 1e-9
    # And state -> elements -> state.
    r2, v2 = orbit.elements_to_state(*el)
    np.testing.assert_allclose(r2, r, rtol=1e-9)
    np.testing.assert_allclose(v2, v, rtol=1e-9)


def test_circular_and_equatorial_conventions():
    # Circular: argp = 0 and nu is the argument of latitude.
    r, v = orbit.elements_to_state(R + 800e3, 0.0, math.radians(60), 0.2, 0.0, 1.1)
    el = orbit.state_to_elements(r, v)
    assert el.argp_rad == 0.0 and el.nu_rad == pytest.approx(1.1, abs=1e-9)
    # A circular orbit at speed sqrt(mu / r) perpendicular to r.
    assert np.linalg.norm(v) == pytest.approx(math.sqrt(orbit.MU_EARTH_M3_S2 / np.linalg.norm(r)), rel=1e-12)
    # Equatorial: node 0, angles from the x axis.
    r, v = orbit.elements_to_state(R + 800e3, 0.0, 0.0, 0.0, 0.0, 0.4)
    el = orbit.state_to_elements(r, v)
    assert el.raan_rad == 0.0 and el.nu_rad == pytest.approx(0.4, abs=1e-9)
    with pytest.raises(ValueError, match="closed orbit"):
        orbit.state_to_elements([7e6, 0, 0], [0, 20e3, 0])
    with pytest.raises(ValueError, match="e must be"):
        orbit.elements_to_state(7e6, 1.2, 0, 0, 0, 0)


def test_latlon_ecef_round_trip_spherical_and_wgs84():
    lat = RNG.uniform(-math.pi / 2 + 1e-6, math.pi / 2 - 1e-6, 500)
    lon = RNG.uniform(-math.pi, math.pi, 500)
    alt = RNG.uniform(-1e3, 2000e3, 500)
    lat2, lon2, alt2 = orbit.ecef_to_latlon(orbit.latlon_to_ecef(lat, lon, alt))
    np.testing.assert_allclose(lat2, lat, atol=1e-9)
    np.testing.assert_allclose(lon2, lon, atol=1e-9)
    np.testing.assert_allclose(alt2, alt, atol=1e-6)
    lat3, lon3, h3 = orbit.ecef_to_geodetic_wgs84(orbit.geodetic_to_ecef_wgs84(lat, lon, alt))
    np.testing.assert_allclose(lat3, lat, atol=1e-9)
    np.testing.assert_allclose(lon3, lon, atol=1e-9)
    np.testing.assert_allclose(h3, alt, atol=1e-6)
    # Hand-worked: the WGS-84 pole lies at the semi-minor axis b = a (1 - f).
    pole = orbit.geodetic_to_ecef_wgs84(math.pi / 2, 0.0, 0.0)
    assert pole[2] == pytest.approx(6356752.314245, abs=1e-3)


def test_hill_frame_is_orthonormal_and_right_handed():
    r, v = orbit.walker(12, 3, 1, 53.0, 550.0).initial_state_eci()
    hn = orbit.hill_dcm(r, v)
    np.testing.assert_allclose(hn @ np.swapaxes(hn, -1, -2), np.broadcast_to(np.eye(3), hn.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(hn), 1.0, atol=1e-12)
    # o_r along r; v of a circular orbit lies along o_theta.
    np.testing.assert_allclose(np.einsum("sij,sj->si", hn, r)[:, 1:], 0.0, atol=1e-6)
    v_h = np.einsum("sij,sj->si", hn, v)
    np.testing.assert_allclose(v_h[:, [0, 2]], 0.0, atol=1e-6)
    assert np.all(v_h[:, 1] > 0)
    # Angular rate of a circular orbit is its mean motion along the orbit normal.
    w = orbit.hill_angular_velocity_eci(r, v)
    n = math.sqrt(orbit.MU_EARTH_M3_S2 / (R + 550e3) ** 3)
    np.testing.assert_allclose(np.linalg.norm(w, axis=1), n, rtol=1e-12)
    np.testing.assert_allclose(np.einsum("si,si->s", w, hn[:, 2]), n, rtol=1e-12)


def test_elevation_overhead_horizon_and_a_hand_worked_case():
    ground = np.array([R, 0.0, 0.0])
    assert math.degrees(orbit.elevation_rad(np.array([R + 800e3, 0, 0]), ground)) == pytest.approx(90.0, abs=1e-9)
    # Along the local horizontal: 0 deg.
    assert math.degrees(orbit.elevation_rad(np.array([R, 1500e3, -300e3]), ground)) == pytest.approx(0.0, abs=1e-9)
    # 1000 km up and 1000 km across: 45 deg; 1000 km up, 1000 sqrt(3) km across: 30 deg.
    assert math.degrees(orbit.elevation_rad(np.array([R + 1000e3, 1000e3, 0.0]), ground)) == pytest.approx(45.0, abs=1e-9)
    el = orbit.elevation_rad(np.array([R + 1000e3, 0.0, 1000e3 * math.sqrt(3.0)]), ground)
    assert math.degrees(el) == pytest.approx(30.0, abs=1e-9)
    # Below the horizon is negative; broadcasting [S,1,3] x [1,T,3] -> [S,T].
    assert orbit.elevation_rad(np.array([R - 100e3, 1000e3, 0]), ground) < 0
    sats = np.array([[R + 800e3, 0, 0], [0, R + 800e3, 0]])[:, None, :]
    grounds = np.array([[R, 0, 0], [0, R, 0], [0, 0, R]])[None, :, :]
    assert orbit.elevation_rad(sats, grounds).shape == (2, 3)


def test_great_circle_distance():
    # A quarter of the equator, and a meridian arc of one degree.
    assert orbit.great_circle_distance_m(0, 0, 0, math.pi / 2) == pytest.approx(R * math.pi / 2, rel=1e-12)
    assert orbit.great_circle_distance_m(0.1, 0.3, 0.1 + math.radians(1), 0.3) == pytest.approx(R * math.radians(1), rel=1e-9)
    # Antipodes, and agreement with the central angle between the ECEF points.
    assert orbit.great_circle_distance_m(0.3, 0.2, -0.3, 0.2 + math.pi) == pytest.approx(R * math.pi, rel=1e-9)
    lat1, lon1, lat2, lon2 = (RNG.uniform(-1.5, 1.5, 100) for _ in range(4))
    d = orbit.great_circle_distance_m(lat1, lon1, lat2, lon2)
    ang = orbit.central_angle_rad(orbit.latlon_to_ecef(lat1, lon1), orbit.latlon_to_ecef(lat2, lon2))
    np.testing.assert_allclose(d, R * ang, rtol=1e-9)
