"""Classical (Keplerian) orbital elements <-> ECI state, vectorized.

Conventions: ``a_m`` semi-major axis [m], ``e`` eccentricity, ``i_rad`` inclination,
``raan_rad`` right ascension of the ascending node, ``argp_rad`` argument of perigee,
``nu_rad`` true anomaly; angles in [0, 2 pi). Only closed orbits (0 <= e < 1).

Singular cases follow the usual convention: for a circular orbit (e < ``CIRCULAR_TOL``) the
argument of perigee is 0 and ``nu_rad`` is the argument of latitude; for an equatorial orbit
(sin i < ``EQUATORIAL_TOL``) the node is 0 and the angles are measured from the ECI x axis.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .constants import MU_EARTH_M3_S2

CIRCULAR_TOL = 1e-10
EQUATORIAL_TOL = 1e-10
_TWO_PI = 2.0 * np.pi


class Elements(NamedTuple):
    """Classical orbital elements; each field is a float or an array of one common shape."""

    a_m: np.ndarray
    e: np.ndarray
    i_rad: np.ndarray
    raan_rad: np.ndarray
    argp_rad: np.ndarray
    nu_rad: np.ndarray


def elements_to_state(a_m, e, i_rad, raan_rad, argp_rad, nu_rad, mu_m3_s2: float = MU_EARTH_M3_S2):
    """ECI position [m] and velocity [m/s], each of shape ``broadcast(inputs) + (3,)``."""
    a = np.asarray(a_m, dtype=float)
    e = np.asarray(e, dtype=float)
    if np.any(~np.isfinite(a)) or np.any(a <= 0.0):
        raise ValueError("a_m must be finite and > 0 (closed orbits only)")
    if np.any(~np.isfinite(e)) or np.any((e < 0.0) | (e >= 1.0)):
        raise ValueError("e must be in [0, 1) (closed orbits only)")
    i, raan, argp, nu = (np.asarray(x, dtype=float) for x in (i_rad, raan_rad, argp_rad, nu_rad))
    p = a * (1.0 - e * e)
    cnu, snu = np.cos(nu), np.sin(nu)
    r_mag = p / (1.0 + e * cnu)
    vk = np.sqrt(mu_m3_s2 / p)
    # Perifocal components.
    rp, rq = r_mag * cnu, r_mag * snu
    vp, vq = -vk * snu, vk * (e + cnu)
    co, so = np.cos(raan), np.sin(raan)
    cw, sw = np.cos(argp), np.sin(argp)
    ci, si = np.cos(i), np.sin(i)
    # Columns P and Q of the perifocal-to-ECI rotation R3(-raan) R1(-i) R3(-argp).
    P = np.stack([co * cw - so * sw * ci, so * cw + co * sw * ci, sw * si], axis=-1)
    Q = np.stack([-co * sw - so * cw * ci, -so * sw + co * cw * ci, cw * si], axis=-1)
    r = rp[..., None] * P + rq[..., None] * Q
    v = vp[..., None] * P + vq[..., None] * Q
    return r, v


def state_to_elements(r_eci_m, v_eci_m_s, mu_m3_s2: float = MU_EARTH_M3_S2) -> Elements:
    """Classical elements of ECI states ``[..., 3]``; raises ``ValueError`` for open orbits."""
    r = np.asarray(r_eci_m, dtype=float)
    v = np.asarray(v_eci_m_s, dtype=float)
    r_mag = np.linalg.norm(r, axis=-1)
    v2 = np.sum(v * v, axis=-1)
    h = np.cross(r, v)
    h_mag = np.linalg.norm(h, axis=-1)
    energy = 0.5 * v2 - mu_m3_s2 / r_mag
    if np.any(energy >= 0.0):
        raise ValueError("state_to_elements: the state is not on a closed orbit (energy >= 0)")
    a = -mu_m3_s2 / (2.0 * energy)
    e_vec = (np.cross(v, h) / mu_m3_s2) - r / r_mag[..., None]
    e = np.linalg.norm(e_vec, axis=-1)
    i = np.arccos(np.clip(h[..., 2] / h_mag, -1.0, 1.0))

    z = np.zeros_like(h[..., 0])
    n_vec = np.stack([-h[..., 1], h[..., 0], z], axis=-1)  # z x h
    n_mag = np.linalg.norm(n_vec, axis=-1)
    equatorial = n_mag < EQUATORIAL_TOL * h_mag
    circular = e < CIRCULAR_TOL

    # Node direction (x axis for equatorial orbits) and the in-plane axis 90 deg ahead of it.
    x_axis = np.broadcast_to(np.array([1.0, 0.0, 0.0]), n_vec.shape)
    n_hat = np.where(equatorial[..., None], x_axis, n_vec / np.where(equatorial, 1.0, n_mag)[..., None])
    h_hat = h / h_mag[..., None]
    m_hat = np.cross(h_hat, n_hat)
    raan = np.where(equatorial, 0.0, np.arctan2(n_vec[..., 1], n_vec[..., 0]))

    def angle_from_node(u):
        return np.arctan2(np.sum(u * m_hat, axis=-1), np.sum(u * n_hat, axis=-1))

    arg_lat = angle_from_node(r)
    argp = np.where(circular, 0.0, angle_from_node(e_vec))
    nu = arg_lat - argp
    wrap = lambda x: np.mod(x, _TWO_PI)  # noqa: E731
    return Elements(a, e, i, wrap(raan), wrap(argp), wrap(nu))
