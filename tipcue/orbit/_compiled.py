"""The orbit layer's per-point physics, written once and compiled (numba): gravity (point mass + J2),
exponential-atmosphere drag and the ephemeris' quintic Hermite interpolant.

Every user of these quantities calls the functions here: the fixed-step integrator
(:mod:`tipcue.orbit._fixed_step`), :func:`tipcue.orbit.acceleration_eci`, :class:`tipcue.orbit.Ephemeris`
(``at``, ``at_time_major``, ``states_at``), the access-window search of the mission layer and the
attitude layer's compiled flight-software loop (which interpolates the grid in its stepping loop and
needs the acceleration of the interpolated state for its reference's rate derivative).

The interpolant
---------------
On a grid of step ``h`` holding positions, velocities and accelerations, the state at
``t = (k + x) h`` (``x`` in [0, 1]) is the quintic that matches ``r, v, a`` at both ends::

    r(t) = w0 r_k + w1 h v_k + w2 h^2 a_k + w3 r_k+1 + w4 h v_k+1 + w5 h^2 a_k+1

with the basis weights ``w_i(x) = sum_m M[i, m] x^m`` (:data:`HERMITE5_MONOMIAL`), evaluated by
Horner's rule; the velocity is its time derivative. Grids are stacked ``[3, K, S, 3]`` (r, v, a).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .constants import J2_EARTH, MU_EARTH_M3_S2, OMEGA_EARTH_RAD_S, R_EARTH_M

#: The quintic Hermite interpolant in monomial form: row i is the basis function weighting
#: (r0, h v0, h^2 a0, r1, h v1, h^2 a1)[i], column m its coefficient of x^m, x in [0, 1] across an
#: interval of length h.
HERMITE5_MONOMIAL = np.array([
    [1.0, 0.0, 0.0, -10.0, 15.0, -6.0],
    [0.0, 1.0, 0.0, -6.0, 8.0, -3.0],
    [0.0, 0.0, 0.5, -1.5, 1.5, -0.5],
    [0.0, 0.0, 0.0, 10.0, -15.0, 6.0],
    [0.0, 0.0, 0.0, -4.0, 7.0, -3.0],
    [0.0, 0.0, 0.0, 0.5, -1.0, 0.5],
])

_MU = MU_EARTH_M3_S2
_J2_K = -1.5 * J2_EARTH * MU_EARTH_M3_S2 * R_EARTH_M**2
_OMEGA_E = OMEGA_EARTH_RAD_S
_R_E = R_EARTH_M

_jit = numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")


# ----------------------------------------------------------------------------- forces
@_jit
def gravity(x, y, z, j2):
    """Point-mass (+ J2 if ``j2``) acceleration [m/s^2] at ECI position ``(x, y, z)`` [m]::

        a = -mu r / |r|^3 + k [x (1 - f), y (1 - f), z (3 - f)],  k = -1.5 J2 mu R^2 / |r|^5,  f = 5 z^2 / |r|^2
    """
    r2 = x * x + y * y + z * z
    r_mag = math.sqrt(r2)
    radial = -_MU / (r2 * r_mag)
    if j2:
        k = _J2_K / (r2 * r2 * r_mag)
        radial = radial + k * (1.0 - 5.0 * z * z / r2)
        return radial * x, radial * y, radial * z + 2.0 * k * z
    return radial * x, radial * y, radial * z


@_jit
def drag(x, y, z, vx, vy, vz, rho0, h0, scale_height, k_ballistic):
    """Drag acceleration [m/s^2] in an exponential atmosphere co-rotating with the Earth:
    ``-1/2 rho(|r|) (cd A / m) |v_rel| v_rel``, ``v_rel = v - omega_E x r``, ``rho = rho0 exp(-(|r| - R - h0) / H)``."""
    wx = vx + _OMEGA_E * y
    wy = vy - _OMEGA_E * x
    wz = vz
    speed = math.sqrt(wx * wx + wy * wy + wz * wz)
    r_mag = math.sqrt(x * x + y * y + z * z)
    rho = rho0 * math.exp(-(r_mag - _R_E - h0) / scale_height)
    kd = -0.5 * rho * k_ballistic * speed
    return kd * wx, kd * wy, kd * wz


@_jit
def accelerations(y, out, j2, with_drag, rho0, h0, scale_height, k_ballistic):
    """Accelerations of states ``y [N, 6]`` (r [m], v [m/s]) into ``out [N, 3]``."""
    for s in range(y.shape[0]):
        x, yy, z = y[s, 0], y[s, 1], y[s, 2]
        ax, ay, az = gravity(x, yy, z, j2)
        if with_drag:
            dx, dy, dz = drag(x, yy, z, y[s, 3], y[s, 4], y[s, 5], rho0, h0, scale_height, k_ballistic)
            ax += dx
            ay += dy
            az += dz
        out[s, 0] = ax
        out[s, 1] = ay
        out[s, 2] = az


# ----------------------------------------------------------------------------- the interpolant
@_jit
def hermite_weights(h, n_grid, t, w):
    """Grid interval ``k`` of time ``t`` (the last interval for ``t`` at the grid's end) and the basis
    weights there: ``w[0:6]`` of the position, ``w[6:12]`` their x-derivatives (Horner's rule)."""
    kg = int(t // h)
    if kg > n_grid - 2:
        kg = n_grid - 2
    x = (t - kg * h) / h
    for i in range(6):
        wi = HERMITE5_MONOMIAL[i, 5]
        dwi = 5.0 * HERMITE5_MONOMIAL[i, 5]
        for m in range(4, 0, -1):
            wi = wi * x + HERMITE5_MONOMIAL[i, m]
            dwi = dwi * x + m * HERMITE5_MONOMIAL[i, m]
        w[i] = wi * x + HERMITE5_MONOMIAL[i, 0]
        w[6 + i] = dwi
    return kg


@_jit
def hermite_state(grid, h, kg, w, s, rv):
    """Satellite ``s``'s position and velocity into ``rv[0:3]``, ``rv[3:6]`` from the weights of
    :func:`hermite_weights`; ``grid [3, K, S, 3]`` stacks the grid's r, v and a."""
    h2 = h * h
    for i in range(3):
        r0 = grid[0, kg, s, i]
        r1 = grid[0, kg + 1, s, i]
        v0 = grid[1, kg, s, i]
        v1 = grid[1, kg + 1, s, i]
        a0 = grid[2, kg, s, i]
        a1 = grid[2, kg + 1, s, i]
        rv[i] = w[0] * r0 + w[1] * h * v0 + w[2] * h2 * a0 + w[3] * r1 + w[4] * h * v1 + w[5] * h2 * a1
        rv[3 + i] = (w[6] * r0 + w[9] * r1) / h + w[7] * v0 + w[10] * v1 + (w[8] * a0 + w[11] * a1) * h


@_jit
def states_at_times(grid, h, t, r_out, v_out):
    """Every satellite's state at each time ``t [T]``: ``r_out``, ``v_out [T, S, 3]``."""
    w = np.empty(12)
    rv = np.empty(6)
    n_grid = grid.shape[1]
    for it in range(t.shape[0]):
        kg = hermite_weights(h, n_grid, t[it], w)
        for s in range(grid.shape[2]):
            hermite_state(grid, h, kg, w, s, rv)
            for i in range(3):
                r_out[it, s, i] = rv[i]
                v_out[it, s, i] = rv[3 + i]


@_jit
def states_at_pairs(grid, h, t, sat, r_out, v_out):
    """Satellite ``sat[i]``'s state at time ``t[i]``, component-major: ``r_out``, ``v_out [3, N]``."""
    w = np.empty(12)
    rv = np.empty(6)
    n_grid = grid.shape[1]
    for i in range(t.shape[0]):
        kg = hermite_weights(h, n_grid, t[i], w)
        hermite_state(grid, h, kg, w, sat[i], rv)
        for c in range(3):
            r_out[c, i] = rv[c]
            v_out[c, i] = rv[3 + c]
