"""Flight-software attitude control laws, vectorized over satellites (numpy reference versions).

The laws are Basilisk's ``mrpSteering`` (outer loop) and ``rateServoFullNonlinear`` (inner loop),
from Schaub & Piggott, "Speed-constrained three-axes attitude control using kinematic steering",
Acta Astronautica 147 (2018), with the paper's gains (:class:`ControllerGains`), followed by ``rwMotorTorque``'s mapping
onto three reaction wheels on the body axes and the wheels' torque and speed limits.

Outer loop (kinematic steering), per body axis i, from the attitude error ``sigma_BR``::

    omega_B*R_i  = -(2 w_max / pi) atan( pi / (2 w_max) (K1 sigma_i + K3 sigma_i^3) )
    omega'_B*R_i = -(K1 + 3 K3 sigma_i^2) / (1 + (pi / (2 w_max) (K1 sigma_i + K3 sigma_i^3))^2)
                   * (1/4 [B(sigma)] omega_B*R)_i                    (feed-forward, body-frame rate)

Inner loop (full nonlinear rate servo), with ``omega_B*N = omega_B*R + omega_RN``,
``d_omega = omega_BN - omega_B*N``, the integral ``z += dt d_omega`` (each component clipped to
``+-integral_limit``; ``Ki = 0`` turns it off) and ``H = [I] omega_BN + [Gs] h_s`` with
``h_s = Js (g_s . omega_BN + Omega)``::

    L_r = P d_omega + Ki z - omega_B*N x H - [I] (omega'_B*R + domega_RN - omega_BN x omega_RN)

``L_r`` is Basilisk's "required torque" (the control torque on the bus is ``-L_r``). Three
orthogonal wheels on the body axes (``[Gs] = I``) make ``rwMotorTorque``'s minimum-norm map the
identity: the motor torques are ``u_s = L_r`` (a positive motor torque spins the wheel up and the
bus the other way).

Limits applied by the flight software to ``u_s``, per wheel: the torque limit ``|u_s| <= u_max``,
then the speed limit: the torque is restricted so that the wheel speed relative to the bus,
predicted one control period ahead as ``Omega + u_s dt / Js``, stays in ``[-Omega_max, Omega_max]``
(the prediction ignores the bus's own acceleration, which is ~1e-3 of the wheel's).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from tipcue.checks import check_real

from .mrp import cross


def _positive(name: str, value, allow_zero: bool = False) -> float:
    return check_real(value, name, 0.0, low_open=not allow_zero)


#: BSK-RL's derivation of the rate servo's integral limit from its gain
#: (``sim/fsw.py``, ``setup_mrp_steering_rwa``: ``integralLimit = 2 / Ki * 0.1``) [rad].
def bsk_rl_integral_limit(Ki: float) -> float:
    return 2.0 / Ki * 0.1


@dataclasses.dataclass(frozen=True)
class ControllerGains:
    """MRP steering + full nonlinear rate servo gains; defaults: the paper's (reference [11]'s).

    The paper's reference [11] (and BSK-RL's multi-agent example by the same author) sets
    ``omega_max = 0.087`` rad/s and ``servo_P = 150 / 5 = 30``; K1, K3 and Ki are BSK-RL 1.3.8's
    defaults. BSK-RL's own defaults (``omega_max`` 3 deg/s, ``P`` 150) are the
    ``"bsk-rl-defaults"`` profile (:func:`tipcue.attitude.attitude_config`).

    Attributes
    ----------
    K1 : float
        Linear steering gain [rad/s per MRP], > 0.
    K3 : float
        Cubic steering gain [rad/s per MRP^3], >= 0.
    omega_max_rad_s : float
        Steering rate limit per body axis [rad/s], > 0 (paper: 0.087, about 5 deg/s).
    P : float
        Rate-servo proportional gain [N m s], > 0 (paper: 30).
    Ki : float
        Rate-servo integral gain [N m], >= 0 (0 turns the integral off, as Basilisk's Ki <= 0).
    integral_limit : float or None
        Per-axis limit of the integrated rate error ``z`` [rad], > 0; ``None`` (default): BSK-RL's
        ``2 / Ki * 0.1`` (0.04 at Ki = 5; unused when Ki = 0).
    feedforward : bool
        Use the outer loop's feed-forward ``omega'_B*R`` (BSK-RL: ``ignoreOuterLoopFeedforward =
        False``).
    """

    K1: float = 0.25
    K3: float = 3.0
    omega_max_rad_s: float = 0.087
    P: float = 30.0
    Ki: float = 5.0
    integral_limit: float | None = None
    feedforward: bool = True

    def __post_init__(self):
        _positive("ControllerGains.K1", self.K1)
        _positive("ControllerGains.K3", self.K3, allow_zero=True)
        _positive("ControllerGains.omega_max_rad_s", self.omega_max_rad_s)
        _positive("ControllerGains.P", self.P)
        _positive("ControllerGains.Ki", self.Ki, allow_zero=True)
        if self.integral_limit is None:
            derived = bsk_rl_integral_limit(self.Ki) if self.Ki > 0.0 else 1.0
            object.__setattr__(self, "integral_limit", float(derived))
        _positive("ControllerGains.integral_limit", self.integral_limit)
        if not isinstance(self.feedforward, bool):
            raise ValueError(f"ControllerGains.feedforward must be a bool, got {self.feedforward!r}")


def mrp_steering(sigma_BR, gains: ControllerGains):
    """Commanded rate ``omega_B*R`` [rad/s] and its body-frame derivative, arrays ``[..., 3]``."""
    sigma = np.asarray(sigma_BR, dtype=float)
    scale = math.pi / (2.0 * gains.omega_max_rad_s)
    arg = scale * (gains.K1 * sigma + gains.K3 * sigma**3)
    omega_ast = -np.arctan(arg) / scale
    if not gains.feedforward:
        return omega_ast, np.zeros_like(omega_ast)
    s2 = np.sum(sigma * sigma, axis=-1, keepdims=True)
    b_omega = (1.0 - s2) * omega_ast + 2.0 * cross(sigma, omega_ast)
    b_omega += 2.0 * sigma * np.sum(sigma * omega_ast, axis=-1, keepdims=True)
    sigma_dot = 0.25 * b_omega
    omega_ast_p = -(gains.K1 + 3.0 * gains.K3 * sigma**2) / (1.0 + arg**2) * sigma_dot
    return omega_ast, omega_ast_p


def rate_servo(
    omega_BN_B,
    omega_BastR_B,
    omegap_BastR_B,
    omega_RN_B,
    domega_RN_B,
    wheel_speed_rad_s,
    z,
    dt_s: float,
    inertia_B_kg_m2,
    wheel_spin_inertia_kg_m2: float,
    gains: ControllerGains,
):
    """Basilisk's ``rateServoFullNonlinear``: required torque ``L_r`` [N m] and the new integral.

    Parameters are arrays ``[..., 3]`` in body components (``domega_RN_B`` is the inertial
    derivative of ``omega_RN`` expressed in B); ``inertia_B_kg_m2`` is the diagonal of the flight
    software's inertia; ``z`` is the integrated rate error before this update.

    Returns ``(L_r, z_new)``; the wheel motor torques before limits are ``u_s = L_r``.
    """
    omega = np.asarray(omega_BN_B, dtype=float)
    inertia = np.asarray(inertia_B_kg_m2, dtype=float)
    omega_ast_n = np.asarray(omega_BastR_B) + np.asarray(omega_RN_B)
    d_omega = omega - omega_ast_n
    if gains.Ki > 0.0:
        z_new = np.asarray(z, dtype=float) + dt_s * d_omega
        z_new = np.clip(z_new, -gains.integral_limit, gains.integral_limit)
    else:
        z_new = np.zeros_like(d_omega)
    lr = gains.P * d_omega + gains.Ki * z_new
    h_total = inertia * omega + wheel_spin_inertia_kg_m2 * (omega + np.asarray(wheel_speed_rad_s))
    lr = lr - cross(omega_ast_n, h_total)
    lr = lr - inertia * (np.asarray(omegap_BastR_B) + np.asarray(domega_RN_B) - cross(omega, omega_RN_B))
    return lr, z_new


def wheel_motor_torque(
    lr_B,
    wheel_speed_rad_s,
    dt_s: float,
    wheel_spin_inertia_kg_m2: float,
    max_torque_N_m: float,
    max_speed_rad_s: float,
):
    """Motor torques ``u_s`` [N m] from ``L_r``: torque limit, then the predictive speed limit."""
    u = np.clip(np.asarray(lr_B, dtype=float), -max_torque_N_m, max_torque_N_m)
    omega_w = np.asarray(wheel_speed_rad_s, dtype=float)
    k = wheel_spin_inertia_kg_m2 / dt_s
    hi = np.clip(k * (max_speed_rad_s - omega_w), -max_torque_N_m, max_torque_N_m)
    lo = np.clip(k * (-max_speed_rad_s - omega_w), -max_torque_N_m, max_torque_N_m)
    return np.minimum(np.maximum(u, lo), hi)


def rate_loop_gain(P: float, control_period_s: float, inertia_min_kg_m2: float) -> float:
    """``P Tc / I_min``: the discrete rate loop ``d_omega_{k+1} = (1 - P Tc / I) d_omega_k`` is
    unstable at 2 and above (and rings, with alternating sign, above 1)."""
    return P * control_period_s / inertia_min_kg_m2
