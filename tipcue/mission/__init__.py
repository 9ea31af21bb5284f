"""The mission layer's geometric core: targets, access windows and scan coverage (spherical Earth).

* :mod:`.targets` -- ``Targets`` (arrays in order of appearance), ``sample_targets`` (the Poisson
  appearance process), ``build_target_tree`` (KD-tree over target unit vectors).
* :mod:`.access` -- ``compute_access_windows`` -> ``AccessWindows`` (every satellite-target
  interval with elevation >= 58 deg, refined to 0.1 s, with the look-ups the environment needs).
* :mod:`.scanning` -- ``scanned_targets``: the targets a nadir scan reveals (500 km ground radius).
* :mod:`.geometry` -- elevation <-> central angle <-> ground radius on the spherical Earth.
* :mod:`.comm` -- ``Knowledge`` (each satellite's K_s and I_s) and the communication models.
* :mod:`.ledger` -- ``RewardLedger``: first image pays its priority, same-step ties split.

Imports only :mod:`tipcue.orbit`; knows nothing of MuJoCo, attitude, the environment or RL.
"""

from .access import (
    DEFAULT_MIN_ELEVATION_RAD,
    DEFAULT_SAMPLE_STEP_S,
    DEFAULT_TOLERANCE_S,
    AccessWindows,
    compute_access_windows,
)
from .comm import COMM_MODES, CommConfig, Knowledge, line_of_sight_links
from .geometry import (
    central_angle_to_ground_radius_m,
    chord_from_central_angle,
    elevation_from_central_angle_rad,
    ground_radius_to_central_angle_rad,
    ground_radius_to_min_elevation_rad,
    max_central_angle_rad,
    min_elevation_to_ground_radius_m,
)
from .ledger import RewardLedger
from .scanning import DEFAULT_SCAN_RADIUS_M, scanned_targets
from .targets import MAX_EXPECTED_TARGETS, Targets, build_target_tree, sample_targets, uniform_unit_vectors

__all__ = [
    "DEFAULT_MIN_ELEVATION_RAD",
    "DEFAULT_SAMPLE_STEP_S",
    "DEFAULT_TOLERANCE_S",
    "AccessWindows",
    "compute_access_windows",
    "COMM_MODES",
    "CommConfig",
    "Knowledge",
    "line_of_sight_links",
    "RewardLedger",
    "central_angle_to_ground_radius_m",
    "chord_from_central_angle",
    "elevation_from_central_angle_rad",
    "ground_radius_to_central_angle_rad",
    "ground_radius_to_min_elevation_rad",
    "max_central_angle_rad",
    "min_elevation_to_ground_radius_m",
    "DEFAULT_SCAN_RADIUS_M",
    "scanned_targets",
    "MAX_EXPECTED_TARGETS",
    "Targets",
    "build_target_tree",
    "sample_targets",
    "uniform_unit_vectors",
]
