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


_MONTHS = 12


def random_epoch_utc(rng: np.random.Generator, first_year: int = 2000, end_year: int = 2022) -> _dt.datetime:
    """An epoch drawn as BSK-RL's ``random_epoch`` draws it (``bsk_rl.utils.orbital``), from ``rng``.

    Year in [first_year, end_year), month uniform, day in [1, 27], hour in [0, 22], minute and second
    in [0, 58], millisecond in [0, 998] (BSK-RL's exclusive upper bounds, kept as they are).
    """
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    if not (isinstance(first_year, int) and isinstance(end_year, int) and 1900 <= first_year < end_year <= 2200):
        raise ValueError(f"need ints 1900 <= first_year < end_year <= 2200, got {first_year!r}, {end_year!r}")
    year = int(rng.integers(first_year, end_year))
    month = int(rng.integers(0, _MONTHS)) + 1
    day = int(rng.integers(1, 28))
    hour = int(rng.integers(0, 23))
    minute = int(rng.integers(0, 59))
    second = int(rng.integers(0, 59))
    millisecond = int(rng.integers(0, 999))
    return _dt.datetime(year, month, day, hour, minute, second, 1000 * millisecond, tzinfo=_dt.timezone.utc)


def earth_rotation_angle_at(t_s, theta0_rad: float) -> np.ndarray:
    """Earth rotation angle [rad] at simulation times ``t_s`` [s] after an epoch whose angle is
    ``theta0_rad``. Not wrapped (the angle grows monotonically)."""
    return theta0_rad + OMEGA_EARTH_RAD_S * np.asarray(t_s, dtype=float)
