"""Ground geometry of a field of regard on the spherical Earth: elevation, central angle, ground radius.

A satellite at distance ``r_sat_m`` from the Earth's centre sees a ground point on the sphere of
radius ``radius_m`` (default ``R_EARTH_M``, the simulation's Earth) at elevation ``el`` when the
*central angle* ``lam`` between the point and the sub-satellite point satisfies

    lam = arccos(radius_m * cos(el) / r_sat_m) - el,        el = atan2(r_sat_m cos(lam) - radius_m, r_sat_m sin(lam)).

The field of regard "elevation >= el_min" is therefore the spherical cap of central angle
``lam(el_min)`` around the sub-satellite point, of great-circle (ground) radius ``radius_m * lam``.
At 800 km altitude, 58 deg is a 435 km ground radius and a 500 km ground radius is about 54 deg.

All functions are vectorized over their arguments (numpy broadcasting) and return float arrays
(0-d for scalar inputs). Angles in radians, lengths in metres.
"""

from __future__ import annotations

import numpy as np

from tipcue.orbit.constants import R_EARTH_M


def _check_radius(r_sat_m, radius_m):
    r = np.asarray(r_sat_m, dtype=float)
    if not np.all(np.isfinite(r)) or np.any(r <= radius_m):
        raise ValueError(f"r_sat_m must be finite and > the Earth radius {radius_m} m (above the surface)")
    return r


def max_central_angle_rad(min_elevation_rad, r_sat_m, radius_m: float = R_EARTH_M) -> np.ndarray:
    """Central angle [rad] of the cap where a satellite at ``r_sat_m`` is seen at elevation >= ``min_elevation_rad``.

    ``lam = arccos(radius_m cos(el) / r_sat_m) - el``; ``min_elevation_rad`` in [0, pi/2].
    Increases with ``r_sat_m`` and decreases with the elevation (0 at 90 deg).
    """
    el = np.asarray(min_elevation_rad, dtype=float)
    if not np.all(np.isfinite(el)) or np.any(el < 0.0) or np.any(el > 0.5 * np.pi):
        raise ValueError("min_elevation_rad must be in [0, pi/2] rad")
    r = _check_radius(r_sat_m, radius_m)
    return np.arccos(radius_m * np.cos(el) / r) - el


def elevation_from_central_angle_rad(central_angle_rad, r_sat_m, radius_m: float = R_EARTH_M) -> np.ndarray:
    """Elevation [rad] of a satellite at ``r_sat_m`` seen from a ground point ``central_angle_rad`` from its
    sub-satellite point: ``atan2(r cos(lam) - R, r sin(lam))`` (negative below the horizon)."""
    lam = np.asarray(central_angle_rad, dtype=float)
    if not np.all(np.isfinite(lam)) or np.any(lam < 0.0) or np.any(lam > np.pi):
        raise ValueError("central_angle_rad must be in [0, pi] rad")
    r = _check_radius(r_sat_m, radius_m)
    return np.arctan2(r * np.cos(lam) - radius_m, r * np.sin(lam))


def ground_radius_to_central_angle_rad(ground_radius_m, radius_m: float = R_EARTH_M) -> np.ndarray:
    """Central angle [rad] of a great-circle ground distance [m]: ``d / R``, for d in [0, pi R]."""
    d = np.asarray(ground_radius_m, dtype=float)
    if not np.all(np.isfinite(d)) or np.any(d < 0.0) or np.any(d > np.pi * radius_m):
        raise ValueError(f"ground_radius_m must be in [0, pi * {radius_m}] m (half the Earth's circumference)")
    return d / radius_m


def central_angle_to_ground_radius_m(central_angle_rad, radius_m: float = R_EARTH_M) -> np.ndarray:
    """Great-circle ground distance [m] of a central angle [rad]: ``R lam``."""
    return radius_m * np.asarray(central_angle_rad, dtype=float)


def min_elevation_to_ground_radius_m(min_elevation_rad, r_sat_m, radius_m: float = R_EARTH_M) -> np.ndarray:
    """Ground radius [m] of the field of regard "elevation >= ``min_elevation_rad``" of a satellite at ``r_sat_m``."""
    return radius_m * max_central_angle_rad(min_elevation_rad, r_sat_m, radius_m)


def ground_radius_to_min_elevation_rad(ground_radius_m, r_sat_m, radius_m: float = R_EARTH_M) -> np.ndarray:
    """Elevation [rad] at the edge of a ground circle of radius ``ground_radius_m`` around the sub-satellite point."""
    lam = ground_radius_to_central_angle_rad(ground_radius_m, radius_m)
    return elevation_from_central_angle_rad(lam, r_sat_m, radius_m)


def chord_from_central_angle(central_angle_rad) -> np.ndarray:
    """Straight-line distance between two unit vectors ``central_angle_rad`` apart: ``2 sin(lam / 2)``.

    The radius to give a KD-tree of unit vectors (Euclidean metric) for an angular radius.
    """
    return 2.0 * np.sin(0.5 * np.asarray(central_angle_rad, dtype=float))
