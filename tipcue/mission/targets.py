"""Targets: a Poisson appearance process of Earth-fixed points, held as arrays (never objects).

A target ``i`` is the tuple (location, priority, appearance time) of the paper: ``r_ecef_m[i]`` on
the spherical Earth of radius ``R_EARTH_M``, ``u_ecef[i]`` its unit vector, ``priority[i]`` in
[0, 1] and ``appear_time_s[i]`` (seconds from the episode epoch). Targets are indexed in order of
appearance, so the targets that exist at time ``t`` are the prefix ``[:n_appeared_by(t)]``.
The sets T >= K >= I of the paper are boolean masks over these indices, held by the environment.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial import cKDTree

from tipcue.checks import check_real
from tipcue.orbit.constants import R_EARTH_M

#: Largest expected number of targets ``rate_per_hour * duration_s / 3600`` accepted by
#: :func:`sample_targets` (10 million targets hold about 0.5 GB).
MAX_EXPECTED_TARGETS = 1e7


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float, order="C", copy=True)  # a private copy: never freeze the caller's array
    a.flags.writeable = False
    return a


@dataclasses.dataclass(frozen=True, eq=False)
class Targets:
    """T targets as arrays, indexed in order of appearance (``appear_time_s`` ascending).

    The arrays are made read-only; construction validates shapes, finiteness and order.

    Attributes
    ----------
    r_ecef_m : [T, 3] float
        Earth-fixed positions [m] on the sphere of radius ``R_EARTH_M``.
    u_ecef : [T, 3] float
        Their unit vectors (``r_ecef_m / R_EARTH_M``).
    priority : [T] float
        Priorities in [0, 1] (the reward for the first image).
    appear_time_s : [T] float
        Appearance times [s] from the episode epoch, sorted ascending.
    """

    r_ecef_m: np.ndarray
    u_ecef: np.ndarray
    priority: np.ndarray
    appear_time_s: np.ndarray

    def __post_init__(self):
        r = np.asarray(self.r_ecef_m, dtype=float)
        u = np.asarray(self.u_ecef, dtype=float)
        p = np.asarray(self.priority, dtype=float)
        t = np.asarray(self.appear_time_s, dtype=float)
        if r.ndim != 2 or r.shape[1] != 3:
            raise ValueError(f"Targets.r_ecef_m must have shape [T, 3], got {r.shape}")
        n = r.shape[0]
        if u.shape != (n, 3):
            raise ValueError(f"Targets.u_ecef must have shape [{n}, 3] like r_ecef_m, got {u.shape}")
        for name, a in (("priority", p), ("appear_time_s", t)):
            if a.shape != (n,):
                raise ValueError(f"Targets.{name} must have shape [{n}], got {a.shape}")
        for name, a in (("r_ecef_m", r), ("u_ecef", u), ("priority", p), ("appear_time_s", t)):
            if not np.all(np.isfinite(a)):
                raise ValueError(f"Targets.{name} must be finite (found NaN or inf)")
        if n and not np.allclose(np.linalg.norm(u, axis=1), 1.0, rtol=0.0, atol=1e-9):
            raise ValueError("Targets.u_ecef must hold unit vectors")
        if n and not np.allclose(r, R_EARTH_M * u, rtol=0.0, atol=1e-3):
            raise ValueError("Targets.r_ecef_m must equal R_EARTH_M * u_ecef (targets lie on the spherical Earth)")
        if n and np.any((p < 0.0) | (p > 1.0)):
            raise ValueError("Targets.priority must lie in [0, 1]")
        if np.any(np.diff(t) < 0.0):
            raise ValueError("Targets.appear_time_s must be sorted ascending (targets are indexed by appearance)")
        for name, a in (("r_ecef_m", r), ("u_ecef", u), ("priority", p), ("appear_time_s", t)):
            object.__setattr__(self, name, _readonly(a))

    @property
    def n_targets(self) -> int:
        return int(self.appear_time_s.shape[0])

    def __len__(self) -> int:
        return self.n_targets

    def n_appeared_by(self, t_s) -> np.ndarray:
        """Number of targets with ``appear_time_s <= t_s`` (they are ``[:n]``); vectorized over ``t_s``."""
        return np.searchsorted(self.appear_time_s, t_s, side="right")

    @classmethod
    def from_unit_vectors(cls, u_ecef, priority, appear_time_s) -> "Targets":
        """Targets at unit vectors ``u_ecef`` [T, 3] (normalized here), with their priorities and
        appearance times (sorted ascending)."""
        u = np.asarray(u_ecef, dtype=float)
        if u.ndim != 2 or u.shape[1] != 3:
            raise ValueError(f"u_ecef must have shape [T, 3], got {u.shape}")
        norm = np.linalg.norm(u, axis=1, keepdims=True)
        if np.any(~np.isfinite(norm) | (norm == 0.0)):
            raise ValueError("u_ecef must be finite and non-zero")
        u = u / norm
        return cls(r_ecef_m=R_EARTH_M * u, u_ecef=u, priority=priority, appear_time_s=appear_time_s)


def uniform_unit_vectors(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` unit vectors [n, 3] uniform on the sphere (z ~ U[-1, 1], longitude ~ U[-pi, pi))."""
    z = rng.uniform(-1.0, 1.0, n)
    lon = rng.uniform(-np.pi, np.pi, n)
    rho = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    return np.stack([rho * np.cos(lon), rho * np.sin(lon), z], axis=1)


def sample_targets(rng: np.random.Generator, rate_per_hour: float, duration_s: float) -> Targets:
    """Draw the targets of an episode: a homogeneous Poisson appearance process over [0, duration_s).

    The count is Poisson(``rate_per_hour * duration_s / 3600``); given the count, appearance times
    are i.i.d. uniform on [0, duration_s) (then sorted), locations uniform on the sphere and
    priorities uniform on [0, 1). The draws happen in that order from ``rng``, so the result is a
    deterministic function of the generator's state.

    Raises ``ValueError`` for a ``rng`` that is not a ``numpy.random.Generator``, a rate or a
    duration that is not a finite number > 0, or an expected count above ``MAX_EXPECTED_TARGETS``.
    """
    if not isinstance(rng, np.random.Generator):
        raise ValueError(
            f"rng must be a numpy.random.Generator (e.g. numpy.random.default_rng(seed)), got {type(rng).__name__}"
        )
    rate = check_real(rate_per_hour, "rate_per_hour", 0.0, low_open=True, unit="targets per hour")
    duration = check_real(duration_s, "duration_s", 0.0, low_open=True, unit="s")
    mean = rate * duration / 3600.0
    if mean > MAX_EXPECTED_TARGETS:
        raise ValueError(
            f"rate_per_hour * duration_s / 3600 (the expected number of targets) must be <= "
            f"{MAX_EXPECTED_TARGETS:g}, got {mean:g}"
        )
    n = int(rng.poisson(mean))
    t = np.sort(rng.uniform(0.0, duration, n))
    u = uniform_unit_vectors(rng, n)
    priority = rng.uniform(0.0, 1.0, n)
    return Targets(r_ecef_m=R_EARTH_M * u, u_ecef=u, priority=priority, appear_time_s=t)


def build_target_tree(u_ecef) -> cKDTree:
    """A KD-tree over target unit vectors [T, 3] (Euclidean metric: query with a chord, see
    :func:`tipcue.mission.geometry.chord_from_central_angle`). Build it once per episode."""
    u = np.asarray(u_ecef, dtype=float)
    if u.ndim != 2 or u.shape[1] != 3:
        raise ValueError(f"u_ecef must have shape [T, 3], got {u.shape}")
    if u.shape[0] and not np.allclose(np.linalg.norm(u, axis=1), 1.0, rtol=0.0, atol=1e-9):
        raise ValueError("u_ecef must hold unit vectors (finite, norm 1)")
    return cKDTree(u)
