"""Flight-software attitude control laws: their gains and their definition.

The laws are implemented once, compiled, in :mod:`tipcue.attitude._kernels` (``evaluate``); the tests
hold it against plain-Python references written from the publications below.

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

from tipcue.checks import check_real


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


def rate_loop_gain(P: float, control_period_s: float, inertia_min_kg_m2: float) -> float:
    """``P Tc / I_min``: the discrete rate loop ``d_omega_{k+1} = (1 - P Tc / I) d_omega_k`` is
    unstable at 2 and above (and rings, with alternating sign, above 1)."""
    return P * control_period_s / inertia_min_kg_m2
