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

The compiled flight software (:mod:`tipcue.attitude._kernels`) computes ``u_N``, ``omega_N`` and
``omega'_N`` (ECI) per satellite at each control instant inside its stepping loop; the tests hold
them against finite differences of the line of sight and a plain-Python evaluation of these formulas.
"""

from __future__ import annotations

import enum


class PointingMode(enum.IntEnum):
    """Per-satellite pointing mode."""

    NADIR = 0
    TARGET = 1
    HOLD = 2
