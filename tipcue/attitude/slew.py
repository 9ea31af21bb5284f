"""``slew()``: one satellite from rest at the identity attitude to a fixed inertial attitude."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from tipcue.checks import check_real

from .config import RPM_TO_RAD_S, AttitudeConfig
from .sim import AttitudeSim


@dataclasses.dataclass(frozen=True, eq=False)
class SlewResult:
    """A slew's time history at every control instant (K = duration / Tc + 1 rows).

    ``error_deg`` is the principal angle from the body to the target attitude;
    ``error_norm_mrp`` the flight software's ``|sigma_BR|``.
    """

    t_s: np.ndarray  # [K]
    sigma_BN: np.ndarray  # [K, 3]
    omega_BN_B: np.ndarray  # [K, 3] rad/s
    wheel_speed_rad_s: np.ndarray  # [K, 3]
    error_deg: np.ndarray  # [K]
    error_norm_mrp: np.ndarray  # [K]
    rate_error_norm_rad_s: np.ndarray  # [K] |omega_BR| (the reference is inertial: |omega_BN|)
    wheel_torque_N_m: np.ndarray  # [K, 3], applied from each instant on
    settle_tolerance_mrp: float
    settle_rate_tolerance_rad_s: float

    @property
    def settled(self) -> np.ndarray:
        """[K] bool: attitude error and rate error both within their tolerances (the flight
        software's ``settled``: an image would be taken)."""
        return (self.error_norm_mrp <= self.settle_tolerance_mrp) & (
            self.rate_error_norm_rad_s <= self.settle_rate_tolerance_rad_s
        )

    @property
    def settle_time_s(self) -> float:
        """First instant at which the satellite is :attr:`settled`; NaN if never."""
        hit = np.flatnonzero(self.settled)
        return float(self.t_s[hit[0]]) if hit.size else math.nan

    @property
    def settled_for_good_s(self) -> float:
        """Instant after which it stays :attr:`settled` to the end; NaN if it is not settled at
        the end."""
        outside = np.flatnonzero(~self.settled)
        if outside.size == 0:
            return float(self.t_s[0])
        if outside[-1] == self.t_s.size - 1:
            return math.nan
        return float(self.t_s[outside[-1] + 1])


def slew(
    sigma_RN,
    wheel_speeds_rpm=(0.0, 0.0, 0.0),
    duration_s: float = 600.0,
    *,
    config: AttitudeConfig | None = None,
    xml_path=None,
) -> SlewResult:
    """Slew one satellite from rest at ``sigma_BN = 0`` to the inertial attitude ``sigma_RN``.

    The flight software runs in ``HOLD`` of ``sigma_RN`` (three-axis pointing) from t = 0.

    Parameters
    ----------
    sigma_RN : array [3]
        Target attitude (MRP; any finite value, a shadow set is accepted).
    wheel_speeds_rpm : array [3]
        Initial wheel speeds relative to the bus [rpm] (wheels on body x, y, z).
    duration_s : float
        Length of the run [s], a positive multiple of the control period.
    config : AttitudeConfig, optional
        Flight software settings (default: the paper's profile, ``attitude_config("paper")``;
        ``attitude_config("bsk-rl-defaults")`` for BSK-RL's own gains), Tc = 1 s.
    """
    cfg = config if config is not None else AttitudeConfig()
    sim = AttitudeSim(1, cfg, xml_path=xml_path)
    wheels = np.asarray(wheel_speeds_rpm, dtype=float)
    if wheels.shape != (3,):
        raise ValueError(f"wheel_speeds_rpm must have shape (3,), got {wheels.shape}")
    duration_s = check_real(duration_s, "duration_s", 0.0, low_open=True, unit="s")
    n = round(duration_s / cfg.control_period_s)
    if n < 1 or abs(n * cfg.control_period_s - duration_s) > 1e-9 * duration_s:
        raise ValueError(
            f"duration_s = {duration_s} s must be a positive multiple of the control period {cfg.control_period_s} s"
        )
    sim.reset(np.zeros((1, 3)), np.zeros((1, 3)), wheels[None, :] * RPM_TO_RAD_S)
    sim.hold(0, np.asarray(sigma_RN, dtype=float))
    traj = sim.advance_recorded(int(n))
    err = traj.attitude_error_norm[:, 0]
    return SlewResult(
        t_s=traj.t_s,
        sigma_BN=traj.sigma_BN[:, 0],
        omega_BN_B=traj.omega_BN_B[:, 0],
        wheel_speed_rad_s=traj.wheel_speed_rad_s[:, 0],
        error_deg=np.degrees(4.0 * np.arctan(err)),
        error_norm_mrp=err,
        rate_error_norm_rad_s=np.linalg.norm(traj.rate_error_B_rad_s[:, 0], axis=1),
        wheel_torque_N_m=traj.wheel_torque_N_m[:, 0],
        settle_tolerance_mrp=cfg.settle_tolerance_mrp,
        settle_rate_tolerance_rad_s=cfg.settle_rate_tolerance_rad_s,
    )
