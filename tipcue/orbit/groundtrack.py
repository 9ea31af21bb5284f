"""Ground tracks: sub-satellite points and ascending-node crossings from an ephemeris."""

from __future__ import annotations

import dataclasses

import numpy as np

from .epoch import earth_rotation_angle_at
from .frames import ecef_to_latlon, eci_to_ecef
from .propagator import Ephemeris


def subsatellite_points(ephemeris: Ephemeris, theta0_rad: float, t_s):
    """Geocentric ``(lat_rad, lon_rad, alt_m)`` of every satellite at times ``t_s``, arrays [T, S]."""
    t = np.atleast_1d(np.asarray(t_s, dtype=float))
    r_eci, _ = ephemeris.at_time_major(t)
    theta = earth_rotation_angle_at(t, theta0_rad)[:, None]
    return ecef_to_latlon(eci_to_ecef(r_eci, theta))


@dataclasses.dataclass(frozen=True)
class NodeCrossings:
    """Ascending-node crossings of one satellite: times [s] and ECEF longitudes [rad]."""

    t_s: np.ndarray
    lon_rad: np.ndarray


def ascending_nodes(ephemeris: Ephemeris, theta0_rad: float, tol_s: float = 1e-3) -> list[NodeCrossings]:
    """Times and longitudes where each satellite crosses the equator northward, refined by bisection."""
    t_grid = ephemeris.t_grid_s
    z = ephemeris.r_eci_m[:, :, 2]  # [K, S]
    k, s = np.nonzero((z[:-1] < 0.0) & (z[1:] >= 0.0))
    lo, hi = t_grid[k], t_grid[k + 1]
    while np.any(hi - lo > tol_s):
        mid = 0.5 * (lo + hi)
        r_mid, _ = ephemeris.at_time_major(mid)
        below = r_mid[np.arange(mid.size), s, 2] < 0.0
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    t_node = 0.5 * (lo + hi)
    r_node, _ = ephemeris.at_time_major(t_node)
    theta = earth_rotation_angle_at(t_node, theta0_rad)
    r_ecef = eci_to_ecef(r_node[np.arange(t_node.size), s], theta)
    lon = np.arctan2(r_ecef[:, 1], r_ecef[:, 0])
    out = []
    for sat in range(ephemeris.n_satellites):
        sel = s == sat
        order = np.argsort(t_node[sel])
        out.append(NodeCrossings(t_s=t_node[sel][order], lon_rad=lon[sel][order]))
    return out
