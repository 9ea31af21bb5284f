"""Ring, string and Walker-delta geometry against the paper's definitions, computed from the states."""

import math

import numpy as np
import pytest

from tipcue import orbit
from tipcue.orbit import MU_EARTH_M3_S2 as MU, R_EARTH_M as R


def _geometry(constellation):
    r, v = constellation.initial_state_eci()
    h = np.cross(r, v)
    inc_deg = np.degrees(np.arccos(h[:, 2] / np.linalg.norm(h, axis=1)))
    alt_km = (np.linalg.norm(r, axis=1) - R) / 1e3
    return r, v, h, inc_deg, alt_km


def _angle_deg(a, b):
    cos = np.sum(a * b, axis=-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _assert_circular(r, v):
    r_mag = np.linalg.norm(r, axis=1)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), np.sqrt(MU / r_mag), rtol=1e-12)
    np.testing.assert_allclose(np.sum(r * v, axis=1) / (r_mag * np.linalg.norm(v, axis=1)), 0.0, atol=1e-12)


def _assert_one_plane_trailing(r, v):
    """All in one plane, and satellite k + 1 is behind satellite k along the motion."""
    h = np.cross(r, v)
    n_hat = h[0] / np.linalg.norm(h[0])
    np.testing.assert_allclose(h / np.linalg.norm(h, axis=1, keepdims=True), np.broadcast_to(n_hat, h.shape), atol=1e-12)
    if len(r) > 2:
        # (r_k x r_{k+1}) . n < 0: k + 1 lies behind k in the direction of motion.
        assert np.all(np.sum(np.cross(r[:-1], r[1:]) * n_hat, axis=1) < 0)


@pytest.mark.parametrize("n", [1, 6, 36])
def test_ring_geometry(n):
    c = orbit.ring(n)
    r, v, h, inc, alt = _geometry(c)
    assert c.n_satellites == n and r.shape == (n, 3)
    np.testing.assert_allclose(inc, 90.0, atol=1e-9)
    np.testing.assert_allclose(alt, 800.0, atol=1e-6)
    _assert_circular(r, v)
    _assert_one_plane_trailing(r, v)
    if n > 1:
        # Equally spaced: each neighbour (and last back to first) 360 / S apart.
        gaps = _angle_deg(r, np.roll(r, -1, axis=0))
        np.testing.assert_allclose(gaps, 360.0 / n if n > 2 else 180.0, atol=1e-9)


@pytest.mark.parametrize("n", [1, 6, 36])
def test_string_geometry(n):
    c = orbit.string(n)
    r, v, h, inc, alt = _geometry(c)
    np.testing.assert_allclose(inc, 60.0, atol=1e-9)
    np.testing.assert_allclose(alt, 800.0, atol=1e-6)
    _assert_circular(r, v)
    if n > 1:
        np.testing.assert_allclose(_angle_deg(r[:-1], r[1:]), 10.0, atol=1e-9)
        _assert_one_plane_trailing(r, v)
    # Leader at the ascending node by default, satellite k at argument of latitude -10 k deg.
    el = orbit.state_to_elements(r, v)
    np.testing.assert_allclose(np.degrees(el.nu_rad), np.mod(-10.0 * np.arange(n), 360.0), atol=1e-9)


def test_string_of_36_matches_ring_of_36_but_for_inclination():
    ring_r, _ = orbit.ring(36, inclination_deg=60.0).initial_state_eci()
    string_r, _ = orbit.string(36).initial_state_eci()
    np.testing.assert_allclose(string_r, ring_r, atol=1e-6)


def test_walker_delta_geometry():
    c = orbit.walker(24, planes=4, phasing=1, inclination_deg=55.0, alt_km=1000.0)
    r, v, h, inc, alt = _geometry(c)
    np.testing.assert_allclose(inc, 55.0, atol=1e-9)
    np.testing.assert_allclose(alt, 1000.0, atol=1e-6)
    el = orbit.state_to_elements(r, v)

    def wrapped(x_deg):
        return (np.asarray(x_deg) + 180.0) % 360.0 - 180.0

    raan = np.degrees(el.raan_rad).reshape(4, 6)
    np.testing.assert_allclose(wrapped(raan - np.array([[0.0], [90.0], [180.0], [270.0]])), 0.0, atol=1e-9)
    # Phasing F = 1: plane p is shifted by F * 360 / T = 15 deg per plane; 60 deg within a plane.
    u = np.degrees(el.nu_rad).reshape(4, 6)
    np.testing.assert_allclose(wrapped(u[:, 0] - np.array([0.0, 15.0, 30.0, 45.0])), 0.0, atol=1e-9)
    np.testing.assert_allclose(wrapped(u[:, 0] - u[:, 1] - 60.0), 0.0, atol=1e-9)


def test_walker_shells_are_each_shell_in_turn():
    """Two shells written in Walker's notation: satellites 0-39 are the 550 km 53 deg shell, 40-59
    the 1000 km polar one, each with its own planes and phasing (from the states)."""
    c = orbit.walker_shells("53:40/4/1@550; 90:20/2/0@1000")
    assert c.n_satellites == 60
    r, v, h, inc, alt = _geometry(c)
    np.testing.assert_allclose(inc[:40], 53.0, atol=1e-9)
    np.testing.assert_allclose(inc[40:], 90.0, atol=1e-9)
    np.testing.assert_allclose(alt[:40], 550.0, atol=1e-6)
    np.testing.assert_allclose(alt[40:], 1000.0, atol=1e-6)
    el = orbit.state_to_elements(r, v)
    raan = np.degrees(el.raan_rad) % 360.0
    np.testing.assert_allclose(np.unique(np.round(raan[:40], 6)), [0.0, 90.0, 180.0, 270.0], atol=1e-6)
    np.testing.assert_allclose(np.unique(np.round(raan[40:], 6)), [0.0, 180.0], atol=1e-6)
    with pytest.raises(ValueError, match="is not 'i:T/P/F@alt_km'"):
        orbit.walker_shells("53:40/4@550")
    with pytest.raises(ValueError, match="shell 2 .*planes must divide"):
        orbit.walker_shells("53:40/4/1@550, 70:10/3/0@600")


def test_envconfig_walker_shells_need_their_total():
    import tipcue

    env = tipcue.parallel_env(constellation="walker", n_satellites=60, walker_shells="53:40/4/1@550, 90:20/2/0@1000",
                              episode_orbits=0.01)  # fmt: skip
    assert env.sim.constellation.n_satellites == 60 and len(env.possible_agents) == 60
    with pytest.raises(ValueError, match="hold 60 satellites; n_satellites must be that total, got 50"):
        tipcue.EnvConfig(constellation="walker", n_satellites=50, walker_shells="53:40/4/1@550, 90:20/2/0@1000")
    with pytest.raises(ValueError, match="walker_shells needs constellation='walker'"):
        tipcue.EnvConfig(constellation="ring", n_satellites=40, walker_shells="53:40/4/1@550")


@pytest.mark.parametrize(
    "factory, kwargs, match",
    [
        (orbit.ring, dict(n_satellites=0), "int >= 1"),
        (orbit.ring, dict(n_satellites=-3), "int >= 1"),
        (orbit.ring, dict(n_satellites=2.5), "int >= 1"),
        (orbit.ring, dict(n_satellites="6"), "int >= 1"),
        (orbit.ring, dict(n_satellites=True), "int >= 1"),
        (orbit.ring, dict(n_satellites=6, alt_km=199.0), r"\[200.0, 2000.0\] km"),
        (orbit.ring, dict(n_satellites=6, alt_km=2001.0), r"\[200.0, 2000.0\] km"),
        (orbit.ring, dict(n_satellites=6, alt_km=float("nan")), "finite"),
        (orbit.string, dict(n_satellites=37), "wrap past 360 deg"),
        (orbit.string, dict(n_satellites=13, spacing_deg=30.0), "at most 12"),
        (orbit.string, dict(n_satellites=6, alt_km=100.0), "alt_km"),
        (orbit.walker, dict(n_satellites=10, planes=3, phasing=0, inclination_deg=50, alt_km=700), "divide"),
        (orbit.walker, dict(n_satellites=12, planes=3, phasing=3, inclination_deg=50, alt_km=700), "phasing"),
        (orbit.walker, dict(n_satellites=12, planes=3, phasing=1, inclination_deg=190, alt_km=700), "inclination"),
    ],
)
def test_invalid_constellations_raise(factory, kwargs, match):
    with pytest.raises(ValueError, match=match):
        factory(**kwargs)


def test_string_of_36_fits_and_period():
    c = orbit.string(36)
    assert c.n_satellites == 36
    np.testing.assert_allclose(c.period_s, 2 * math.pi * math.sqrt((R + 800e3) ** 3 / MU), rtol=1e-12)
