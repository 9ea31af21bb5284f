"""Constellation geometries: the paper's ring and string, and Walker-delta.

Satellites are indexed front to back: satellite ``k + 1`` trails satellite ``k`` along the orbit
(in a string, satellite 0 is the leader). All orbits are circular, so the true anomaly is the
argument of latitude measured from the ascending node.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..checks import check_int, check_real
from .constants import MU_EARTH_M3_S2, R_EARTH_M
from .elements import elements_to_state

MIN_ALTITUDE_KM = 200.0
MAX_ALTITUDE_KM = 2000.0


@dataclasses.dataclass(frozen=True, eq=False)
class Constellation:
    """Circular orbits of S satellites, as element arrays of shape [S] (angles in radians)."""

    name: str
    a_m: np.ndarray
    i_rad: np.ndarray
    raan_rad: np.ndarray
    arg_lat_rad: np.ndarray

    @property
    def n_satellites(self) -> int:
        return int(self.a_m.shape[0])

    @property
    def altitude_m(self) -> np.ndarray:
        return self.a_m - R_EARTH_M

    @property
    def period_s(self) -> np.ndarray:
        """Two-body (Keplerian) orbital period of each satellite [s]."""
        return 2.0 * np.pi * np.sqrt(self.a_m**3 / MU_EARTH_M3_S2)

    def shifted(self, raan_offset_rad: float = 0.0, arg_lat_offset_rad: float = 0.0) -> "Constellation":
        """The same constellation turned as a whole: every right ascension of the ascending node
        plus ``raan_offset_rad`` and every argument of latitude plus ``arg_lat_offset_rad`` (the
        relative geometry is unchanged). BSK-RL's ``walker_delta_args`` draws both U[0, 2 pi) per
        episode (``randomize_lan``, ``randomize_true_anomaly``)."""
        d_raan = check_real(raan_offset_rad, "raan_offset_rad", -1e3, 1e3, unit="rad")
        d_u = check_real(arg_lat_offset_rad, "arg_lat_offset_rad", -1e3, 1e3, unit="rad")
        return dataclasses.replace(
            self,
            raan_rad=np.mod(self.raan_rad + d_raan, 2 * np.pi),
            arg_lat_rad=np.mod(self.arg_lat_rad + d_u, 2 * np.pi),
        )

    def initial_state_eci(self):
        """ECI position [m] and velocity [m/s] of every satellite at t = 0, arrays [S, 3]."""
        zeros = np.zeros_like(self.a_m)
        return elements_to_state(self.a_m, zeros, self.i_rad, self.raan_rad, zeros, self.arg_lat_rad)


def _check_altitude(alt_km) -> float:
    return check_real(alt_km, "alt_km", MIN_ALTITUDE_KM, MAX_ALTITUDE_KM, unit="km")


def _build(name, n, alt_km, inc_deg, raan_deg, arg_lat_deg) -> Constellation:
    a = np.full(n, R_EARTH_M + alt_km * 1e3)
    return Constellation(
        name=name,
        a_m=a,
        i_rad=np.full(n, math.radians(inc_deg)),
        raan_rad=np.mod(np.radians(np.broadcast_to(np.asarray(raan_deg, dtype=float), (n,))), 2 * np.pi),
        arg_lat_rad=np.mod(np.radians(np.asarray(arg_lat_deg, dtype=float)), 2 * np.pi),
    )


def ring(
    n_satellites: int,
    alt_km: float = 800.0,
    inclination_deg: float = 90.0,
    raan_deg: float = 0.0,
    arg_lat0_deg: float = 0.0,
) -> Constellation:
    """The paper's ring: S satellites equally spaced in one circular plane (i = 90 deg, 800 km)."""
    n = check_int(n_satellites, "n_satellites", 1)
    alt = _check_altitude(alt_km)
    inc = check_real(inclination_deg, "inclination_deg", 0.0, 180.0, unit="deg")
    raan = check_real(raan_deg, "raan_deg", -360.0, 360.0, unit="deg")
    u0 = check_real(arg_lat0_deg, "arg_lat0_deg", -360.0, 360.0, unit="deg")
    return _build(f"ring-{n}", n, alt, inc, raan, u0 - np.arange(n) * (360.0 / n))


def string(
    n_satellites: int,
    spacing_deg: float = 10.0,
    alt_km: float = 800.0,
    inclination_deg: float = 60.0,
    raan_deg: float = 0.0,
    arg_lat0_deg: float = 0.0,
) -> Constellation:
    """The paper's string: S satellites 10 deg apart in true anomaly in one plane (i = 60 deg, 800 km).

    Satellite 0 leads; the string may not wrap: ``(S - 1) * spacing_deg < 360``.
    """
    n = check_int(n_satellites, "n_satellites", 1)
    spacing = check_real(spacing_deg, "spacing_deg", 0.0, 360.0, unit="deg")
    if spacing == 0.0:
        raise ValueError("spacing_deg must be > 0 (two satellites may not share a slot)")
    if (n - 1) * spacing >= 360.0:
        max_n = int(math.ceil(360.0 / spacing))
        raise ValueError(
            f"a string of {n} satellites {spacing} deg apart would wrap past 360 deg; "
            f"at that spacing at most {max_n} satellites fit (use ring() for a full circle)"
        )
    alt = _check_altitude(alt_km)
    inc = check_real(inclination_deg, "inclination_deg", 0.0, 180.0, unit="deg")
    raan = check_real(raan_deg, "raan_deg", -360.0, 360.0, unit="deg")
    u0 = check_real(arg_lat0_deg, "arg_lat0_deg", -360.0, 360.0, unit="deg")
    return _build(f"string-{n}", n, alt, inc, raan, u0 - np.arange(n) * spacing)


def walker(
    n_satellites: int,
    planes: int,
    phasing: int,
    inclination_deg: float,
    alt_km: float,
    raan0_deg: float = 0.0,
) -> Constellation:
    """Walker-delta ``i: T/P/F``: T satellites in P planes with nodes spread over 360 deg.

    Plane p has RAAN ``raan0 + p * 360 / P``; its satellite j sits at argument of latitude
    ``-j * 360 / (T / P) + p * F * 360 / T`` (so that, as in ring and string, j + 1 trails j).
    """
    n = check_int(n_satellites, "n_satellites", 1)
    n_planes = check_int(planes, "planes", 1)
    if n % n_planes:
        raise ValueError(f"planes must divide n_satellites: {n} satellites cannot fill {n_planes} planes equally")
    check_int(phasing, "phasing (in [0, planes - 1])", 0, n_planes - 1)
    inc = check_real(inclination_deg, "inclination_deg", 0.0, 180.0, unit="deg")
    alt = _check_altitude(alt_km)
    raan0 = check_real(raan0_deg, "raan0_deg", -360.0, 360.0, unit="deg")
    per_plane = n // n_planes
    p = np.repeat(np.arange(n_planes), per_plane)
    j = np.tile(np.arange(per_plane), n_planes)
    raan = raan0 + p * (360.0 / n_planes)
    arg_lat = -j * (360.0 / per_plane) + p * phasing * (360.0 / n)
    return _build(f"walker-{inc:g}:{n}/{n_planes}/{int(phasing)}", n, alt, inc, raan, arg_lat)


def parse_walker_shells(spec: str) -> tuple[tuple[float, int, int, int, float], ...]:
    """Walker shells written ``"i:T/P/F@alt_km"``, several joined by ``,`` or ``;`` (e.g.
    ``"53:1000/25/1@550, 70:500/10/1@570"``): a tuple of ``(inclination_deg, T, P, F, alt_km)``."""
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f"walker shells must be a string 'i:T/P/F@alt_km[, ...]' (e.g. '53:1000/25/1@550'), got {spec!r}")
    shells = []
    for part in spec.replace(";", ",").split(","):
        text = part.strip()
        try:
            inc, rest = text.split(":")
            tpf, alt = rest.split("@")
            t, p, f = tpf.split("/")
            shells.append((float(inc), int(t), int(p), int(f), float(alt)))
        except ValueError:
            raise ValueError(
                f"walker shell {text!r} is not 'i:T/P/F@alt_km' (inclination deg : satellites / planes / phasing "
                "@ altitude km, e.g. '53:1000/25/1@550')"
            ) from None
    return tuple(shells)


def walker_shells(spec: str, raan0_deg: float = 0.0) -> Constellation:
    """Several Walker-delta shells as one constellation (:func:`parse_walker_shells`; each shell as
    :func:`walker`), satellites numbered shell by shell in the order written."""
    parts = []
    for k, (inc, t, p, f, alt) in enumerate(parse_walker_shells(spec)):
        try:
            parts.append(walker(t, p, f, inc, alt, raan0_deg))
        except ValueError as exc:
            raise ValueError(f"walker shell {k + 1} ({inc:g}:{t}/{p}/{f}@{alt:g}): {exc}") from None
    if len(parts) == 1:
        return parts[0]
    return Constellation(
        name="+".join(c.name for c in parts),
        a_m=np.concatenate([c.a_m for c in parts]),
        i_rad=np.concatenate([c.i_rad for c in parts]),
        raan_rad=np.concatenate([c.raan_rad for c in parts]),
        arg_lat_rad=np.concatenate([c.arg_lat_rad for c in parts]),
    )
