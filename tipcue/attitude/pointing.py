"""Pointing references: nadir, ground target (Earth-fixed) and inertial hold.

Semantics
---------
* **Two-axis pointing** (``NADIR`` and ``TARGET``), as Basilisk's ``locationPointing`` with
  ``useBoresightRateDamping``: only the boresight ``b`` (body +z) is constrained. The attitude
  error is the *shortest* rotation taking ``b`` onto the desired direction ``d``::

      sigma_BR = -tan(phi / 4) e,   e = (b x d) / |b x d|,   phi = angle(b, d)

  so ``|sigma_BR| <= 0.01`` means the boresight is within ``4 atan(0.01) = 2.29 deg`` of ``d``.
  The reference rate is the angular velocity of the direction itself, ``omega_RN = d x d'`` (it is
  perpendicular to ``d``): the roll rate about the boresight is therefore damped to zero and the
  roll angle is free. Unlike Basilisk, which differentiates ``sigma_BR`` numerically and sets the
  reference acceleration to zero, ``omega_RN`` and its inertial derivative ``domega_RN`` are
  computed analytically from the orbit.
* ``NADIR``: ``d`` points from the satellite to the Earth's centre; ``omega_RN`` is then the Hill
  frame's rate ``(r x v) / |r|^2``.
* ``TARGET``: ``d`` points from the satellite to a ground point fixed in ECEF, which moves with
  the Earth (``omega_E x r``) in ECI.
* ``HOLD``: three-axis hold of a fixed inertial attitude ``sigma_RN``: ``sigma_BR`` is the full
  MRP of B relative to R (short set) and ``omega_RN = 0``.

For a line of sight ``rho(t)`` (satellite to target, ECI) with ``u = rho / |rho|``::

    omega  = (rho x rho') / |rho|^2
    omega' = (rho x rho'') / |rho|^2 - 2 (rho . rho') (rho x rho') / |rho|^4

:func:`reference_chunk` computes these for T upcoming control steps at once, ``[T, S, 9]`` holding
``u_N``, ``omega_N``, ``omega'_N`` (ECI); the numpy back-end uses it, and the compiled back-end
computes the same per step inside its loop (tested equal to rounding).
"""

from __future__ import annotations

import enum

import numpy as np

from tipcue.orbit import OMEGA_EARTH_RAD_S, acceleration_eci, ecef_to_eci

from .mrp import cross

#: Number of reference values per satellite and step: direction, rate, rate derivative (ECI).
N_REF = 9


class PointingMode(enum.IntEnum):
    """Per-satellite pointing mode."""

    NADIR = 0
    TARGET = 1
    HOLD = 2


def line_of_sight_reference(rho, rho_dot, rho_ddot):
    """Unit direction, angular velocity and its derivative of line-of-sight vectors ``[..., 3]``."""
    rho = np.asarray(rho, dtype=float)
    r2 = np.sum(rho * rho, axis=-1, keepdims=True)
    u = rho / np.sqrt(r2)
    c1 = cross(rho, rho_dot)
    omega = c1 / r2
    omega_dot = cross(rho, rho_ddot) / r2 - 2.0 * np.sum(rho * rho_dot, axis=-1, keepdims=True) * c1 / (r2 * r2)
    return u, omega, omega_dot


def nadir_reference(r_eci_m, v_eci_m_s, a_eci_m_s2):
    """Reference ``(u, omega, omega')`` (ECI) for pointing the boresight at the Earth's centre."""
    r = np.asarray(r_eci_m, dtype=float)
    return line_of_sight_reference(-r, -np.asarray(v_eci_m_s), -np.asarray(a_eci_m_s2))


def target_reference(r_eci_m, v_eci_m_s, a_eci_m_s2, r_target_ecef_m, theta_rad):
    """Reference ``(u, omega, omega')`` (ECI) for pointing at Earth-fixed points.

    ``theta_rad`` is the Earth rotation angle (broadcast against the leading axes).
    """
    r_t = ecef_to_eci(r_target_ecef_m, theta_rad)
    v_t = np.empty_like(r_t)
    v_t[..., 0] = -OMEGA_EARTH_RAD_S * r_t[..., 1]
    v_t[..., 1] = OMEGA_EARTH_RAD_S * r_t[..., 0]
    v_t[..., 2] = 0.0
    a_t = np.empty_like(r_t)
    a_t[..., 0] = -(OMEGA_EARTH_RAD_S**2) * r_t[..., 0]
    a_t[..., 1] = -(OMEGA_EARTH_RAD_S**2) * r_t[..., 1]
    a_t[..., 2] = 0.0
    return line_of_sight_reference(r_t - r_eci_m, v_t - v_eci_m_s, a_t - a_eci_m_s2)


def reference_chunk(r_eci_m, v_eci_m_s, theta_rad, modes, target_ecef_m, out=None):
    """References ``[T, S, 9]`` for S satellites at T instants.

    Parameters
    ----------
    r_eci_m, v_eci_m_s : arrays [T, S, 3]
        Satellite states at the instants.
    theta_rad : array [T]
        Earth rotation angle at the instants.
    modes : int array [S]
        :class:`PointingMode` per satellite; ``HOLD`` satellites get zeros.
    target_ecef_m : array [S, 3]
        Ground points of ``TARGET`` satellites (other rows are ignored).
    out : array [T, S, 9], optional
        Written in place (only the columns of nadir and target satellites).
    """
    n_t, n_s = r_eci_m.shape[:2]
    if out is None:
        out = np.zeros((n_t, n_s, N_REF))
    modes = np.asarray(modes)
    a = acceleration_eci(r_eci_m, v_eci_m_s, j2=True)
    nadir = np.flatnonzero(modes == PointingMode.NADIR)
    target = np.flatnonzero(modes == PointingMode.TARGET)
    hold = np.flatnonzero(modes == PointingMode.HOLD)
    if nadir.size:
        u, w, wd = nadir_reference(r_eci_m[:, nadir], v_eci_m_s[:, nadir], a[:, nadir])
        out[:, nadir, 0:3], out[:, nadir, 3:6], out[:, nadir, 6:9] = u, w, wd
    if target.size:
        u, w, wd = target_reference(
            r_eci_m[:, target],
            v_eci_m_s[:, target],
            a[:, target],
            np.asarray(target_ecef_m)[target][None, :, :],
            np.asarray(theta_rad)[:, None],
        )
        out[:, target, 0:3], out[:, target, 3:6], out[:, target, 6:9] = u, w, wd
    if hold.size:
        out[:, hold, :] = 0.0
    return out


def two_axis_error(boresight_B, d_B):
    """``sigma_BR`` [..., 3] of the shortest rotation taking unit ``boresight_B`` onto unit ``d_B``.

    Uses ``sigma_RB = (b x d) / (1 + b.d + sqrt(2 (1 + b.d)))``, exact and smooth down to zero
    error; for exactly opposite vectors (180 deg) the rotation axis is ``b x x_B`` (or ``b x y_B``),
    as Basilisk's ``eHat180_B``.
    """
    b = np.asarray(boresight_B, dtype=float)
    d = np.asarray(d_B, dtype=float)
    c = cross(b, d)
    s2 = np.sum(c * c, axis=-1, keepdims=True)
    cos_phi = np.sum(b * d, axis=-1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        one_plus = np.where(cos_phi >= 0.0, 1.0 + cos_phi, s2 / (1.0 - cos_phi))
        sigma_rb = c / (one_plus + np.sqrt(2.0 * one_plus))
    degenerate = (s2 < 1e-24) & (cos_phi < 0.0)
    if np.any(degenerate):
        e180 = cross(b, np.array([1.0, 0.0, 0.0]))
        small = np.linalg.norm(e180, axis=-1, keepdims=True) < 0.1
        e180 = np.where(small, cross(b, np.array([0.0, 1.0, 0.0])), e180)
        e180 = e180 / np.linalg.norm(e180, axis=-1, keepdims=True)
        sigma_rb = np.where(degenerate, e180, sigma_rb)
    return -sigma_rb
