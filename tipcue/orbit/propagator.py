"""Propagation of all satellites at once: two-body + J2 (+ optional exponential drag).

``propagate`` integrates the stacked state of S satellites with scipy's DOP853 (an adaptive
8th-order Dormand-Prince method with 7th-order dense output) and evaluates it at the requested
times. ``Ephemeris`` precomputes a whole episode on a uniform grid (position, velocity and
acceleration every ``step_s`` seconds) and interpolates it at any time with a quintic Hermite
polynomial, whose error at the default 30 s grid is below a millimetre (see the tests and
docs/performance.md, "Episode ephemeris").
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
from scipy.integrate import solve_ivp

from . import _compiled
from .constants import R_EARTH_M

#: Integrator tolerances. rtol 1e-11: two-body energy to ~1e-11 relative and position to < 1 mm
#: (against rtol 1e-13) over 15 orbits of a 800 km orbit, at 0.5 s of CPU for 36 satellites.
DEFAULT_RTOL = 1e-11
DEFAULT_ATOL = 1e-6
#: Ephemeris grid step [s]: quintic Hermite at 30 s interpolates LEO to < 1 mm.
DEFAULT_EPHEMERIS_STEP_S = 30.0
#: How :meth:`Ephemeris.compute` integrates: compiled fixed-step RK8 on the grid, or scipy's DOP853.
EPHEMERIS_METHODS = ("rk8", "dop853")


@dataclasses.dataclass(frozen=True)
class DragModel:
    """Exponential atmosphere and a cannonball satellite (drag is off unless one is given).

    ``rho = rho0_kg_m3 * exp(-(h - h0_m) / scale_height_m)`` with ``h`` the height above the
    spherical Earth; acceleration ``-0.5 rho cd area_m2 / mass_kg |v_rel| v_rel`` with ``v_rel``
    the velocity relative to the co-rotating atmosphere. Defaults are BSK-RL's (sea-level density
    1.22 kg/m^3, 8 km scale height, Cd 2.2; 330 kg) on a cannonball of the bus's largest face,
    1.38 x 1.58 m (BSK-RL sums attitude-dependent facets, bus and solar panel): at 800 km the
    density is about 4e-44 kg/m^3 and the force is below the rounding of the gravity term (an
    episode's ephemeris is bit for bit the same with or without it), as in the reference simulator.
    """

    rho0_kg_m3: float = 1.22
    h0_m: float = 0.0
    scale_height_m: float = 8000.0
    cd: float = 2.2
    area_m2: float = 1.38 * 1.58
    mass_kg: float = 330.0

    def __post_init__(self):
        for name in ("rho0_kg_m3", "scale_height_m", "cd", "area_m2", "mass_kg"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"DragModel.{name} must be finite and > 0, got {value!r}")
        if not math.isfinite(self.h0_m):
            raise ValueError(f"DragModel.h0_m must be finite, got {self.h0_m!r}")


def _drag_params(drag: DragModel | None) -> tuple:
    """The drag switch and constants of :func:`tipcue.orbit._compiled.accelerations`."""
    if drag is None:
        return (False, 0.0, 0.0, 1.0, 0.0)
    return (True, drag.rho0_kg_m3, drag.h0_m, drag.scale_height_m, drag.cd * drag.area_m2 / drag.mass_kg)


def acceleration_eci(r_eci_m, v_eci_m_s, j2: bool = True, drag: DragModel | None = None) -> np.ndarray:
    """Acceleration [m/s^2] of states ``[..., 3]``: point mass, J2 and (if given) drag.

    The forces are :mod:`tipcue.orbit._compiled`'s (the orbit layer's one implementation), applied
    to every state.
    """
    r = np.asarray(r_eci_m, dtype=float)
    v = np.asarray(v_eci_m_s, dtype=float) if drag is not None else np.zeros_like(r)
    if r.shape[-1:] != (3,) or v.shape != r.shape:
        raise ValueError(f"r_eci_m and v_eci_m_s must be arrays [..., 3] of one shape, got {r.shape} and {v.shape}")
    y = np.ascontiguousarray(np.concatenate([r, v], axis=-1).reshape(-1, 6))
    out = np.empty((y.shape[0], 3))
    _compiled.accelerations(y, out, bool(j2), *_drag_params(drag))
    return out.reshape(r.shape)


def _check_states(r0_eci_m, v0_eci_m_s):
    r0 = np.asarray(r0_eci_m, dtype=float)
    v0 = np.asarray(v0_eci_m_s, dtype=float)
    if r0.ndim != 2 or r0.shape[1] != 3 or r0.shape[0] < 1:
        raise ValueError(f"r0_eci_m must have shape [S, 3] with S >= 1, got {r0.shape}")
    if v0.shape != r0.shape:
        raise ValueError(f"v0_eci_m_s must have the shape of r0_eci_m {r0.shape}, got {v0.shape}")
    if not (np.all(np.isfinite(r0)) and np.all(np.isfinite(v0))):
        raise ValueError("r0_eci_m and v0_eci_m_s must be finite (found NaN or inf)")
    if np.any(np.linalg.norm(r0, axis=1) <= R_EARTH_M):
        raise ValueError("every r0_eci_m must lie above the Earth's surface (|r| > R_EARTH_M)")
    return r0, v0


def _check_times(t_s) -> np.ndarray:
    t = np.asarray(t_s, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"t_s must be a non-empty 1-D array of times [s], got shape {t.shape}")
    if not np.all(np.isfinite(t)) or np.any(t < 0.0):
        raise ValueError("t_s must be finite and >= 0 (seconds after the initial state)")
    return t


def _integrate(r0, v0, t_sorted, j2, drag, rtol, atol):
    """DOP853 on the stacked state; returns y of shape [S, 6, T] at sorted times ``t_sorted``."""
    n_sat = r0.shape[0]
    y0 = np.concatenate([r0, v0], axis=1).reshape(-1)

    def rhs(_t, y):
        state = y.reshape(n_sat, 6)
        dy = np.empty_like(state)
        dy[:, :3] = state[:, 3:]
        dy[:, 3:] = acceleration_eci(state[:, :3], state[:, 3:], j2=j2, drag=drag)
        return dy.reshape(-1)

    t_end = float(t_sorted[-1])
    if t_end == 0.0:
        return np.repeat(y0.reshape(n_sat, 6)[:, :, None], t_sorted.size, axis=2)
    sol = solve_ivp(rhs, (0.0, t_end), y0, method="DOP853", t_eval=t_sorted, rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"orbit propagation failed: {sol.message}")
    return sol.y.reshape(n_sat, 6, t_sorted.size)


def propagate(
    r0_eci_m,
    v0_eci_m_s,
    t_s,
    j2: bool = True,
    drag: DragModel | None = None,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
):
    """Propagate S satellites from their states at t = 0 to the times ``t_s``.

    Parameters
    ----------
    r0_eci_m, v0_eci_m_s : arrays [S, 3]
        Initial ECI positions [m] and velocities [m/s].
    t_s : array [T]
        Times [s] after the initial state, >= 0, in any order.
    j2 : bool
        Include the J2 zonal harmonic (on by default).
    drag : DragModel or None
        Exponential-atmosphere drag (off by default).

    Returns
    -------
    (r_eci_m, v_eci_m_s) : arrays [S, T, 3]
    """
    r0, v0 = _check_states(r0_eci_m, v0_eci_m_s)
    t = _check_times(t_s)
    t_unique, inverse = np.unique(t, return_inverse=True)
    y = _integrate(r0, v0, t_unique, j2, drag, rtol, atol)[:, :, inverse]
    return np.moveaxis(y[:, :3], 1, 2), np.moveaxis(y[:, 3:], 1, 2)


@dataclasses.dataclass(frozen=True, eq=False)
class Ephemeris:
    """A precomputed ephemeris of S satellites on a uniform time grid, interpolable at any time.

    Build it with :meth:`compute`. Arrays are stored time-major (``[K, S, 3]``) so that the state of
    every satellite at one instant is contiguous.
    """

    step_s: float
    duration_s: float
    r_eci_m: np.ndarray  # [K, S, 3]
    v_eci_m_s: np.ndarray  # [K, S, 3]
    a_eci_m_s2: np.ndarray  # [K, S, 3]

    @classmethod
    def compute(
        cls,
        r0_eci_m,
        v0_eci_m_s,
        duration_s: float,
        step_s: float = DEFAULT_EPHEMERIS_STEP_S,
        j2: bool = True,
        drag: DragModel | None = None,
        method: str = "rk8",
    ) -> "Ephemeris":
        """Integrate from t = 0 to ``duration_s`` and sample every ``step_s`` seconds.

        ``method="rk8"`` (default): the 8th-order Dormand-Prince tableau stepped at ``step_s`` in a
        compiled loop (:mod:`tipcue.orbit._fixed_step`; ~20 ms for 15 orbits); ``"dop853"``: scipy's
        adaptive DOP853 at rtol 1e-11 (:func:`propagate`'s integrator; ~0.5 s). Over 15 orbits at
        800 km they agree to < 1 mm, and rk8 is the closer of the two to DOP853 at rtol 1e-13
        (0.01 mm against 0.7 mm).
        """
        if not (math.isfinite(duration_s) and duration_s > 0.0):
            raise ValueError(f"duration_s must be finite and > 0, got {duration_s!r}")
        if not (math.isfinite(step_s) and 0.0 < step_s <= 120.0):
            raise ValueError(f"step_s must be in (0, 120] s (the interpolation's validity), got {step_s!r}")
        if method not in EPHEMERIS_METHODS:
            raise ValueError(f"method must be one of {EPHEMERIS_METHODS}, got {method!r}")
        if drag is not None and not isinstance(drag, DragModel):
            raise ValueError(f"drag must be None or a DragModel, got {drag!r}")
        r0, v0 = _check_states(r0_eci_m, v0_eci_m_s)
        n_steps = int(math.ceil(duration_s / step_s - 1e-9))
        t_grid = np.arange(n_steps + 1) * step_s
        if method == "rk8":
            from ._fixed_step import rk8_grid

            r, v, a = rk8_grid(r0, v0, step_s, n_steps, j2, _drag_params(drag))
            if not (np.all(np.isfinite(r)) and np.all(np.linalg.norm(r, axis=-1) > R_EARTH_M)):
                raise RuntimeError("orbit propagation failed: a state left the valid region (non-finite or below the surface)")
        else:
            y = _integrate(r0, v0, t_grid, j2, drag, DEFAULT_RTOL, DEFAULT_ATOL)  # [S, 6, K]
            r = np.ascontiguousarray(np.transpose(y[:, :3], (2, 0, 1)))
            v = np.ascontiguousarray(np.transpose(y[:, 3:], (2, 0, 1)))
            a = acceleration_eci(r, v, j2=j2, drag=drag)
        for arr in (r, v, a):
            arr.flags.writeable = False
        return cls(step_s=float(step_s), duration_s=float(t_grid[-1]), r_eci_m=r, v_eci_m_s=v, a_eci_m_s2=a)

    @property
    def n_satellites(self) -> int:
        return self.r_eci_m.shape[1]

    @property
    def t_grid_s(self) -> np.ndarray:
        return np.arange(self.r_eci_m.shape[0]) * self.step_s

    @functools.cached_property
    def grid(self) -> np.ndarray:
        """The grid's positions, velocities and accelerations stacked ``[3, K, S, 3]`` (read-only): the
        layout of the compiled interpolant (:mod:`tipcue.orbit._compiled`)."""
        grid = np.ascontiguousarray(np.stack([self.r_eci_m, self.v_eci_m_s, self.a_eci_m_s2]), dtype=float)
        grid.flags.writeable = False
        return grid

    def _check_in_range(self, t: np.ndarray | float) -> None:
        """Times (an array, or one float) in [0, duration_s]."""
        t_min, t_max = (t, t) if isinstance(t, float) else (t.min(), t.max()) if t.size else (0.0, 0.0)
        if not (0.0 <= t_min and t_max <= self.duration_s):  # also False for NaN
            raise ValueError(f"ephemeris times must lie in [0, {self.duration_s}] s")

    def at(self, t_s):
        """ECI position [m] and velocity [m/s] at time(s) ``t_s`` in [0, duration_s].

        A scalar time gives arrays [S, 3]; a 1-D array of T times gives [S, T, 3] (the layout of
        :func:`propagate`); use :meth:`at_time_major` for [T, S, 3].
        """
        if isinstance(t_s, (float, int)) and not isinstance(t_s, bool):  # one time (the per-step call)
            t = float(t_s)
            self._check_in_range(t)
            r = np.empty((1, self.n_satellites, 3))
            v = np.empty_like(r)
            _compiled.states_at_times(self.grid, self.step_s, np.full(1, t), r, v)
            return r[0], v[0]
        if np.ndim(t_s) == 0:
            r, v = self.at_time_major(np.array([float(t_s)]))
            return r[0], v[0]
        r, v = self.at_time_major(t_s)
        return np.swapaxes(r, 0, 1), np.swapaxes(v, 0, 1)

    def at_time_major(self, t_s):
        """Like :meth:`at` for a 1-D array of times, returning arrays [T, S, 3]: the quintic Hermite
        interpolant of the grid (:mod:`tipcue.orbit._compiled`)."""
        t = np.asarray(t_s, dtype=float)
        if t.ndim != 1:
            raise ValueError(f"t_s must be a scalar or a 1-D array, got shape {t.shape}")
        self._check_in_range(t)
        r = np.empty((t.size, self.n_satellites, 3))
        v = np.empty_like(r)
        _compiled.states_at_times(self.grid, self.step_s, np.ascontiguousarray(t), r, v)
        return r, v

    def states_at(self, t_s, satellite):
        """Satellite ``satellite[i]``'s position [m] and velocity [m/s] at time ``t_s[i]``, for N
        (time, satellite) pairs: arrays component-major ``[3, N]`` (the access-window search's layout)."""
        t = np.ascontiguousarray(t_s, dtype=float)
        sat = np.ascontiguousarray(satellite, dtype=np.int64)
        if t.ndim != 1 or sat.shape != t.shape:
            raise ValueError(f"t_s and satellite must be 1-D arrays of one length, got {t.shape} and {sat.shape}")
        self._check_in_range(t)
        if sat.size and not (0 <= sat.min() and sat.max() < self.n_satellites):
            raise ValueError(f"satellite indices must be in [0, {self.n_satellites - 1}]")
        r = np.empty((3, t.size))
        v = np.empty_like(r)
        _compiled.states_at_pairs(self.grid, self.step_s, t, sat, r, v)
        return r, v
