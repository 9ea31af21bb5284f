"""The orbital layer: constants, epoch, frames, elements, J2 (+ drag) propagation, constellations.

Knows nothing of MuJoCo, targets or RL; every layer above may use it.
"""

from .constants import J2_EARTH, MU_EARTH_M3_S2, OMEGA_EARTH_RAD_S, R_EARTH_M
from .constellations import Constellation, parse_walker_shells, ring, string, walker, walker_shells
from .elements import Elements, elements_to_state, state_to_elements
from .epoch import DEFAULT_EPOCH_UTC, check_epoch, earth_rotation_angle_at, earth_rotation_angle_rad, random_epoch_utc
from .frames import (
    central_angle_rad,
    ecef_to_eci,
    ecef_to_geodetic_wgs84,
    ecef_to_latlon,
    eci_to_ecef,
    elevation_rad,
    geodetic_to_ecef_wgs84,
    great_circle_distance_m,
    hill_angular_velocity_eci,
    hill_dcm,
    latlon_to_ecef,
    rotation_eci_to_ecef,
)
from .groundtrack import NodeCrossings, ascending_nodes, subsatellite_points
from .propagator import DragModel, Ephemeris, acceleration_eci, propagate

__all__ = [
    "J2_EARTH",
    "MU_EARTH_M3_S2",
    "OMEGA_EARTH_RAD_S",
    "R_EARTH_M",
    "Constellation",
    "ring",
    "string",
    "walker",
    "walker_shells",
    "parse_walker_shells",
    "Elements",
    "elements_to_state",
    "state_to_elements",
    "DEFAULT_EPOCH_UTC",
    "check_epoch",
    "earth_rotation_angle_at",
    "earth_rotation_angle_rad",
    "random_epoch_utc",
    "central_angle_rad",
    "ecef_to_eci",
    "ecef_to_geodetic_wgs84",
    "ecef_to_latlon",
    "eci_to_ecef",
    "elevation_rad",
    "geodetic_to_ecef_wgs84",
    "great_circle_distance_m",
    "hill_angular_velocity_eci",
    "hill_dcm",
    "latlon_to_ecef",
    "rotation_eci_to_ecef",
    "NodeCrossings",
    "ascending_nodes",
    "subsatellite_points",
    "DragModel",
    "Ephemeris",
    "acceleration_eci",
    "propagate",
]
