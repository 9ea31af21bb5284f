"""Reference frames and ground geometry.

Frames
------
* ECI (N): inertial, z along Earth's rotation axis.
* ECEF (E): Earth-fixed, ECI rotated about z by the Earth rotation angle ``theta``
  (see :mod:`tipcue.orbit.epoch`).
* Hill / LVLH (H) of a satellite: ``o_r`` radial (out), ``o_theta`` along-track, ``o_h`` orbit
  normal. A direction cosine matrix ``HN`` maps ECI components to Hill components:
  ``v_H = HN @ v_N``.

Earth model
-----------
Ground points live on a **spherical Earth** of radius ``R_EARTH_M`` (Basilisk's equatorial radius):
latitude is geocentric, the local vertical is radial, elevation is measured from the local
horizontal plane. This is the Earth the reference paper's simulator used for targets and access.
WGS-84 geodetic conversions are provided for users who bring geodetic coordinates; they are not
used inside the simulation.

All functions are vectorized: leading dimensions broadcast, the last axis holds the 3 components.
"""

from __future__ import annotations

import numpy as np

from .constants import OMEGA_EARTH_RAD_S, R_EARTH_M, WGS84_A_M, WGS84_FLATTENING


def _as3(x, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape[-1:] != (3,):
        raise ValueError(f"{name} must have a last axis of length 3, got shape {a.shape}")
    return a


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` over the last axis (broadcasting); several times cheaper than ``np.cross`` on the
    small arrays of the per-step paths."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


# ----------------------------------------------------------------------------- ECI <-> ECEF
def rotation_eci_to_ecef(theta_rad) -> np.ndarray:
    """DCM ``EN`` [..., 3, 3] with ``r_E = EN @ r_N`` for Earth rotation angle(s) ``theta_rad``."""
    th = np.asarray(theta_rad, dtype=float)
    c, s = np.cos(th), np.sin(th)
    dcm = np.zeros(th.shape + (3, 3))
    dcm[..., 0, 0] = c
    dcm[..., 0, 1] = s
    dcm[..., 1, 0] = -s
    dcm[..., 1, 1] = c
    dcm[..., 2, 2] = 1.0
    return dcm


def _rotate_z(x: np.ndarray, angle_rad) -> np.ndarray:
    """Components of vectors ``x`` in a frame rotated by ``angle_rad`` about z (passive)."""
    th = np.asarray(angle_rad, dtype=float)
    c, s = np.cos(th), np.sin(th)
    out = np.empty(np.broadcast_shapes(x.shape[:-1], th.shape) + (3,))
    out[..., 0] = c * x[..., 0] + s * x[..., 1]
    out[..., 1] = -s * x[..., 0] + c * x[..., 1]
    out[..., 2] = x[..., 2]
    return out


def _omega_cross(r: np.ndarray) -> np.ndarray:
    """``omega_E x r`` for Earth's rotation about z."""
    out = np.empty_like(r)
    out[..., 0] = -OMEGA_EARTH_RAD_S * r[..., 1]
    out[..., 1] = OMEGA_EARTH_RAD_S * r[..., 0]
    out[..., 2] = 0.0
    return out


def eci_to_ecef(r_eci_m, theta_rad, v_eci_m_s=None):
    """ECI position (and velocity) to ECEF at Earth rotation angle ``theta_rad``.

    Returns ``r_ecef_m``, or ``(r_ecef_m, v_ecef_m_s)`` when a velocity is given; the ECEF velocity
    is relative to the rotating Earth: ``v_E = EN v_N - omega_E x r_E``.
    """
    r_eci_m = _as3(r_eci_m, "r_eci_m")
    r_ecef = _rotate_z(r_eci_m, theta_rad)
    if v_eci_m_s is None:
        return r_ecef
    v_ecef = _rotate_z(_as3(v_eci_m_s, "v_eci_m_s"), theta_rad) - _omega_cross(r_ecef)
    return r_ecef, v_ecef


def ecef_to_eci(r_ecef_m, theta_rad, v_ecef_m_s=None):
    """Inverse of :func:`eci_to_ecef`."""
    r_ecef_m = _as3(r_ecef_m, "r_ecef_m")
    neg = -np.asarray(theta_rad, dtype=float)
    r_eci = _rotate_z(r_ecef_m, neg)
    if v_ecef_m_s is None:
        return r_eci
    v_inertial_ecef = _as3(v_ecef_m_s, "v_ecef_m_s") + _omega_cross(r_ecef_m)
    return r_eci, _rotate_z(v_inertial_ecef, neg)


# ----------------------------------------------------------------------------- ground points
def latlon_to_ecef(lat_rad, lon_rad, alt_m=0.0, radius_m: float = R_EARTH_M) -> np.ndarray:
    """Geocentric latitude/longitude (spherical Earth) and altitude to ECEF position [m]."""
    lat = np.asarray(lat_rad, dtype=float)
    lon = np.asarray(lon_rad, dtype=float)
    rad = radius_m + np.asarray(alt_m, dtype=float)
    shape = np.broadcast_shapes(lat.shape, lon.shape, rad.shape)
    out = np.empty(shape + (3,))
    cl = np.cos(lat)
    out[..., 0] = rad * cl * np.cos(lon)
    out[..., 1] = rad * cl * np.sin(lon)
    out[..., 2] = rad * np.sin(lat)
    return out


def ecef_to_latlon(r_ecef_m, radius_m: float = R_EARTH_M):
    """ECEF position to geocentric ``(lat_rad, lon_rad, alt_m)`` on the spherical Earth.

    Longitude is in (-pi, pi]; altitude is the height above the sphere of ``radius_m``.
    """
    r = _as3(r_ecef_m, "r_ecef_m")
    rho = np.hypot(r[..., 0], r[..., 1])
    lat = np.arctan2(r[..., 2], rho)
    lon = np.arctan2(r[..., 1], r[..., 0])
    alt = np.hypot(rho, r[..., 2]) - radius_m
    return lat, lon, alt


def geodetic_to_ecef_wgs84(lat_rad, lon_rad, h_m=0.0) -> np.ndarray:
    """WGS-84 geodetic latitude/longitude/height to ECEF [m]."""
    lat = np.asarray(lat_rad, dtype=float)
    lon = np.asarray(lon_rad, dtype=float)
    h = np.asarray(h_m, dtype=float)
    e2 = WGS84_FLATTENING * (2.0 - WGS84_FLATTENING)
    sl, cl = np.sin(lat), np.cos(lat)
    n = WGS84_A_M / np.sqrt(1.0 - e2 * sl * sl)
    shape = np.broadcast_shapes(lat.shape, lon.shape, h.shape)
    out = np.empty(shape + (3,))
    out[..., 0] = (n + h) * cl * np.cos(lon)
    out[..., 1] = (n + h) * cl * np.sin(lon)
    out[..., 2] = (n * (1.0 - e2) + h) * sl
    return out


def ecef_to_geodetic_wgs84(r_ecef_m, iterations: int = 6):
    """ECEF to WGS-84 geodetic ``(lat_rad, lon_rad, h_m)`` by Bowring's iteration.

    Bowring's parametric-latitude iteration converges to 1e-15 rad in three steps for points
    from the centre of the Earth out past geostationary altitude; six are used. Valid away from
    the Earth's centre (|r| > 100 km).
    """
    r = _as3(r_ecef_m, "r_ecef_m")
    a = WGS84_A_M
    f = WGS84_FLATTENING
    b = a * (1.0 - f)
    e2 = f * (2.0 - f)
    ep2 = e2 / (1.0 - e2)
    x, y, z = r[..., 0], r[..., 1], r[..., 2]
    p = np.hypot(x, y)
    lon = np.arctan2(y, x)
    beta = np.arctan2(a * z, b * p)  # parametric latitude, first guess
    for _ in range(iterations):
        sb, cb = np.sin(beta), np.cos(beta)
        lat = np.arctan2(z + ep2 * b * sb**3, p - e2 * a * cb**3)
        beta = np.arctan2((1.0 - f) * np.sin(lat), np.cos(lat))
    sl, cl = np.sin(lat), np.cos(lat)
    n = a / np.sqrt(1.0 - e2 * sl * sl)
    # Height from the component along the normal: robust at the poles and the equator.
    h = p * cl + z * sl - a * a / n
    return lat, lon, h


# ----------------------------------------------------------------------------- Hill frame
def hill_dcm(r_eci_m, v_eci_m_s) -> np.ndarray:
    """DCM ``HN`` [..., 3, 3] of the Hill (LVLH) frame: rows are ``o_r, o_theta, o_h`` in ECI."""
    r = _as3(r_eci_m, "r_eci_m")
    v = _as3(v_eci_m_s, "v_eci_m_s")
    o_r = r / np.linalg.norm(r, axis=-1, keepdims=True)
    h = cross(r, v)
    o_h = h / np.linalg.norm(h, axis=-1, keepdims=True)
    o_t = cross(o_h, o_r)
    return np.stack([o_r, o_t, o_h], axis=-2)


def hill_angular_velocity_eci(r_eci_m, v_eci_m_s) -> np.ndarray:
    """Angular velocity of the Hill frame relative to ECI, in ECI components [rad/s].

    ``omega_HN = (r x v) / |r|^2``: exact for the rotation of the radial direction; the slow
    out-of-plane rotation of the orbit plane under J2 (about 1e-6 of this) is not included.
    """
    r = _as3(r_eci_m, "r_eci_m")
    v = _as3(v_eci_m_s, "v_eci_m_s")
    return cross(r, v) / np.sum(r * r, axis=-1, keepdims=True)


# ----------------------------------------------------------------------------- visibility
def elevation_rad(r_sat_m, r_ground_m) -> np.ndarray:
    """Elevation [rad] of a satellite seen from a ground point on the spherical Earth.

    Both positions in the same frame (ECEF or ECI at one instant); shapes broadcast, e.g.
    ``[S, 1, 3]`` satellites against ``[1, T, 3]`` targets give ``[S, T]``. The local vertical is
    the radial direction of the ground point; 90 deg is straight overhead, 0 deg the horizon.
    """
    rs = _as3(r_sat_m, "r_sat_m")
    rg = _as3(r_ground_m, "r_ground_m")
    los = rs - rg
    up = rg / np.linalg.norm(rg, axis=-1, keepdims=True)
    sin_el = np.sum(los * up, axis=-1) / np.linalg.norm(los, axis=-1)
    return np.arcsin(np.clip(sin_el, -1.0, 1.0))


def central_angle_rad(u1, u2) -> np.ndarray:
    """Angle [rad] between directions ``u1`` and ``u2`` (need not be unit), accurate near 0 and pi."""
    a = _as3(u1, "u1")
    b = _as3(u2, "u2")
    return np.arctan2(np.linalg.norm(cross(a, b), axis=-1), np.sum(a * b, axis=-1))


def great_circle_distance_m(lat1_rad, lon1_rad, lat2_rad, lon2_rad, radius_m: float = R_EARTH_M):
    """Great-circle distance [m] on the spherical Earth between two lat/lon points (haversine)."""
    lat1 = np.asarray(lat1_rad, dtype=float)
    lat2 = np.asarray(lat2_rad, dtype=float)
    dlat = lat2 - lat1
    dlon = np.asarray(lon2_rad, dtype=float) - np.asarray(lon1_rad, dtype=float)
    hav = np.sin(dlat / 2.0) ** 2 + np.cos(lat1) * np.cos(lat2) * np.sin(dlon / 2.0) ** 2
    return 2.0 * radius_m * np.arcsin(np.sqrt(np.clip(hav, 0.0, 1.0)))
