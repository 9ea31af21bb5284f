"""The episode epoch (a UTC instant) and the Earth rotation angle it implies.

The simulation clock counts seconds from the epoch. ECEF is ECI rotated about z by the Earth
rotation angle ``theta(t) = theta_0 + OMEGA_EARTH_RAD_S * t``, where ``theta_0`` is the IAU 2000
Earth rotation angle at the epoch (UT1 taken equal to UTC; the difference is under 0.9 s, i.e. under
4 arcsec of rotation, and no part of tipcue depends on absolute longitudes to that level).
"""

from __future__ import annotations

import datetime as _dt
import math

import numpy as np

from .constants import OMEGA_EARTH_RAD_S

#: The default episode epoch.
DEFAULT_EPOCH_UTC = _dt.datetime(2025, 3, 20, 12, 0, 0, tzinfo=_dt.timezone.utc)

_J2000_UTC = _dt.datetime(2000, 1, 1, 12, 0, 0, tzinfo=_dt.timezone.utc)


def check_epoch(epoch_utc: _dt.datetime) -> _dt.datetime:
    """Return ``epoch_utc`` as an aware UTC datetime, or raise ``ValueError``.

    Naive datetimes are refused: a naive time is ambiguous and silently assuming UTC would shift
    every longitude by the local offset.
    """
    if not isinstance(epoch_utc, _dt.datetime):
        raise ValueError(f"epoch_utc must be a datetime.datetime, got {type(epoch_utc).__name__}")
    if epoch_utc.tzinfo is None or epoch_utc.utcoffset() is None:
        raise ValueError(
            "epoch_utc must be timezone-aware (e.g. datetime(..., tzinfo=datetime.timezone.utc)); "
            f"got the naive datetime {epoch_utc.isoformat()}"
        )
    return epoch_utc.astimezone(_dt.timezone.utc)


def earth_rotation_angle_rad(epoch_utc: _dt.datetime) -> float:
    """IAU 2000 Earth rotation angle at ``epoch_utc`` in [0, 2 pi) [rad]."""
    epoch_utc = check_epoch(epoch_utc)
    days_since_j2000 = (epoch_utc - _J2000_UTC).total_seconds() / 86400.0
    turns = 0.7790572732640 + 1.00273781191135448 * days_since_j2000
    return float(2.0 * math.pi * (turns % 1.0))


def earth_rotation_angle_at(t_s, theta0_rad: float) -> np.ndarray:
    """Earth rotation angle [rad] at simulation times ``t_s`` [s] after an epoch whose angle is
    ``theta0_rad``. Not wrapped (the angle grows monotonically)."""
    return theta0_rad + OMEGA_EARTH_RAD_S * np.asarray(t_s, dtype=float)
