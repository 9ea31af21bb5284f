"""The stepping of :class:`tipcue.attitude.AttitudeSim`: the clock, the arrays of the compiled loop's
:data:`tipcue.attitude._kernels.AttitudeLoop` record, ``advance`` and its variants, the ephemeris
horizon, divergence, and the protocol of a compiled caller of
:func:`tipcue.attitude._kernels.advance_loop` (the env's event loop): :meth:`SteppingLoop.
compiled_loop_state`, then :meth:`SteppingLoop.advanced` with what ran."""

from __future__ import annotations

import math
import numbers

import numpy as np

from tipcue.checks import check_real

from . import _kernels as K
from ._arguments import satellite_indices
from .pointing import PointingMode
from .trajectory import Trajectory

#: A body rate component above this is treated as a diverged simulation [rad/s].
DIVERGED_BODY_RATE_RAD_S = 10.0
#: A satellite's ``stop_from`` in the stepping loop (:func:`_kernels.advance_loop`) when its settledness never stops the run.
NEVER_STEP = K.NEVER_STEP


class AttitudeDivergenceError(RuntimeError):
    """The physics produced a non-finite or impossible state; the simulation must be reset."""


class SteppingLoop:
    """:class:`AttitudeSim`'s stepping state and its compiled loop.

    The clock is ``t_s = _t0 + _k * control_period_s`` (``_k`` steps since the reset at ``_t0``).
    ``_fresh``: the evaluation results ``_out`` / ``_z_new`` are those of the current instant;
    ``_any_two_axis``: some satellite is in nadir or target pointing (the horizon check applies);
    ``_failed``: where the simulation diverged (None: it did not). The host sets ``config``,
    ``n_satellites``, ``ephemeris``, ``theta0_rad``, ``_params``, the ephemeris grid ``_eph`` /
    ``_eph_step_s`` and the MuJoCo views (:class:`tipcue.attitude.binding.MujocoBinding`)."""

    def _allocate_loop_arrays(self) -> None:
        """The arrays the :data:`AttitudeLoop` record views: the pointing references ``_modes``,
        ``_target_ecef``, ``_hold_sigma``, the rate servo's integral ``_z`` / ``_z_new`` and the
        evaluation's results ``_out``; and the empty record / never-stop arguments of a plain run."""
        n = self.n_satellites
        self._modes = np.full(n, int(PointingMode.HOLD), dtype=np.int64)
        self._target_ecef = np.full((n, 3), np.nan)
        self._hold_sigma = np.zeros((n, 3))
        self._z = np.zeros((n, 3))
        self._z_new = np.zeros((n, 3))
        self._out = np.zeros((n, K.N_OUT))
        self._no_rec = np.zeros((0, n, K.N_REC))
        self._no_stop = np.full(n, K.NEVER_STEP, dtype=np.int64)

    def _last_ephemeris_step(self, t0: float) -> int:
        """The last step from a reset at ``t0`` whose time the ephemeris covers (2**62 without one)."""
        if self.ephemeris is None:
            return 2**62
        tc = self.config.control_period_s
        k = int(math.floor((self.ephemeris.duration_s * (1 + 1e-12) - t0) / tc))
        while k > 0 and t0 + k * tc > self.ephemeris.duration_s * (1 + 1e-12):
            k -= 1
        return k

    # ------------------------------------------------------------------ the clock
    @property
    def t_s(self) -> float:
        """Simulation time [s]."""
        return self._t0 + self._k * self.config.control_period_s

    @property
    def steps_since_reset(self) -> int:
        return self._k

    # ------------------------------------------------------------------ stepping
    def step(self) -> None:
        """Advance one control period."""
        self.advance(1)

    def advance(self, n_steps: int, stop_when_settled=None, stop_on: str = "any", stop_from_step=0) -> int:
        """Advance up to ``n_steps`` control periods; return how many ran.

        With ``stop_when_settled`` (a satellite selection: int, indices or bool mask) the run stops
        at the first control instant at which ``stop_on`` = ``"any"`` / ``"all"`` of those satellites
        are settled, testing from instant ``stop_from_step`` on (0: the start included; 1: from the
        first step on; an int array [S]: from its own instant for each satellite, "any" only); the
        state, errors and flags are then those of that instant. References (modes, targets, holds)
        stay as set for the whole call.
        """
        n, stop_from, mode = self._advance_args(n_steps, stop_when_settled, stop_on, stop_from_step)
        return self._run(n, stop_from, mode, self._no_rec)

    def advance_recorded(self, n_steps: int, stop_when_settled=None, stop_on: str = "any",
                         stop_from_step=0) -> Trajectory:
        """As :meth:`advance`, returning the :class:`Trajectory` at every instant reached."""
        k_start = self._k
        rec = self._run_recorded(*self._advance_args(n_steps, stop_when_settled, stop_on, stop_from_step))
        t = self._t0 + (k_start + np.arange(rec.shape[0])) * self.config.control_period_s
        return Trajectory.from_record(t, rec)

    def _run_recorded(self, n: int, stop_from, stop_mode: int) -> np.ndarray:
        """:meth:`_run`, recording: the kernel's rows ``[steps + 1, S, N_REC]`` (``R_*`` columns)."""
        rec = np.zeros((n + 1, self.n_satellites, K.N_REC))
        steps = self._run(n, stop_from, stop_mode, rec)
        return rec[: steps + 1]

    def advance_time(self, duration_s: float, stop_when_settled=None, stop_on: str = "any") -> int:
        """:meth:`advance` by ``duration_s`` (an integer number of control periods)."""
        tc = self.config.control_period_s
        d = check_real(duration_s, "duration_s", 0.0, 1e9, unit="s")
        n = round(d / tc)
        if abs(n * tc - d) > 1e-9 * max(1.0, d):
            raise ValueError(f"duration_s = {d} s is not a multiple of the control period {tc} s")
        return self.advance(int(n), stop_when_settled, stop_on)

    def _advance_args(self, n_steps, stop_when_settled, stop_on, stop_from_step):
        """``(n_steps, stop_from [S] int64, stop mode)`` of the kernel: the instant of the call from
        which each satellite's settledness stops it (:data:`NEVER_STEP`: never)."""
        if isinstance(n_steps, bool) or not isinstance(n_steps, (numbers.Integral, np.integer)) or n_steps < 0:
            raise ValueError(f"n_steps must be an int >= 0, got {n_steps!r}")
        if stop_on not in ("any", "all"):
            raise ValueError(f"stop_on must be 'any' or 'all', got {stop_on!r}")
        per_satellite = isinstance(stop_from_step, np.ndarray)
        if per_satellite:
            if (stop_from_step.shape != (self.n_satellites,) or not np.issubdtype(stop_from_step.dtype, np.integer)
                    or (stop_from_step < 0).any()):  # fmt: skip
                raise ValueError(f"stop_from_step as an array must hold {self.n_satellites} ints >= 0 (one per "
                                 f"satellite), got {stop_from_step.dtype} {stop_from_step.shape}")
            if stop_on != "any":
                raise ValueError("per-satellite stop_from_step needs stop_on='any'")
        elif stop_from_step not in (0, 1) or isinstance(stop_from_step, bool):
            raise ValueError(f"stop_from_step must be 0 (test the start instant too), 1, or an int array [S] "
                             f"(one instant per satellite), got {stop_from_step!r}")
        if stop_when_settled is None:
            return int(n_steps), self._no_stop, 0
        sel = stop_when_settled
        if isinstance(sel, np.ndarray) and sel.dtype == np.bool_ and sel.shape == (self.n_satellites,):
            mask = sel
        else:
            mask = np.zeros(self.n_satellites, dtype=np.bool_)
            mask[satellite_indices(sel, self.n_satellites)] = True
        stop_from = np.where(mask, stop_from_step, K.NEVER_STEP).astype(np.int64)
        return int(n_steps), stop_from, (1 if stop_on == "any" else 2)

    def _check_horizon(self, n: int) -> None:
        if self._k + n <= self._k_last_ephemeris or not self._any_two_axis:
            return
        t_last = self._t0 + (self._k + n) * self.config.control_period_s
        if t_last > self.ephemeris.duration_s * (1.0 + 1e-12):
            raise ValueError(
                f"advancing {n} steps from t = {self.t_s} s reaches t = {t_last} s, past the end of the "
                f"ephemeris ({self.ephemeris.duration_s} s) that nadir and target pointing need"
            )

    def _check_not_diverged(self) -> None:
        if self._failed is not None:
            raise RuntimeError(f"the simulation diverged earlier ({self._failed}); call reset() first")

    def _run(self, n: int, stop_from, stop_mode: int, rec) -> int:
        self._check_not_diverged()
        self._check_horizon(n)
        steps, status = K.advance_loop(self.loop_state(), self._k, n, stop_from, stop_mode, rec)
        self.advanced(int(steps), int(status))
        return int(steps)

    def _refresh(self) -> None:
        """Evaluate the flight software at the current instant unless its results are those of it."""
        if not self._fresh:
            self._run(0, self._no_stop, 0, self._no_rec)

    # ------------------------------------------------------------------ the compiled caller's protocol
    def loop_state(self) -> K.AttitudeLoop:
        """The stepping loop's state as :func:`tipcue.attitude._kernels.advance_loop` takes it (views
        of this simulation's arrays; made again after a :meth:`reset`, :meth:`set_orbit` or copy)."""
        state = self.__dict__.get("_loop_state")
        if state is not None:
            return state
        state = self._loop_state = K.AttitudeLoop(
            self._mj_step_address, self._m_address, self._d_address, self.config.physics_steps_per_control,
            self._qpos, self._qvel, self._ctrl, self._t0, self.config.control_period_s, self.theta0_rad,
            self._eph, self._eph_step_s, self._modes, self._target_ecef, self._hold_sigma, self._z, self._z_new,
            self._out, self._params, *self._shard_arrays,
        )  # fmt: skip
        return state

    def compiled_loop_state(self, n_steps: int) -> tuple[K.AttitudeLoop, int]:
        """For a compiled caller of :func:`tipcue.attitude._kernels.advance_loop` (the env's event
        loop) about to advance at most ``n_steps``: ``(loop_state(), k)``, the state and the step the
        loop starts from. The caller then reports what ran with :meth:`advanced`."""
        self._check_not_diverged()
        self._check_horizon(n_steps)
        return self.loop_state(), self._k

    def advanced(self, steps: int, status: int) -> None:
        """``steps`` control steps ran (the kernel's ``(steps, status)``): the clock moves on; a non-zero
        status (satellite ``status - 1`` diverged) raises :class:`AttitudeDivergenceError`."""
        self._k += steps
        self._set_mujoco_time(self.t_s)
        self._fresh = status == 0
        if status != 0:
            s = int(status) - 1
            self._failed = f"satellite {s} at t = {self.t_s} s"
            raise AttitudeDivergenceError(
                f"satellite {s} diverged at t = {self.t_s} s: its state is non-finite or a body rate exceeds "
                f"{DIVERGED_BODY_RATE_RAD_S} rad/s (omega_BN_B = {self._qvel[6 * s : 6 * s + 3].tolist()}); "
                "MuJoCo's auto-reset is disabled, so the run stops here; call reset()"
            )
