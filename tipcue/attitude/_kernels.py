"""The flight software and the stepping loop, compiled (numba): the one implementation.

One *evaluation* at a control instant ``t_k``: read the state from MuJoCo's ``qpos``/``qvel``, form
the pointing reference at ``t_k`` (the semantics of :mod:`tipcue.attitude.pointing`: the ephemeris
interpolated and the point-mass + J2 acceleration by the orbit layer's compiled functions,
:mod:`tipcue.orbit._compiled`), the attitude error, the MRP steering law and the full nonlinear rate
servo (the laws of :mod:`tipcue.attitude.control`), the wheel torque and speed limits, and write the
motor torques into ``ctrl``. The integral of the rate error is written to ``z_new``; the caller
commits it (``z[:] = z_new``) only when it then steps the physics, so an evaluation can be repeated
without side effects. The tests hold every piece against plain-Python references written from the
published laws (``tests/test_attitude.py``).

Other arrays (S satellites): ``modes [S]`` (int64), ``target_ecef [S, 3]``, ``hold_sigma_RN [S, 3]``,
``z`` / ``z_new [S, 3]``, ``out [S, N_OUT]`` (the evaluation's results, columns below) and
``params [N_PARAMS]`` (gains and limits, indices below; built by :class:`FlightSoftwareParameters`
in :mod:`tipcue.attitude.config`).

The loop ``advance_loop`` calls MuJoCo's C ``mj_step`` directly (by its address in the ``mujoco``
package's library), one physics step at a time, which is exactly what ``mujoco.mj_step(m, d,
nstep=k)`` does, without returning to Python between control steps. Where that address cannot be
found, constructing :class:`tipcue.attitude.AttitudeSim` is an error (there is no other loop).

Debugging: with ``NUMBA_DISABLE_JIT=1`` every function here (and the env's event loop) runs as
Python, the same source; the one stand-in is :func:`_call_mj_step`, which then calls the same C
``mj_step`` through :mod:`ctypes` instead of the compiled call.
"""

from __future__ import annotations

import collections
import ctypes
import glob
import math
import os

import mujoco
import numpy as np

import numba
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from tipcue.orbit import OMEGA_EARTH_RAD_S
from tipcue.orbit._compiled import gravity, hermite_state, hermite_weights

from .pointing import PointingMode

# params indices
P_K1, P_K3, P_OMEGA_MAX, P_P, P_KI, P_INT_LIMIT, P_FEEDFORWARD, P_DT = range(8)
P_IX, P_IY, P_IZ, P_JS, P_U_MAX, P_OMEGA_W_MAX, P_SETTLE_TOL, P_DIVERGE_RATE = range(8, 16)
P_SETTLE_RATE_TOL = 16  # rate-error norm tolerance of ``settled`` [rad/s]; inf: no rate requirement
N_PARAMS = 17

# out columns
O_SIGMA_BR = 0  # 3
O_OMEGA_BR = 3  # 3
O_ERR_NORM = 6
O_BORESIGHT_N = 7  # 3
O_U = 10  # 3: motor torque command applied over the next control period [N m]
O_LR = 13  # 3: required torque L_r before limits [N m]
O_OMEGA_RN_B = 16  # 3
O_SETTLED = 19  # |sigma_BR| <= P_SETTLE_TOL and |omega_BR| <= P_SETTLE_RATE_TOL
N_OUT = 20

# recorded columns (per step and satellite)
R_SIGMA_BN = 0  # 3
R_OMEGA_BN = 3  # 3
R_WHEEL = 6  # 3
R_ERR_NORM = 9
R_BORESIGHT_N = 10  # 3
R_U = 13  # 3
R_SIGMA_BR = 16  # 3
R_OMEGA_BR = 19  # 3: rate error omega_BN - omega_RN, body frame [rad/s]
N_REC = 22

MODE_NADIR = int(PointingMode.NADIR)
MODE_TARGET = int(PointingMode.TARGET)
MODE_HOLD = int(PointingMode.HOLD)

#: Status returned by an evaluation: 0 is fine, ``s + 1`` flags satellite ``s`` as diverged.
STATUS_OK = 0

_OMEGA_E = OMEGA_EARTH_RAD_S
_OMEGA_E2 = OMEGA_EARTH_RAD_S**2

_jit = numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")

#: The stepping loop's state, as :func:`advance_loop` and :func:`evaluate` take it
#: (:meth:`tipcue.attitude.AttitudeSim.loop_state`): MuJoCo's ``mj_step`` address and the model's and
#: data's, physics steps per control period, the MuJoCo state views ``qpos``, ``qvel``, ``ctrl``, the
#: time of step 0 ``t0`` [s], the control period ``tc`` [s], the Earth angle at t = 0 ``theta0``
#: [rad], the ephemeris grid ``eph`` and its step ``eph_h`` [s], the pointing ``modes [S]``,
#: ``target_ecef [S, 3]``, ``hold_sigma_RN [S, 3]``, the rate servo's integral ``z`` / ``z_new``
#: ``[S, 3]``, the evaluation's results ``out [S, N_OUT]`` and the flight software's ``params``.
#: The physics shards (:mod:`tipcue.attitude.shards`): shard ``j`` holds satellites
#: ``shard_first[j] .. shard_first[j + 1] - 1`` in the MuJoCo model at address ``shard_m[j]`` and data
#: ``shard_d[j]``, whose ``qpos`` / ``qvel`` / ``ctrl`` arrays lie at the addresses ``shard_qpos[j]``,
#: ``shard_qvel[j]``, ``shard_ctrl[j]``; thread group ``g`` steps shards ``groups[g] .. groups[g + 1] - 1``.
#: With one shard, ``qpos`` / ``qvel`` / ``ctrl`` are that shard's own arrays and ``m_addr`` / ``d_addr``
#: its model and data; with several, they are the constellation's arrays, copied into each shard's data
#: before its physics steps and back after.
AttitudeLoop = collections.namedtuple(
    "AttitudeLoop",
    "fn_addr m_addr d_addr n_sub qpos qvel ctrl t0 tc theta0 eph eph_h modes target_ecef hold_sigma_RN z z_new out "
    "params shard_m shard_d shard_first shard_qpos shard_qvel shard_ctrl groups",
)


# ----------------------------------------------------------------------------- evaluation
@_jit
def unit_quat_dcm_NB(qw, qx, qy, qz):
    """The normalised scalar-first quaternion and MuJoCo's rotation matrix ``R(q) = [NB]`` (body to
    world components), row by row: ``(qw, qx, qy, qz, r00, r01, r02, r10, ..., r22)``."""
    qn = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    qw /= qn
    qx /= qn
    qy /= qn
    qz /= qn
    return (
        qw, qx, qy, qz,
        1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - qw * qz), 2.0 * (qx * qz + qw * qy),
        2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - qw * qx),
        2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy),
    )  # fmt: skip


@_jit
def dcm_NB_of_quats(q, out):
    """``out [N, 3, 3]`` = [NB] of the quaternions ``q [N, 4]`` (:func:`unit_quat_dcm_NB`)."""
    for i in range(q.shape[0]):
        r = unit_quat_dcm_NB(q[i, 0], q[i, 1], q[i, 2], q[i, 3])
        for a in range(3):
            for b in range(3):
                out[i, a, b] = r[4 + 3 * a + b]


@_jit
def body_frames(qpos, qvel, sats, dcm_out, omega_out):
    """[NB] (:func:`unit_quat_dcm_NB` of the quaternion) and body rate of satellites ``sats`` from
    MuJoCo's ``qpos`` (7 per satellite: q_BN first, then the wheel angles) and ``qvel`` (6:
    omega_BN_B first)."""
    for i in range(sats.size):
        s = sats[i]
        r = unit_quat_dcm_NB(qpos[7 * s], qpos[7 * s + 1], qpos[7 * s + 2], qpos[7 * s + 3])
        for a in range(3):
            omega_out[i, a] = qvel[6 * s + a]
            for b in range(3):
                dcm_out[i, a, b] = r[4 + 3 * a + b]


@_jit
def _reference_sat(eph, eph_h, instant, s, mode, target_ecef, rv, ref):
    """Nadir or target reference of satellite ``s`` into ``ref[0:9]`` (ECI direction, its angular
    velocity and that rate's derivative; see :mod:`tipcue.attitude.pointing`), given the instant
    ``(kg, w, c, sn)``: the Hermite weights there and ``c, sn = cos(-theta), sin(-theta)`` of the
    Earth rotation angle."""
    kg, w, c, sn = instant
    hermite_state(eph, eph_h, kg, w, s, rv)
    x = rv[0]
    y = rv[1]
    zz = rv[2]
    ax, ay, az = gravity(x, y, zz, True)
    if mode == MODE_NADIR:
        p0, p1, p2 = -x, -y, -zz
        pd0, pd1, pd2 = -rv[3], -rv[4], -rv[5]
        pdd0, pdd1, pdd2 = -ax, -ay, -az
    else:
        g0 = target_ecef[s, 0]
        g1 = target_ecef[s, 1]
        t0 = c * g0 + sn * g1
        t1 = -sn * g0 + c * g1
        t2 = target_ecef[s, 2]
        p0, p1, p2 = t0 - x, t1 - y, t2 - zz
        pd0, pd1, pd2 = -_OMEGA_E * t1 - rv[3], _OMEGA_E * t0 - rv[4], 0.0 - rv[5]
        pdd0, pdd1, pdd2 = -_OMEGA_E2 * t0 - ax, -_OMEGA_E2 * t1 - ay, 0.0 - az
    q2 = p0 * p0 + p1 * p1 + p2 * p2
    qn = math.sqrt(q2)
    c0 = p1 * pd2 - p2 * pd1
    c1 = p2 * pd0 - p0 * pd2
    c2 = p0 * pd1 - p1 * pd0
    e0 = p1 * pdd2 - p2 * pdd1
    e1 = p2 * pdd0 - p0 * pdd2
    e2 = p0 * pdd1 - p1 * pdd0
    pp = p0 * pd0 + p1 * pd1 + p2 * pd2
    ref[0] = p0 / qn
    ref[1] = p1 / qn
    ref[2] = p2 / qn
    ref[3] = c0 / q2
    ref[4] = c1 / q2
    ref[5] = c2 / q2
    ref[6] = e0 / q2 - 2.0 * pp * c0 / (q2 * q2)
    ref[7] = e1 / q2 - 2.0 * pp * c1 / (q2 * q2)
    ref[8] = e2 / q2 - 2.0 * pp * c2 / (q2 * q2)


@_jit
def references(t, theta, eph, eph_h, modes, target_ecef, refs_out):
    """References ``[S, 9]`` of all satellites at ``t`` (zeros for ``HOLD``); for tests."""
    rv = np.empty(6)
    ref = np.empty(9)
    w = np.empty(12)
    kg = hermite_weights(eph_h, eph.shape[1], t, w)
    c = math.cos(-theta)
    sn = math.sin(-theta)
    for s in range(modes.shape[0]):
        if modes[s] == MODE_HOLD:
            for j in range(9):
                refs_out[s, j] = 0.0
        else:
            _reference_sat(eph, eph_h, (kg, w, c, sn), s, modes[s], target_ecef, rv, ref)
            for j in range(9):
                refs_out[s, j] = ref[j]


@_jit
def evaluate(att, t, theta):
    """One evaluation of every satellite's flight software at time ``t`` (Earth rotation angle
    ``theta``), ``att`` the :data:`AttitudeLoop` record; returns ``STATUS_OK`` or ``s + 1`` if
    satellite ``s``'s state is non-finite or its body rate exceeds ``params[P_DIVERGE_RATE]``."""
    return evaluate_range(att, t, theta, 0, att.modes.shape[0])


@_jit
def evaluate_range(att, t, theta, s_begin, s_end):
    """:func:`evaluate` of satellites ``s_begin .. s_end - 1`` only (each satellite's evaluation reads
    and writes its own rows: ranges can run on separate threads)."""
    qpos, qvel, ctrl, eph, eph_h = att.qpos, att.qvel, att.ctrl, att.eph, att.eph_h
    modes, target_ecef, hold_sigma_RN, z, z_new, out, params = (att.modes, att.target_ecef, att.hold_sigma_RN, att.z,
                                                                att.z_new, att.out, att.params)  # fmt: skip
    K1 = params[P_K1]
    K3 = params[P_K3]
    scale = math.pi / (2.0 * params[P_OMEGA_MAX])
    P = params[P_P]
    Ki = params[P_KI]
    lim = params[P_INT_LIMIT]
    ff = params[P_FEEDFORWARD] > 0.5
    dt = params[P_DT]
    js = params[P_JS]
    u_max = params[P_U_MAX]
    w_max = params[P_OMEGA_W_MAX]
    tol = params[P_SETTLE_TOL]
    rate_tol = params[P_SETTLE_RATE_TOL]
    rate_bad = params[P_DIVERGE_RATE]
    inertia = np.empty(3)
    rv = np.empty(6)
    ref = np.empty(9)
    hw = np.empty(12)
    kg = 0
    c_theta = 1.0
    s_theta = 0.0
    for s in range(s_begin, s_end):
        if modes[s] != MODE_HOLD:  # the instant's interpolation weights and Earth angle, once
            kg = hermite_weights(eph_h, eph.shape[1], t, hw)
            c_theta = math.cos(-theta)
            s_theta = math.sin(-theta)
            break
    sig = np.empty(3)
    omega = np.empty(3)
    wheel = np.empty(3)
    wrn = np.empty(3)
    dwrn = np.empty(3)
    wast = np.empty(3)
    wastp = np.empty(3)
    arg = np.empty(3)
    lr = np.empty(3)
    h = np.empty(3)
    v = np.empty(3)
    wbn = np.empty(3)
    inertia[0] = params[P_IX]
    inertia[1] = params[P_IY]
    inertia[2] = params[P_IZ]
    for s in range(s_begin, s_end):
        qw = qpos[7 * s]
        qx = qpos[7 * s + 1]
        qy = qpos[7 * s + 2]
        qz = qpos[7 * s + 3]
        finite = math.isfinite(qw) and math.isfinite(qx) and math.isfinite(qy) and math.isfinite(qz)
        for i in range(3):
            omega[i] = qvel[6 * s + i]
            wheel[i] = qvel[6 * s + 3 + i]
            finite = finite and math.isfinite(omega[i]) and math.isfinite(wheel[i])
        if not finite:
            return s + 1
        for i in range(3):
            if abs(omega[i]) > rate_bad:
                return s + 1
        qw, qx, qy, qz, r00, r01, r02, r10, r11, r12, r20, r21, r22 = unit_quat_dcm_NB(qw, qx, qy, qz)
        if modes[s] == MODE_HOLD:
            s0 = hold_sigma_RN[s, 0]
            s1 = hold_sigma_RN[s, 1]
            s2_ = hold_sigma_RN[s, 2]
            ss = s0 * s0 + s1 * s1 + s2_ * s2_
            r0 = (1.0 - ss) / (1.0 + ss)
            v0 = 2.0 * s0 / (1.0 + ss)
            v1 = 2.0 * s1 / (1.0 + ss)
            v2 = 2.0 * s2_ / (1.0 + ss)
            # q_BR = conj(q_RN) (x) q_BN
            e0 = r0 * qw + (v0 * qx + v1 * qy + v2 * qz)
            e1 = r0 * qx - qw * v0 - (v1 * qz - v2 * qy)
            e2 = r0 * qy - qw * v1 - (v2 * qx - v0 * qz)
            e3 = r0 * qz - qw * v2 - (v0 * qy - v1 * qx)
            if e0 < 0.0:
                e0 = -e0
                e1 = -e1
                e2 = -e2
                e3 = -e3
            sig[0] = e1 / (1.0 + e0)
            sig[1] = e2 / (1.0 + e0)
            sig[2] = e3 / (1.0 + e0)
            for i in range(3):
                wrn[i] = 0.0
                dwrn[i] = 0.0
        else:
            _reference_sat(eph, eph_h, (kg, hw, c_theta, s_theta), s, modes[s], target_ecef, rv, ref)
            # direction, rate and rate derivative in B: x_B = R^T x_N
            for j in range(3):
                a0 = ref[3 * j]
                a1 = ref[3 * j + 1]
                a2 = ref[3 * j + 2]
                b0 = r00 * a0 + r10 * a1 + r20 * a2
                b1 = r01 * a0 + r11 * a1 + r21 * a2
                b2 = r02 * a0 + r12 * a1 + r22 * a2
                if j == 0:
                    dbx = b0
                    dby = b1
                    dbz = b2
                elif j == 1:
                    wrn[0] = b0
                    wrn[1] = b1
                    wrn[2] = b2
                else:
                    dwrn[0] = b0
                    dwrn[1] = b1
                    dwrn[2] = b2
            # boresight b = +z: b x d = (-d_y, d_x, 0)
            cx = -dby
            cy = dbx
            s2c = cx * cx + cy * cy
            if dbz >= 0.0:
                one_plus = 1.0 + dbz
            else:
                one_plus = s2c / (1.0 - dbz)
            if s2c < 1e-24 and dbz < 0.0:
                sig[0] = 0.0  # -(b x x_B) = -(0, 1, 0)
                sig[1] = -1.0
                sig[2] = 0.0
            else:
                den = one_plus + math.sqrt(2.0 * one_plus)
                sig[0] = -cx / den
                sig[1] = -cy / den
                sig[2] = 0.0
        # MRP steering
        for i in range(3):
            si = sig[i]
            arg[i] = scale * (K1 * si + K3 * si * si * si)
            wast[i] = -math.atan(arg[i]) / scale
        if ff:
            ss = sig[0] * sig[0] + sig[1] * sig[1] + sig[2] * sig[2]
            sw = sig[0] * wast[0] + sig[1] * wast[1] + sig[2] * wast[2]
            c0 = sig[1] * wast[2] - sig[2] * wast[1]
            c1 = sig[2] * wast[0] - sig[0] * wast[2]
            c2 = sig[0] * wast[1] - sig[1] * wast[0]
            sd0 = 0.25 * ((1.0 - ss) * wast[0] + 2.0 * c0 + 2.0 * sig[0] * sw)
            sd1 = 0.25 * ((1.0 - ss) * wast[1] + 2.0 * c1 + 2.0 * sig[1] * sw)
            sd2 = 0.25 * ((1.0 - ss) * wast[2] + 2.0 * c2 + 2.0 * sig[2] * sw)
            wastp[0] = -(K1 + 3.0 * K3 * sig[0] * sig[0]) / (1.0 + arg[0] * arg[0]) * sd0
            wastp[1] = -(K1 + 3.0 * K3 * sig[1] * sig[1]) / (1.0 + arg[1] * arg[1]) * sd1
            wastp[2] = -(K1 + 3.0 * K3 * sig[2] * sig[2]) / (1.0 + arg[2] * arg[2]) * sd2
        else:
            for i in range(3):
                wastp[i] = 0.0
        # full nonlinear rate servo
        for i in range(3):
            wbn[i] = wast[i] + wrn[i]
            dw = omega[i] - wbn[i]
            if Ki > 0.0:
                zi = z[s, i] + dt * dw
                if zi > lim:
                    zi = lim
                elif zi < -lim:
                    zi = -lim
            else:
                zi = 0.0
            z_new[s, i] = zi
            lr[i] = P * dw + Ki * zi
            h[i] = inertia[i] * omega[i] + js * (omega[i] + wheel[i])
        lr[0] -= wbn[1] * h[2] - wbn[2] * h[1]
        lr[1] -= wbn[2] * h[0] - wbn[0] * h[2]
        lr[2] -= wbn[0] * h[1] - wbn[1] * h[0]
        v[0] = wastp[0] + dwrn[0] - (omega[1] * wrn[2] - omega[2] * wrn[1])
        v[1] = wastp[1] + dwrn[1] - (omega[2] * wrn[0] - omega[0] * wrn[2])
        v[2] = wastp[2] + dwrn[2] - (omega[0] * wrn[1] - omega[1] * wrn[0])
        err2 = 0.0
        rate2 = 0.0
        for i in range(3):
            lr[i] -= inertia[i] * v[i]
            # wheel limits: torque, then the predictive speed limit
            u = min(max(lr[i], -u_max), u_max)
            hi = min(max(js / dt * (w_max - wheel[i]), -u_max), u_max)
            lo = min(max(js / dt * (-w_max - wheel[i]), -u_max), u_max)
            u = min(max(u, lo), hi)
            ctrl[3 * s + i] = u
            out[s, O_U + i] = u
            out[s, O_LR + i] = lr[i]
            out[s, O_SIGMA_BR + i] = sig[i]
            out[s, O_OMEGA_BR + i] = omega[i] - wrn[i]
            out[s, O_OMEGA_RN_B + i] = wrn[i]
            err2 += sig[i] * sig[i]
            rate2 += (omega[i] - wrn[i]) * (omega[i] - wrn[i])
        err = math.sqrt(err2)
        out[s, O_ERR_NORM] = err
        out[s, O_BORESIGHT_N] = r02
        out[s, O_BORESIGHT_N + 1] = r12
        out[s, O_BORESIGHT_N + 2] = r22
        out[s, O_SETTLED] = 1.0 if (err <= tol and math.sqrt(rate2) <= rate_tol) else 0.0
    return STATUS_OK


@_jit
def record(rec, k, qpos, qvel, out):
    """Write one recorded row ``rec[k]`` (see the ``R_*`` columns)."""
    n_s = out.shape[0]
    for s in range(n_s):
        qw = qpos[7 * s]
        qx = qpos[7 * s + 1]
        qy = qpos[7 * s + 2]
        qz = qpos[7 * s + 3]
        qn = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        if qw < 0.0:
            qn = -qn
        qw /= qn
        rec[k, s, R_SIGMA_BN] = qx / qn / (1.0 + qw)
        rec[k, s, R_SIGMA_BN + 1] = qy / qn / (1.0 + qw)
        rec[k, s, R_SIGMA_BN + 2] = qz / qn / (1.0 + qw)
        for i in range(3):
            rec[k, s, R_OMEGA_BN + i] = qvel[6 * s + i]
            rec[k, s, R_WHEEL + i] = qvel[6 * s + 3 + i]
            rec[k, s, R_BORESIGHT_N + i] = out[s, O_BORESIGHT_N + i]
            rec[k, s, R_U + i] = out[s, O_U + i]
            rec[k, s, R_SIGMA_BR + i] = out[s, O_SIGMA_BR + i]
            rec[k, s, R_OMEGA_BR + i] = out[s, O_OMEGA_BR + i]
        rec[k, s, R_ERR_NORM] = out[s, O_ERR_NORM]


#: The ``stop_from`` of a satellite whose settledness never stops a run.
NEVER_STEP = np.iinfo(np.int64).max


@_jit
def stop_met(out, stop_from, stop_mode, k):
    """Whether the satellites watched at instant ``k`` of the call (``k >= stop_from[s]``; those never
    watched have ``stop_from[s] = NEVER_STEP``) are settled: ``stop_mode`` 1 = any of them, 2 = all
    the satellites ever watched (0: never stop)."""
    if stop_mode == 0:
        return False
    count = 0
    n_settled = 0
    for s in range(out.shape[0]):
        if stop_from[s] == NEVER_STEP:
            continue
        count += 1
        if k >= stop_from[s] and out[s, O_SETTLED] > 0.5:
            n_settled += 1
            if stop_mode == 1:
                return True
    if count == 0 or stop_mode == 1:
        return False
    return n_settled == count


# ----------------------------------------------------------------------------- the stepping loop
if numba.config.DISABLE_JIT:  # the same source as Python: the C call through ctypes
    _C_STEP = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)
    _C_STEP_BY_ADDRESS: dict = {}

    def _call_mj_step(fn_addr, m_addr, d_addr):
        """Call the C function at address ``fn_addr`` as ``void f(void*, void*)`` (MuJoCo's mj_step)."""
        fn = _C_STEP_BY_ADDRESS.get(fn_addr)
        if fn is None:
            fn = _C_STEP_BY_ADDRESS[fn_addr] = _C_STEP(fn_addr)
        fn(m_addr, d_addr)

else:

    @intrinsic
    def _call_mj_step(typingctx, fn_addr, m_addr, d_addr):
        """Call the C function at address ``fn_addr`` as ``void f(void*, void*)`` (MuJoCo's mj_step)."""
        sig = types.void(types.intp, types.intp, types.intp)

        def codegen(context, builder, signature, args):
            voidptr = ir.IntType(8).as_pointer()
            fnty = ir.FunctionType(ir.VoidType(), [voidptr, voidptr])
            fptr = builder.inttoptr(args[0], fnty.as_pointer())
            builder.call(fptr, [builder.inttoptr(args[1], voidptr), builder.inttoptr(args[2], voidptr)])
            return context.get_dummy_value()

        return sig, codegen

@_jit
def step_n(fn_addr, m_addr, d_addr, n):
    """``n`` physics steps through the C function at ``fn_addr`` (for the self-check)."""
    for _ in range(n):
        _call_mj_step(fn_addr, m_addr, d_addr)


if numba.config.DISABLE_JIT:

    def _f64_view(address, n):
        """The ``n`` doubles at memory ``address`` (a MuJoCo data array) as an array view."""
        return np.ctypeslib.as_array(ctypes.cast(int(address), ctypes.POINTER(ctypes.c_double)), (n,))

else:

    @intrinsic
    def _f64_pointer(typingctx, address):
        """``address`` (an integer) as a ``double*``."""
        sig = types.CPointer(types.float64)(types.intp)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(signature.return_type))

        return sig, codegen

    @_jit
    def _f64_view(address, n):
        """The ``n`` doubles at memory ``address`` (a MuJoCo data array) as an array view."""
        return numba.carray(_f64_pointer(address), (n,))


@_jit
def _step_shard(att, j):
    """Shard ``j``'s physics over one control period: its satellites' ``qpos`` / ``qvel`` / ``ctrl``
    copied into its MuJoCo data, ``n_sub`` steps of ``mj_step``, ``qpos`` / ``qvel`` copied back."""
    s0, s1 = att.shard_first[j], att.shard_first[j + 1]
    qpos = _f64_view(att.shard_qpos[j], 7 * (s1 - s0))
    qvel = _f64_view(att.shard_qvel[j], 6 * (s1 - s0))
    ctrl = _f64_view(att.shard_ctrl[j], 3 * (s1 - s0))
    for i in range(7 * (s1 - s0)):
        qpos[i] = att.qpos[7 * s0 + i]
    for i in range(6 * (s1 - s0)):
        qvel[i] = att.qvel[6 * s0 + i]
    for i in range(3 * (s1 - s0)):
        ctrl[i] = att.ctrl[3 * s0 + i]
    for _ in range(att.n_sub):
        _call_mj_step(att.fn_addr, att.shard_m[j], att.shard_d[j])
    for i in range(7 * (s1 - s0)):
        att.qpos[7 * s0 + i] = qpos[i]
    for i in range(6 * (s1 - s0)):
        att.qvel[6 * s0 + i] = qvel[i]


@_jit
def _commit_integral(att, s0, s1):
    """The rate servo's integral of satellites ``s0 .. s1 - 1`` takes the evaluation's new value
    (``z = z_new``), as the physics steps on."""
    for s in range(s0, s1):
        for i in range(3):
            att.z[s, i] = att.z_new[s, i]


@_jit
def _step_group(att, g, t, theta):
    """Thread group ``g``'s part of a control step: for each of its shards, commit the rate servo's
    integral, step the physics (:func:`_step_shard`) and evaluate the flight software at the next
    instant ``t`` (Earth angle ``theta``); returns the first non-zero evaluation status, or 0."""
    status = STATUS_OK
    for j in range(att.groups[g], att.groups[g + 1]):
        _commit_integral(att, att.shard_first[j], att.shard_first[j + 1])
        _step_shard(att, j)
        st = evaluate_range(att, t, theta, att.shard_first[j], att.shard_first[j + 1])
        if status == STATUS_OK:
            status = st
    return status


@numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy", parallel=True)
def _step_groups_in_parallel(att, t, theta, status):
    """:func:`_step_group` of every thread group, the groups on numba's threads; ``status[g]``."""
    for g in numba.prange(status.shape[0]):
        status[g] = _step_group(att, g, t, theta)


@_jit
def step_and_evaluate(att, t, theta, status):
    """One control step of the physics from the instant before ``t``, then the flight software at
    ``t`` (Earth angle ``theta``); returns the evaluation status. One shard: the integral committed,
    ``n_sub`` ``mj_step`` calls on its data, :func:`evaluate`. Several: :func:`_step_group` per thread
    group (``status``: one slot per group), on threads when there are several groups. Every
    satellite's arithmetic is the same either way."""
    n_groups = att.groups.shape[0] - 1
    if att.shard_first.shape[0] == 2:
        _commit_integral(att, 0, att.z.shape[0])
        for _ in range(att.n_sub):
            _call_mj_step(att.fn_addr, att.m_addr, att.d_addr)
        return evaluate(att, t, theta)
    if n_groups == 1:
        return _step_group(att, 0, t, theta)
    _step_groups_in_parallel(att, t, theta, status)
    first = STATUS_OK
    for g in range(n_groups):  # the lowest diverged satellite: groups hold increasing satellites
        if first == STATUS_OK:
            first = status[g]
    return first


@_jit
def advance_loop(att, k_start, n_steps, stop_from, stop_mode, rec):
    """Up to ``n_steps`` control steps from step ``k_start`` of the :data:`AttitudeLoop` record
    ``att``; returns ``(steps_run, status)``.

    Each step: evaluate at ``t_k = t0 + k tc``; record into ``rec`` (rows ``[n_steps + 1, S,
    N_REC]``, or none); stop if ``k == n_steps`` or the stop condition holds at ``t_k``
    (:func:`stop_met`: satellite s is watched from ``k >= stop_from[s]`` on); else commit the
    integral and run ``n_sub`` physics steps with ``ctrl`` held (:func:`step_and_evaluate`, which
    evaluates the next instant with the physics, shard by shard).
    """
    group_status = np.zeros(att.groups.shape[0] - 1, dtype=np.int64)
    t = att.t0 + k_start * att.tc
    status = evaluate(att, t, att.theta0 + _OMEGA_E * t)
    steps = 0
    for k in range(n_steps + 1):
        if status != 0:
            return steps, status
        if rec.shape[0] > 0:
            record(rec, k, att.qpos, att.qvel, att.out)
        if k == n_steps:
            break
        if stop_met(att.out, stop_from, stop_mode, k):
            break
        t = att.t0 + (k_start + k + 1) * att.tc
        status = step_and_evaluate(att, t, att.theta0 + _OMEGA_E * t, group_status)
        steps += 1
    return steps, 0


# ----------------------------------------------------------------------------- MuJoCo's C mj_step
_LIBMUJOCO = None  # keeps the library handle alive
_MJ_STEP_ADDRESS = None
_MJ_STEP_CHECKED = False


def _find_libmujoco():
    pkg = os.path.dirname(mujoco.__file__)
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        found = sorted(glob.glob(os.path.join(pkg, pattern)))
        if found:
            return found[0]
    return None


def libmujoco_description() -> str:
    """Where :func:`mj_step_address` looks for MuJoCo's library (for error messages)."""
    path = _find_libmujoco()
    pkg = os.path.dirname(mujoco.__file__)
    return f"found {path}" if path is not None else f"no libmujoco.so*, libmujoco*.dylib or mujoco.dll in {pkg}"


def mj_step_address():
    """Address of MuJoCo's C ``mj_step(const mjModel*, mjData*)``, or ``None`` if unavailable.

    Taken from the ``mujoco`` package's own shared library (the one its bindings use) and checked
    once per process: a model stepped through it from compiled code must match
    ``mujoco.mj_step`` bit for bit.
    """
    global _LIBMUJOCO, _MJ_STEP_ADDRESS, _MJ_STEP_CHECKED
    if _MJ_STEP_CHECKED:
        return _MJ_STEP_ADDRESS
    _MJ_STEP_CHECKED = True
    path = _find_libmujoco()
    if path is None:
        return None
    try:
        lib = ctypes.CDLL(path)
        address = ctypes.cast(lib.mj_step, ctypes.c_void_p).value
        xml = (
            '<mujoco><option timestep="0.5" integrator="RK4"/><worldbody><body><joint type="ball"/>'
            '<inertial pos="0 0 0" mass="1" diaginertia="1 2 3"/></body></worldbody></mujoco>'
        )
        m = mujoco.MjModel.from_xml_string(xml)
        d1, d2 = mujoco.MjData(m), mujoco.MjData(m)
        d1.qvel[:] = d2.qvel[:] = [0.3, -0.2, 0.1]
        step_n(address, m._address, d1._address, 3)
        mujoco.mj_step(m, d2, nstep=3)
        if np.array_equal(d1.qpos, d2.qpos) and np.array_equal(d1.qvel, d2.qvel) and d1.time == d2.time:
            _LIBMUJOCO, _MJ_STEP_ADDRESS = lib, int(address)
    except (OSError, AttributeError):  # pragma: no cover - platform without the library
        _MJ_STEP_ADDRESS = None
    return _MJ_STEP_ADDRESS
