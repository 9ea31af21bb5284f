"""The attitude simulation's settings: :class:`AttitudeConfig` (validated at construction) and the
flight software's parameters as the compiled kernel reads them (:class:`FlightSoftwareParameters`)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from tipcue.checks import check_int, check_real

from . import _kernels as K
from .control import ControllerGains, rate_loop_gain
from .shards import MAX_PHYSICS_THREADS

RPM_TO_RAD_S = 2.0 * math.pi / 60.0

#: How the compiled flight software is stepped: one way, the compiled loop calling MuJoCo's C
#: ``mj_step`` (``"auto"`` and ``"numba"`` both name it; the earlier ``"numba-pyloop"`` and
#: ``"numpy"`` back-ends were removed).
BACKENDS = ("auto", "numba")
_REMOVED_BACKENDS = {
    "numpy": " (the numpy back-end was removed: the compiled flight software is the one implementation)",
    "numba-pyloop": " (the Python stepping loop was removed: the compiled loop is the one implementation; "
                    "to debug it as Python, run with NUMBA_DISABLE_JIT=1)",
}


@dataclasses.dataclass(frozen=True)
class AttitudeConfig:
    """Flight software and integration settings (validated at construction).

    The defaults are the paper's profile (``attitude_config("paper")``); ``attitude_config(
    "bsk-rl-defaults")`` gives BSK-RL 1.3.8's own satellite defaults.

    Attributes
    ----------
    control_period_s : float
        Flight-software period Tc [s], in (0, 10]. See bench/attitude_timing_study.py for the choice
        of the default.
    physics_step_s : float
        RK4 step [s]; ``control_period_s`` must be an integer multiple of it.
    gains : ControllerGains
        MRP steering and rate-servo gains.
    settle_tolerance_mrp : float
        ``settled`` needs ``|sigma_BR| <=`` this, in (0, 1] (0.01: 2.29 deg; BSK-RL's
        ``imageAttErrorRequirement``).
    settle_rate_tolerance_rad_s : float
        ``settled`` also needs the rate error norm ``|omega_BN - omega_RN| <=`` this [rad/s], in
        (0, inf]; ``math.inf`` drops the requirement (BSK-RL's ``imageRateErrorRequirement``: the
        paper's reference [11] sets 0.01, BSK-RL's default is none).
    wheel_max_torque_N_m : float
        Wheel motor torque limit [N m], > 0 (BSK-RL's ``u_max``; also the MuJoCo motors'
        ``ctrlrange``; the paper: 0.4, BSK-RL's default 0.2).
    wheel_max_speed_rpm : float
        Wheel speed limit enforced by the flight software [rpm], > 0.
    fsw_inertia_B_kg_m2 : tuple of 3 floats or None
        Diagonal inertia the flight software uses [kg m^2]; ``None``: the bus (hub) inertia of the
        MJCF, wheels excluded, as BSK-RL's ``ISCPntB_B``.
    backend : str
        How the one (compiled) flight software is stepped (:data:`BACKENDS`): ``"auto"`` (default)
        or ``"numba"``, the same: the compiled loop calling MuJoCo's C ``mj_step``.
    shard_satellites : int or None
        The most satellites in one MuJoCo model, in [1, 10000] (:mod:`tipcue.attitude.shards`);
        ``None``: :data:`~tipcue.attitude.shards.DEFAULT_SHARD_SATELLITES` (250). It changes the cost,
        never the result: every layout steps each satellite bit for bit alike.
    physics_threads : int or None
        Threads that step the shards at once, in [1, 64]; ``None``: all of numba's threads
        (``NUMBA_NUM_THREADS``, by default the cores) from
        :data:`~tipcue.attitude.shards.PARALLEL_MIN_SATELLITES` (200) satellites on, else 1.
    """

    control_period_s: float = 1.0
    physics_step_s: float = 1.0
    gains: ControllerGains = dataclasses.field(default_factory=ControllerGains)
    settle_tolerance_mrp: float = 0.01
    settle_rate_tolerance_rad_s: float = 0.01
    wheel_max_torque_N_m: float = 0.4
    wheel_max_speed_rpm: float = 6000.0
    fsw_inertia_B_kg_m2: tuple[float, float, float] | None = None
    backend: str = "auto"
    shard_satellites: int | None = None
    physics_threads: int | None = None

    def __post_init__(self):
        tc = check_real(self.control_period_s, "AttitudeConfig.control_period_s", 0.0, 10.0, low_open=True, unit="s")
        h = check_real(self.physics_step_s, "AttitudeConfig.physics_step_s", 0.0, tc, low_open=True, unit="s")
        ratio = tc / h
        if abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ValueError(
                f"AttitudeConfig.control_period_s ({tc} s) must be an integer multiple of physics_step_s "
                f"({h} s); their ratio is {ratio:.6g}"
            )
        if not isinstance(self.gains, ControllerGains):
            raise ValueError(f"AttitudeConfig.gains must be a ControllerGains, got {type(self.gains).__name__}")
        check_real(self.settle_tolerance_mrp, "AttitudeConfig.settle_tolerance_mrp", 0.0, 1.0, low_open=True)
        rate_tol = self.settle_rate_tolerance_rad_s
        if not (rate_tol == math.inf):
            check_real(rate_tol, "AttitudeConfig.settle_rate_tolerance_rad_s (or math.inf: no rate requirement)",
                       0.0, 10.0, low_open=True, unit="rad/s")
        check_real(self.wheel_max_torque_N_m, "AttitudeConfig.wheel_max_torque_N_m", 0.0, 100.0, low_open=True,
                   unit="N m")
        check_real(self.wheel_max_speed_rpm, "AttitudeConfig.wheel_max_speed_rpm", 0.0, 1e5, low_open=True, unit="rpm")
        if self.fsw_inertia_B_kg_m2 is not None:
            values = tuple(self.fsw_inertia_B_kg_m2)
            if len(values) != 3:
                raise ValueError(f"AttitudeConfig.fsw_inertia_B_kg_m2 must be 3 values or None, got {values!r}")
            for v in values:
                check_real(v, "AttitudeConfig.fsw_inertia_B_kg_m2 entries", 0.0, 1e6, low_open=True, unit="kg m^2")
        if self.shard_satellites is not None:
            check_int(self.shard_satellites, "AttitudeConfig.shard_satellites (satellites per MuJoCo model; None: 250)",
                      1, 10000)
        if self.physics_threads is not None:
            check_int(self.physics_threads, "AttitudeConfig.physics_threads (None: automatic)", 1, MAX_PHYSICS_THREADS)
        if self.backend not in BACKENDS:
            raise ValueError(
                f"AttitudeConfig.backend must be one of {BACKENDS}, got {self.backend!r}"
                + _REMOVED_BACKENDS.get(self.backend, "")
            )

    @property
    def physics_steps_per_control(self) -> int:
        return int(round(self.control_period_s / self.physics_step_s))

    @property
    def wheel_max_speed_rad_s(self) -> float:
        return self.wheel_max_speed_rpm * RPM_TO_RAD_S

    def resolved_backend(self) -> str:
        """``"numba"``: the compiled loop calling MuJoCo's C ``mj_step``; a ``RuntimeError`` naming
        the library where that call cannot be set up on this machine (there is no other loop)."""
        if K.mj_step_address() is None:
            raise RuntimeError(
                "tipcue steps MuJoCo from compiled code through the C mj_step of the mujoco package's own "
                f"shared library ({K.libmujoco_description()}), which was not found or failed its self-check "
                "(stepping a test model through it must match mujoco.mj_step bit for bit); reinstall "
                "mujoco (pip install 'mujoco==4.0.*') so that its libmujoco ships beside its Python module"
            )
        return "numba"

    def check_stability(self, fsw_inertia_B_kg_m2) -> None:
        """Raise ``ValueError`` if the discrete rate loop is unstable: ``P Tc / I_min >= 2``."""
        i_min = float(np.min(fsw_inertia_B_kg_m2))
        gain = rate_loop_gain(self.gains.P, self.control_period_s, i_min)
        if gain >= 2.0:
            raise ValueError(
                f"AttitudeConfig.control_period_s = {self.control_period_s} s with ControllerGains.P = "
                f"{self.gains.P} and I_min = {i_min} kg m^2 gives P*Tc/I_min = {gain:.3g} >= 2: the "
                f"discrete rate loop is unstable; use control_period_s < {2.0 * i_min / self.gains.P:.4g} s"
            )


@dataclasses.dataclass(frozen=True)
class FlightSoftwareParameters:
    """Everything the compiled flight software reads besides the state, by name; :meth:`as_array`
    lays it out as the kernel's parameter vector (the ``P_*`` indices of :mod:`tipcue.attitude._kernels`)."""

    gains: ControllerGains
    control_period_s: float
    fsw_inertia_B_kg_m2: tuple[float, float, float]
    wheel_spin_inertia_kg_m2: float
    wheel_max_torque_N_m: float
    wheel_max_speed_rad_s: float
    settle_tolerance_mrp: float
    settle_rate_tolerance_rad_s: float
    diverged_body_rate_rad_s: float

    @classmethod
    def of(cls, config: AttitudeConfig, fsw_inertia_B_kg_m2, wheel_spin_inertia_kg_m2: float,
           diverged_body_rate_rad_s: float) -> "FlightSoftwareParameters":
        return cls(
            gains=config.gains,
            control_period_s=config.control_period_s,
            fsw_inertia_B_kg_m2=tuple(float(x) for x in fsw_inertia_B_kg_m2),
            wheel_spin_inertia_kg_m2=float(wheel_spin_inertia_kg_m2),
            wheel_max_torque_N_m=config.wheel_max_torque_N_m,
            wheel_max_speed_rad_s=config.wheel_max_speed_rad_s,
            settle_tolerance_mrp=config.settle_tolerance_mrp,
            settle_rate_tolerance_rad_s=config.settle_rate_tolerance_rad_s,
            diverged_body_rate_rad_s=diverged_body_rate_rad_s,
        )

    def as_array(self) -> np.ndarray:
        g = self.gains
        p = np.zeros(K.N_PARAMS)
        p[K.P_K1], p[K.P_K3], p[K.P_OMEGA_MAX] = g.K1, g.K3, g.omega_max_rad_s
        p[K.P_P], p[K.P_KI], p[K.P_INT_LIMIT] = g.P, g.Ki, g.integral_limit
        p[K.P_FEEDFORWARD] = 1.0 if g.feedforward else 0.0
        p[K.P_DT] = self.control_period_s
        p[K.P_IX : K.P_IZ + 1] = self.fsw_inertia_B_kg_m2
        p[K.P_JS] = self.wheel_spin_inertia_kg_m2
        p[K.P_U_MAX] = self.wheel_max_torque_N_m
        p[K.P_OMEGA_W_MAX] = self.wheel_max_speed_rad_s
        p[K.P_SETTLE_TOL] = self.settle_tolerance_mrp
        p[K.P_SETTLE_RATE_TOL] = self.settle_rate_tolerance_rad_s
        p[K.P_DIVERGE_RATE] = self.diverged_body_rate_rad_s
        return p
