"""Orbit propagation against physics: conservation laws, Kepler's period, J2 secular rates, drag decay."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from tipcue import orbit
from tipcue.orbit import J2_EARTH, MU_EARTH_M3_S2 as MU, R_EARTH_M as R

ALT_800_M = 800e3


def _kepler_period_s(a_m):
    return 2.0 * math.pi * math.sqrt(a_m**3 / MU)


def test_two_body_conserves_energy_and_angular_momentum_over_15_orbits():
    # A ring of three circular orbits plus two eccentric ones.
    r_ring, v_ring = orbit.ring(3).initial_state_eci()
    r_ecc, v_ecc = orbit.elements_to_state(
        np.array([7578e3, 9000e3]), np.array([0.05, 0.2]), np.radians([60.0, 97.0]),
        np.radians([10.0, 200.0]), np.radians([30.0, 300.0]), np.radians([0.0, 45.0]),
    )
    r0 = np.concatenate([r_ring, r_ecc])
    v0 = np.concatenate([v_ring, v_ecc])
    t_end = 15 * _kepler_period_s(9000e3)
    r, v = orbit.propagate(r0, v0, np.linspace(0.0, t_end, 400), j2=False)
    energy = 0.5 * np.sum(v * v, axis=-1) - MU / np.linalg.norm(r, axis=-1)
    h = np.cross(r, v)
    assert np.max(np.abs(energy / energy[:, :1] - 1.0)) < 1e-9
    assert np.max(np.linalg.norm(h - h[:, :1], axis=-1) / np.linalg.norm(h[:, :1], axis=-1)) < 1e-9


def test_period_of_800_km_circular_orbit_matches_kepler():
    # Polar orbit starting on +x at the ascending node; it crosses z = 0 upward once per period.
    c = orbit.ring(1)
    r0, v0 = c.initial_state_eci()
    a_m = R + ALT_800_M
    expected = _kepler_period_s(a_m)

    def z_at(t):
        r, _ = orbit.propagate(r0, v0, [t], j2=False)
        return r[0, 0, 2]

    measured = brentq(z_at, expected - 60.0, expected + 60.0, xtol=1e-4)
    assert abs(measured - expected) < 0.1
    assert abs(c.period_s[0] - expected) < 1e-9


def test_j2_node_regression_and_apsidal_drift_match_secular_theory():
    a_m, e, i = 7578e3, 0.05, math.radians(60.0)
    r0, v0 = orbit.elements_to_state(a_m, e, i, 0.3, 0.5, 0.0)
    period = _kepler_period_s(a_m)
    n_orbits, per_orbit = 15, 200
    t = np.arange(n_orbits * per_orbit) * (period / per_orbit)
    r, v = orbit.propagate(r0[None], v0[None], t, j2=True)
    el = orbit.state_to_elements(r[0], v[0])

    # Orbit-averaged (mean) elements remove the short-period J2 terms; fit the secular trend.
    def orbit_mean(x):
        return x.reshape(n_orbits, per_orbit).mean(axis=1)

    t_mean = orbit_mean(t)
    raan_rate = np.polyfit(t_mean, orbit_mean(np.unwrap(el.raan_rad)), 1)[0]
    argp_rate = np.polyfit(t_mean, orbit_mean(np.unwrap(el.argp_rad)), 1)[0]
    a_bar, e_bar = el.a_m.mean(), el.e.mean()
    p = a_bar * (1.0 - e_bar**2)
    n = math.sqrt(MU / a_bar**3)
    raan_theory = -1.5 * n * J2_EARTH * (R / p) ** 2 * math.cos(i)
    argp_theory = 0.75 * n * J2_EARTH * (R / p) ** 2 * (5.0 * math.cos(i) ** 2 - 1.0)
    assert raan_rate == pytest.approx(raan_theory, rel=0.01)
    assert argp_rate == pytest.approx(argp_theory, rel=0.01)
    # Without J2 neither element moves.
    r2, v2 = orbit.propagate(r0[None], v0[None], t[::per_orbit], j2=False)
    el2 = orbit.state_to_elements(r2[0], v2[0])
    assert np.ptp(el2.raan_rad) < 1e-9 and np.ptp(el2.argp_rad) < 1e-8


def test_drag_decays_a_circular_orbit_at_the_analytic_rate():
    # A dense atmosphere at 400 km: da/dt = -rho (Cd A / m) sqrt(mu a) for a circular orbit.
    drag = orbit.DragModel(rho0_kg_m3=3.0e-12, h0_m=400e3, scale_height_m=60e3)
    a0 = R + 400e3
    r0, v0 = orbit.elements_to_state(a0, 0.0, math.radians(90.0), 0.0, 0.0, 0.0)
    t_day = 86400.0
    r, v = orbit.propagate(r0[None], v0[None], [0.0, t_day], j2=False, drag=drag)
    energy = 0.5 * np.sum(v[0] ** 2, axis=-1) - MU / np.linalg.norm(r[0], axis=-1)
    a = -MU / (2.0 * energy)
    measured_rate = (a[1] - a[0]) / t_day
    expected_rate = -drag.rho0_kg_m3 * drag.cd * drag.area_m2 / drag.mass_kg * math.sqrt(MU * a0)
    # Polar orbit: the co-rotating air moves across track, raising |v_rel| by < 0.1 %.
    assert measured_rate == pytest.approx(expected_rate, rel=0.01)
    # The default (BSK-RL) atmosphere is negligible at 800 km.
    r_c, v_c = orbit.ring(1).initial_state_eci()
    rd, _ = orbit.propagate(r_c, v_c, [6000.0], drag=orbit.DragModel())
    rn, _ = orbit.propagate(r_c, v_c, [6000.0])
    assert np.max(np.abs(rd - rn)) < 1e-6


def test_ephemeris_interpolation_is_within_1_m_of_the_integrator():
    c = orbit.ring(6)
    r0, v0 = c.initial_state_eci()
    duration = 15 * c.period_s[0]
    eph = orbit.Ephemeris.compute(r0, v0, duration)
    t = np.sort(np.random.default_rng(0).uniform(0.0, duration, 500))
    t = np.concatenate([[0.0], t, [eph.duration_s]])
    r_ref, v_ref = orbit.propagate(r0, v0, t)
    r, v = eph.at(t)
    assert r.shape == (6, t.size, 3)
    assert np.max(np.linalg.norm(r - r_ref, axis=-1)) < 1.0
    assert np.max(np.linalg.norm(v - v_ref, axis=-1)) < 1e-3
    r_one, v_one = eph.at(float(t[7]))
    np.testing.assert_allclose(r_one, r[:, 7], rtol=0, atol=1e-9)
    r_tm, _ = eph.at_time_major(t[:5])
    assert r_tm.shape == (5, 6, 3)


def test_propagate_shapes_and_time_order():
    r0, v0 = orbit.string(4).initial_state_eci()
    t = np.array([300.0, 0.0, 100.0, 300.0])
    r, v = orbit.propagate(r0, v0, t)
    assert r.shape == v.shape == (4, 4, 3)
    np.testing.assert_allclose(r[:, 1], r0, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(r[:, 0], r[:, 3])
    r_sorted, _ = orbit.propagate(r0, v0, [100.0, 300.0])
    np.testing.assert_allclose(r[:, 2], r_sorted[:, 0], atol=1e-6)


@pytest.mark.parametrize(
    "r0, v0, t, match",
    [
        (np.zeros((2, 2)), np.zeros((2, 2)), [1.0], "shape"),
        (np.full((1, 3), 7e6), np.zeros((2, 3)), [1.0], "shape"),
        (np.array([[7e6, 0, np.nan]]), np.array([[0, 7.5e3, 0]]), [1.0], "finite"),
        (np.array([[6e6, 0, 0]]), np.array([[0, 7.5e3, 0]]), [1.0], "surface"),
        (np.array([[7e6, 0, 0]]), np.array([[0, 7.5e3, 0]]), [-1.0], ">= 0"),
        (np.array([[7e6, 0, 0]]), np.array([[0, 7.5e3, 0]]), [], "non-empty"),
    ],
)
def test_propagate_rejects_bad_input(r0, v0, t, match):
    with pytest.raises(ValueError, match=match):
        orbit.propagate(r0, v0, t)


def test_ephemeris_rejects_times_outside_its_span_and_bad_drag():
    r0, v0 = orbit.ring(2).initial_state_eci()
    eph = orbit.Ephemeris.compute(r0, v0, 600.0)
    with pytest.raises(ValueError, match="lie in"):
        eph.at(601.0)
    with pytest.raises(ValueError, match="step_s"):
        orbit.Ephemeris.compute(r0, v0, 600.0, step_s=0.0)
    with pytest.raises(ValueError, match="DragModel.cd"):
        orbit.DragModel(cd=-1.0)


def test_ground_track_nodes_two_body():
    # Two-body: ascending nodes one Kepler period apart, each omega_E T further west, at 0 deg lat.
    c = orbit.ring(2)
    r0, v0 = c.initial_state_eci()
    period = c.period_s[0]
    eph = orbit.Ephemeris.compute(r0, v0, 3.2 * period, j2=False)
    theta0 = 0.4
    nodes = orbit.ascending_nodes(eph, theta0)
    for sat, node in enumerate(nodes):
        assert node.t_s.size == 3
        np.testing.assert_allclose(np.diff(node.t_s), period, atol=2e-3)
        shift = np.mod(node.lon_rad[:-1] - node.lon_rad[1:], 2 * math.pi)
        np.testing.assert_allclose(shift, orbit.OMEGA_EARTH_RAD_S * period, atol=1e-6)
        lat, _, alt = orbit.subsatellite_points(eph, theta0, node.t_s)
        np.testing.assert_allclose(lat[:, sat], 0.0, atol=1e-6)
    # Satellite 0 starts at the node over longitude -theta0 (ECI x axis).
    assert nodes[0].t_s[0] == pytest.approx(period, abs=2e-3)
    lat0, lon0, alt0 = orbit.subsatellite_points(eph, theta0, 0.0)
    assert lon0[0, 0] == pytest.approx(-theta0, abs=1e-12) and alt0[0, 0] == pytest.approx(800e3, abs=1e-6)


@pytest.mark.parametrize("make", [lambda: orbit.ring(6), lambda: orbit.string(3)], ids=["ring6", "string3"])
def test_compiled_rk8_ephemeris_matches_adaptive_dop853(make):
    """The default (compiled fixed-step RK8) ephemeris against scipy's adaptive DOP853 over 15 orbits:
    within 1 mm of DOP853 at rtol 1e-11 and within 0.1 mm of DOP853 at rtol 1e-13 (the reference)."""
    from tipcue.orbit.propagator import _integrate

    c = make()
    r0, v0 = c.initial_state_eci()
    duration = 15 * c.period_s[0]
    fast = orbit.Ephemeris.compute(r0, v0, duration)
    slow = orbit.Ephemeris.compute(r0, v0, duration, method="dop853")
    assert np.max(np.linalg.norm(fast.r_eci_m - slow.r_eci_m, axis=-1)) < 1e-3
    y = _integrate(r0, v0, fast.t_grid_s, True, None, 1e-13, 1e-9)
    r_ref = np.transpose(y[:, :3], (2, 0, 1))
    v_ref = np.transpose(y[:, 3:], (2, 0, 1))
    assert np.max(np.linalg.norm(fast.r_eci_m - r_ref, axis=-1)) < 1e-4
    assert np.max(np.linalg.norm(fast.v_eci_m_s - v_ref, axis=-1)) < 1e-7
    np.testing.assert_allclose(fast.a_eci_m_s2, orbit.acceleration_eci(fast.r_eci_m, fast.v_eci_m_s), rtol=1e-12)


def test_compiled_rk8_drag_matches_the_numpy_acceleration():
    """With a dense atmosphere (so that drag matters), the compiled integrator's drag is the numpy
    one's: the grid accelerations agree and the orbit agrees with DOP853 on the numpy right-hand side."""
    drag = orbit.DragModel(rho0_kg_m3=1e-9, h0_m=300e3, scale_height_m=50e3, area_m2=10.0)
    c = orbit.ring(2, alt_km=300.0)
    r0, v0 = c.initial_state_eci()
    fast = orbit.Ephemeris.compute(r0, v0, 2 * c.period_s[0], drag=drag)
    slow = orbit.Ephemeris.compute(r0, v0, 2 * c.period_s[0], drag=drag, method="dop853")
    np.testing.assert_allclose(fast.a_eci_m_s2, orbit.acceleration_eci(fast.r_eci_m, fast.v_eci_m_s, drag=drag),
                               rtol=1e-12, atol=1e-15)
    no_drag = orbit.Ephemeris.compute(r0, v0, 2 * c.period_s[0])
    assert np.max(np.linalg.norm(no_drag.r_eci_m - fast.r_eci_m, axis=-1)) > 100.0  # drag did act
    assert np.max(np.linalg.norm(fast.r_eci_m - slow.r_eci_m, axis=-1)) < 1e-3
    with pytest.raises(ValueError, match="method"):
        orbit.Ephemeris.compute(r0, v0, 60.0, method="euler")
