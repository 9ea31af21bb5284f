"""The record of one :meth:`tipcue.attitude.AttitudeSim.advance_recorded` call."""

from __future__ import annotations

import dataclasses

import numpy as np

from . import _kernels as K


@dataclasses.dataclass(frozen=True, eq=False)
class Trajectory:
    """States at each control instant of one :meth:`AttitudeSim.advance_recorded` call.

    Arrays have K = steps_run + 1 rows (the start and every instant reached); the quantities are
    those the flight software saw at each instant (``wheel_torque_N_m`` is the command applied
    from that instant on; on the last row, the command pending for the next step).
    """

    t_s: np.ndarray  # [K]
    sigma_BN: np.ndarray  # [K, S, 3] short-set MRP
    omega_BN_B: np.ndarray  # [K, S, 3] rad/s
    wheel_speed_rad_s: np.ndarray  # [K, S, 3] relative to the bus
    attitude_error_norm: np.ndarray  # [K, S] |sigma_BR|
    sigma_BR: np.ndarray  # [K, S, 3]
    rate_error_B_rad_s: np.ndarray  # [K, S, 3] omega_BN - omega_RN
    boresight_eci: np.ndarray  # [K, S, 3] unit
    wheel_torque_N_m: np.ndarray  # [K, S, 3]

    @property
    def steps_run(self) -> int:
        return int(self.t_s.shape[0]) - 1

    @classmethod
    def from_record(cls, t_s: np.ndarray, rec: np.ndarray) -> "Trajectory":
        """From the kernel's recorded rows ``rec [K, S, N_REC]`` (the ``R_*`` columns) at times ``t_s [K]``."""
        return cls(
            t_s=t_s,
            sigma_BN=rec[:, :, K.R_SIGMA_BN : K.R_SIGMA_BN + 3].copy(),
            omega_BN_B=rec[:, :, K.R_OMEGA_BN : K.R_OMEGA_BN + 3].copy(),
            wheel_speed_rad_s=rec[:, :, K.R_WHEEL : K.R_WHEEL + 3].copy(),
            attitude_error_norm=rec[:, :, K.R_ERR_NORM].copy(),
            sigma_BR=rec[:, :, K.R_SIGMA_BR : K.R_SIGMA_BR + 3].copy(),
            rate_error_B_rad_s=rec[:, :, K.R_OMEGA_BR : K.R_OMEGA_BR + 3].copy(),
            boresight_eci=rec[:, :, K.R_BORESIGHT_N : K.R_BORESIGHT_N + 3].copy(),
            wheel_torque_N_m=rec[:, :, K.R_U : K.R_U + 3].copy(),
        )
