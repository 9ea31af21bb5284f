"""``AttitudeSim``: S satellites in one MuJoCo model under their flight software.

Timing
------
The flight software runs every ``control_period_s`` (Tc). At each control instant ``t_k`` it reads
the state *at* ``t_k``, computes the wheel torques, and MuJoCo integrates ``[t_k, t_k + Tc]`` with
those torques held (zero-order hold, no extra transport delay) in ``Tc / physics_step_s`` RK4 steps.
The attitude error, rate error and ``settled`` flag reported at time ``t`` are those the flight
software computes at ``t`` against the references in force.

Pointing modes (per satellite, settable between steps; see :mod:`tipcue.attitude.pointing`):
``NADIR`` and ``TARGET`` (two-axis boresight pointing, with the reference rate) and ``HOLD`` (a fixed
inertial attitude). ``settled`` means ``|sigma_BR| <= settle_tolerance_mrp`` (default 0.01, i.e. the
boresight within 2.29 deg of the desired direction in the two-axis modes) and
``|omega_BR| = |omega_BN - omega_RN| <= settle_rate_tolerance_rad_s`` (default 0.01 rad/s; ``inf``
drops the rate requirement, as BSK-RL's default ``imageRateErrorRequirement=None``).

Orbit
-----
Nadir and target pointing need each satellite's orbit: a :class:`tipcue.orbit.Ephemeris` whose
time 0 is the simulation's time 0, and the Earth rotation angle at time 0 (``theta0_rad``), so that
``theta(t) = theta0_rad + OMEGA_EARTH_RAD_S * t``. The references are
computed inside the compiled stepping loop from the ephemeris grid, so a call to :meth:`advance`
does no per-step numpy work.

Layout
------
``AttitudeSim`` is built from four parts that share its state, each in its own module:
:class:`~tipcue.attitude.binding.MujocoBinding` (the MuJoCo models and data of the shards, pickling, visual
copies), :class:`~tipcue.attitude.stepping.SteppingLoop` (the clock, ``advance``, the compiled
loop's ``AttitudeLoop`` record and its caller's protocol, the ephemeris horizon, divergence),
:class:`~tipcue.attitude.pointing_commands.PointingCommands` (nadir, target and hold references)
and :class:`~tipcue.attitude.readout.AttitudeReadout` (the read-only accessors). This module
holds the construction, the orbit and the reset.
"""

from __future__ import annotations

import mujoco
import numpy as np

from tipcue.checks import check_int, check_real
from tipcue.orbit import DEFAULT_EPOCH_UTC, Ephemeris, earth_rotation_angle_rad

from ._arguments import finite_array
from .binding import MujocoBinding
from .config import RPM_TO_RAD_S, AttitudeConfig, FlightSoftwareParameters
from .model import SatelliteParameters, satellite_parameters
from .mrp import mrp_to_quat, quat_to_mrp
from .pointing import PointingMode
from .pointing_commands import PointingCommands
from .readout import AttitudeReadout
from .shards import ShardPlan, plan_shards
from .stepping import DIVERGED_BODY_RATE_RAD_S, SteppingLoop

#: The most satellites one simulation holds.
MAX_SATELLITES = 10_000
#: Largest initial body rate component accepted by ``reset`` [rad/s] (57 deg/s).
MAX_INITIAL_BODY_RATE_RAD_S = 1.0


def random_initial_state(rng: np.random.Generator, n_satellites: int, max_wheel_speed_rpm: float = 1500.0):
    """BSK-RL's random initial state: ``sigma_BN ~ U[0, 1]^3``, ``omega_BN_B ~ U[-1e-4, 1e-4]^3``
    rad/s and wheel speeds ``~ U[-max, max]`` rpm (1500 rpm by default). Returns three arrays
    ``[S, 3]``: ``sigma_BN``, ``omega_BN_B`` [rad/s], ``wheel_speed_rad_s``."""
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    n = int(n_satellites)
    sigma = rng.uniform(0.0, 1.0, (n, 3))
    omega = rng.uniform(-1e-4, 1e-4, (n, 3))
    wheels = rng.uniform(-max_wheel_speed_rpm, max_wheel_speed_rpm, (n, 3)) * RPM_TO_RAD_S
    return sigma, omega, wheels


class AttitudeSim(MujocoBinding, SteppingLoop, PointingCommands, AttitudeReadout):
    """S satellites' attitude dynamics (MuJoCo, RK4) under MRP steering + rate-servo flight software.

    After construction (and after every :meth:`reset`) all satellites are at rest at the identity
    attitude (or the given state) and in ``HOLD`` of that attitude. The methods come from the parts
    of the module's "Layout"; the state they share is set here (:meth:`__init__`, :meth:`reset`,
    :meth:`set_orbit`).

    Parameters
    ----------
    n_satellites : int
        S in [1, 10000], stepped in shards of MuJoCo models (:mod:`tipcue.attitude.shards`;
        ``config.shard_satellites``, ``config.physics_threads``).
    config : AttitudeConfig
        Flight software and integration settings.
    ephemeris : tipcue.orbit.Ephemeris, optional
        Orbits of the S satellites (needed for ``NADIR`` and ``TARGET``; ``HOLD`` works without).
    theta0_rad : float, optional
        Earth rotation angle at t = 0 [rad]; default: that of ``tipcue.orbit.DEFAULT_EPOCH_UTC``.
    xml_path : path, optional
        Satellite MJCF (default tipcue's ``models/satellite.xml``).
    """

    def __init__(
        self,
        n_satellites: int,
        config: AttitudeConfig | None = None,
        *,
        ephemeris: Ephemeris | None = None,
        theta0_rad: float | None = None,
        xml_path=None,
    ):
        self.config = config if config is not None else AttitudeConfig()
        if not isinstance(self.config, AttitudeConfig):
            raise ValueError(f"config must be an AttitudeConfig, got {type(self.config).__name__}")
        cfg = self.config
        self.n_satellites = check_int(n_satellites, "n_satellites", 1, MAX_SATELLITES)
        n = self.n_satellites
        self._xml_path = xml_path
        self.shard_plan: ShardPlan = plan_shards(n, cfg.shard_satellites, cfg.physics_threads)
        self._build_shards()
        self.satellite: SatelliteParameters = satellite_parameters(self._shards[0].model)
        inertia = cfg.fsw_inertia_B_kg_m2 if cfg.fsw_inertia_B_kg_m2 is not None else self.satellite.hub_inertia_B_kg_m2
        self.fsw_inertia_B_kg_m2 = np.asarray(inertia, dtype=float)
        cfg.check_stability(self.fsw_inertia_B_kg_m2)

        self._check_ephemeris(ephemeris)
        self.ephemeris = ephemeris
        if theta0_rad is None:
            theta0_rad = earth_rotation_angle_rad(DEFAULT_EPOCH_UTC)
        self.theta0_rad = check_real(theta0_rad, "theta0_rad", -1e6, 1e6, unit="rad")

        self.backend = cfg.resolved_backend()
        self.parameters = FlightSoftwareParameters.of(
            cfg, self.fsw_inertia_B_kg_m2, self.satellite.wheel_spin_inertia_kg_m2, DIVERGED_BODY_RATE_RAD_S
        )
        self._params = self.parameters.as_array()

        self._bind_mujoco()
        self._allocate_loop_arrays()
        self._stack_ephemeris()
        self.reset(np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)))

    def _check_ephemeris(self, ephemeris) -> None:
        if ephemeris is None:
            return
        if not isinstance(ephemeris, Ephemeris):
            raise ValueError(f"ephemeris must be a tipcue.orbit.Ephemeris, got {type(ephemeris).__name__}")
        if ephemeris.n_satellites != self.n_satellites:
            raise ValueError(f"the ephemeris holds {ephemeris.n_satellites} satellites, the simulation {self.n_satellites}")

    def _stack_ephemeris(self) -> None:
        self._loop_state = None
        ephemeris = self.ephemeris
        if ephemeris is not None:  # the grid stacked [3, K, S, 3] for the compiled interpolation
            self._eph = ephemeris.grid
            self._eph_step_s = float(ephemeris.step_s)
        else:  # never read: every satellite stays in HOLD
            self._eph = np.zeros((3, 2, self.n_satellites, 3))
            self._eph_step_s = 1.0

    def set_orbit(self, ephemeris: Ephemeris, theta0_rad: float) -> None:
        """Use a new orbit (ephemeris, Earth rotation angle at t = 0) from the next :meth:`reset` on
        (an episode with another epoch or placement); the MuJoCo model is kept."""
        if ephemeris is None:
            raise ValueError("set_orbit needs an ephemeris")
        self._check_ephemeris(ephemeris)
        theta0 = check_real(theta0_rad, "theta0_rad", -1e6, 1e6, unit="rad")
        self.ephemeris = ephemeris
        self.theta0_rad = theta0
        self._stack_ephemeris()
        self._fresh = False

    # ------------------------------------------------------------------ state
    def reset(self, sigma_BN, omega_BN_B, wheel_speed_rad_s, t_s: float = 0.0, integral_rate_error=None) -> None:
        """Set every satellite's state at time ``t_s`` and put it in ``HOLD`` of that attitude.

        Wheel angles are set to 0.

        Parameters
        ----------
        sigma_BN : array [S, 3]
            Attitude MRPs (any finite MRP; a shadow set is accepted).
        omega_BN_B : array [S, 3]
            Body rates [rad/s], each component within +-1 rad/s.
        wheel_speed_rad_s : array [S, 3]
            Wheel speeds relative to the bus [rad/s], within the wheel speed limit.
        t_s : float
            Simulation time [s], >= 0 (and within the ephemeris, if any).

        integral_rate_error : array [S, 3], optional
            The rate servo's integral ``z`` [rad] to start from (default zeros; finite), e.g. to
            restore a saved flight-software state; the servo clips its next value to the limit.
        """
        n = self.n_satellites
        sigma = finite_array(sigma_BN, "sigma_BN", (n, 3))
        omega = finite_array(omega_BN_B, "omega_BN_B", (n, 3))
        wheels = finite_array(wheel_speed_rad_s, "wheel_speed_rad_s", (n, 3))
        z0 = 0.0 if integral_rate_error is None else finite_array(integral_rate_error, "integral_rate_error", (n, 3))
        if np.any(np.abs(omega) > MAX_INITIAL_BODY_RATE_RAD_S):
            raise ValueError(
                f"omega_BN_B components must be within +-{MAX_INITIAL_BODY_RATE_RAD_S} rad/s, "
                f"got max |omega| = {np.max(np.abs(omega)):.6g}"
            )
        w_max = self.config.wheel_max_speed_rad_s
        if np.any(np.abs(wheels) > w_max):
            raise ValueError(
                f"wheel_speed_rad_s must be within +-{w_max:.6g} rad/s ({self.config.wheel_max_speed_rpm} rpm), "
                f"got max |speed| = {np.max(np.abs(wheels)):.6g} rad/s"
            )
        t_max = self.ephemeris.duration_s if self.ephemeris is not None else 1e12
        t0 = check_real(t_s, "t_s", 0.0, t_max, unit="s")
        for sh in self._shards:
            mujoco.mj_resetData(sh.model, sh.data)
        self._ctrl[:] = 0.0
        qpos = self._qpos.reshape(n, 7)
        qvel = self._qvel.reshape(n, 6)
        qpos[:, :4] = mrp_to_quat(sigma)
        qpos[:, 4:] = 0.0
        qvel[:, :3] = omega
        qvel[:, 3:] = wheels
        self._set_mujoco_time(t0)
        self._t0 = t0
        self._loop_state = None
        self._k = 0
        self._z[:] = z0
        self._z_new[:] = 0.0
        self._failed = None
        self._modes[:] = int(PointingMode.HOLD)
        self._hold_sigma[:] = quat_to_mrp(qpos[:, :4])
        self._target_ecef[:] = 0.0
        self._fresh = False
        self._any_two_axis = False
        self._k_last_ephemeris = self._last_ephemeris_step(t0)

    def reset_random(self, rng: np.random.Generator, t_s: float = 0.0, max_wheel_speed_rpm: float = 1500.0) -> None:
        """:meth:`reset` from :func:`random_initial_state` (BSK-RL's initial distribution)."""
        self.reset(*random_initial_state(rng, self.n_satellites, max_wheel_speed_rpm), t_s=t_s)

