"""The asynchronous tip-and-cue simulation behind the PettingZoo and Gymnasium interfaces.

One clock in control periods ``k`` (``t = k * Tc``). Every satellite runs one action at a time:

* **scan** (action N): nadir pointing for ``warmup + active + processing`` seconds (45 + 90 + 45).
  Each control instant of the active part at which the boresight is within
  ``scan_nadir_tolerance_deg`` of nadir is a scanned instant; at the end of processing the targets
  within ``scan_radius_km`` of the sub-satellite point at a scanned instant, appeared by then, join
  the scanner's known set K_s.
* **image** (action i < N, unmasked): point at upcoming target i and take the image at the first
  control instant inside its window (``t_open <= t <= t_close``) at which the attitude is settled.
  The action also ends, unpaid, at the first instant after the window closes, or at the broadcast
  instant at which the satellite hears that the target was already imaged.
* **start**: BSK-RL's random initial state (``initial_attitude="random"``), or every boresight on
  nadir, turning with the Hill frame (``"nadir"``); wheels U[-max, max] rpm either way.
* **masked** image action (a padded slot): legal but useless; it ends, unpaid, after one control
  period, with the satellite's pointing unchanged, and is logged.

**Knowledge** (``EnvConfig.knowledge``): ``"scan"`` (the paper) as above; ``"oracle"``, a clairvoyant
reference (:mod:`tipcue.env.oracle`). The plus observation's block: :mod:`tipcue.env.observing`.

Each satellite's current action is a row of the :class:`tipcue.env.actions.ActionTable` (kind,
start, latest end, image window and target). ``run()`` advances until at least one action ends
(or the episode is over) and returns; only the satellites whose action ended must decide. The one
event loop is compiled (:func:`tipcue.env._instants.run_to_event`); within one instant it handles,
in this order: images (the reward ledger: same-instant first images split), scanned instants,
completed scans (:func:`tipcue.env._instants.complete_scan`, the scan's geometry, reveal and
knowledge: in the loop, or from :meth:`TipCueSimulation._complete_scan` with an observation
builder's scan hook, the oracle, or a buffer to grow),
image windows closed without an image, masked actions ending; on broadcast instants the broadcast
and the give-ups (imaging satellites that heard their target was imaged: one compiled
:func:`~tipcue.env._instants.broadcast`), and at the last instant ``_finish``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..attitude import AttitudeConfig, AttitudeSim, dcm_to_mrp, random_initial_state
from ..attitude._kernels import N_REC
from ..mission import DEFAULT_GROUND_STATIONS, Knowledge, RewardLedger, clip_windows_to_daylight
from ..mission import compute_access_windows, ground_contact
from ..mission.comm import N_IN_FLIGHT
from ..mission.geometry import chord_from_central_angle, ground_radius_to_central_angle_rad
from ..mission.scanning import ZIndex
from ..mission.scenario import EpisodeContext, checked_links, checked_targets, checked_windows, resolve, target_generator
from ..mission.upcoming import UpcomingTargets
from ..orbit import Ephemeris, earth_rotation_angle_rad, random_epoch_utc
from ..orbit.constants import OMEGA_EARTH_RAD_S
from ..orbit.frames import hill_angular_velocity_eci, hill_dcm
from .actions import SCAN_ENDS, ActionTable, ScanPhases
from . import _instants
from .config import EnvConfig, control_steps, observation_layout
from .events import EventLog
from .observation import ObsLayout, SlotSources
from .observing import builder_class
from .oracle import OracleKnowledge

#: The compiled loop's link plan where it makes no broadcast (read-only).
_NO_LINKS = np.zeros((1, 0, 0), dtype=bool)
_NO_LINKS.flags.writeable = False



@dataclasses.dataclass(frozen=True, eq=False)
class TargetOutcomes:
    """What became of every target of the episode so far (arrays [T], copies): the interface the
    metrics and the renderer read, instead of the knowledge model's and the ledger's own arrays."""

    appear_time_s: np.ndarray
    has_opportunity: np.ndarray  # an access opportunity after appearing (over the whole episode)
    known_by_any: np.ndarray  # in some satellite's known set K_s
    imaged: np.ndarray  # imaged by some satellite
    first_reveal_s: np.ndarray  # inf: never revealed
    first_scanner: np.ndarray  # -1: none (oracle knowledge or never scanned)
    first_image_time_s: np.ndarray
    first_imager: np.ndarray  # -1: never imaged


class TipCueSimulation:
    """Episode state and the event loop (no RL API: see :mod:`tipcue.env.parallel`)."""

    def __init__(self, config: EnvConfig, attitude_config: AttitudeConfig | None = None):
        self.config = config
        self.attitude_config = attitude_config if attitude_config is not None else config.attitude_config
        if not isinstance(self.attitude_config, AttitudeConfig):
            raise ValueError(f"attitude_config must be an AttitudeConfig, got {type(self.attitude_config).__name__}")
        tc = self.attitude_config.control_period_s
        self.control_period_s = tc
        self.constellation = config.build_constellation()
        self.n_satellites = self.constellation.n_satellites
        self.n_obs = config.n_obs_targets
        self.observation_builder_class = builder_class(config.observation)
        self.layout = observation_layout(config)
        self.episode_s = float(config.episode_orbits * self.constellation.period_s[0])
        self.k_final = int(math.floor(self.episode_s / tc + 1e-9))

        self.scan_phases = ScanPhases(
            warmup_k=control_steps(config.scan_warmup_s, tc, "scan_warmup_s"),
            active_k=control_steps(config.scan_active_s, tc, "scan_active_s"),
            processing_k=control_steps(config.scan_processing_s, tc, "scan_processing_s"),
        )
        self._k_comm = control_steps(config.comm_period_s, tc, "comm_period_s") if config.comm != "none" else 0
        self._scan_tol_mrp = math.tan(math.radians(config.scan_nadir_tolerance_deg) / 4.0)
        self._scan_radius_rad = float(ground_radius_to_central_angle_rad(config.scan_radius_km * 1e3))
        self._base_constellation = self.constellation
        self._ephemeris_duration_s = self.episode_s + 2 * tc
        self.attitude = AttitudeSim(self.n_satellites, self.attitude_config)
        if config.randomize_geometry:
            # Drawn per episode at reset(): no orbit until then.
            self.epoch_utc, self.theta0_rad, self.ephemeris = None, None, None
        else:  # the ephemeris does not depend on the episode's random draws: compute it once
            self._set_geometry(config.epoch_utc, 0.0, 0.0)
        self.k = 0
        # Frames at a steady simulated rate (render_mode "rgb_array_list"): every frame_period_k
        # control periods run() stops (an instant with nothing scheduled changes nothing) and calls
        # on_frame(); set by the env, off (0) otherwise.
        self.frame_period_k = 0
        self.on_frame = None

    # ------------------------------------------------------------------ episode set-up
    def _set_geometry(self, epoch_utc, raan_offset_rad: float, arg_lat_offset_rad: float) -> None:
        """The episode's epoch and constellation placement: orbit, ephemeris, Earth angle at t = 0."""
        cfg = self.config
        self.epoch_utc = epoch_utc
        self.theta0_rad = earth_rotation_angle_rad(epoch_utc)
        self.raan_offset_rad = float(raan_offset_rad)
        self.arg_lat_offset_rad = float(arg_lat_offset_rad)
        self.constellation = self._base_constellation.shifted(raan_offset_rad, arg_lat_offset_rad)
        r0_eci_m, v0_eci_m_s = self.constellation.initial_state_eci()
        self.ephemeris = Ephemeris.compute(r0_eci_m, v0_eci_m_s, self._ephemeris_duration_s, j2=cfg.j2, drag=cfg.drag)
        self.attitude.set_orbit(self.ephemeris, self.theta0_rad)

    def reset(self, episode_seed: np.random.SeedSequence) -> None:
        """Draw a new episode (rate, targets, initial attitudes and, with ``randomize_geometry``, the
        epoch and the constellation's placement) from ``episode_seed``."""
        cfg = self.config
        # (a fifth stream, the links' losses, after the first four: the same four draws as before it)
        rate_rng, target_rng, attitude_rng, geometry_rng, self._comm_rng = (
            np.random.default_rng(s) for s in episode_seed.spawn(5)
        )
        if cfg.randomize_geometry:
            epoch = random_epoch_utc(geometry_rng)
            raan_offset, arg_lat_offset = geometry_rng.uniform(0.0, 2.0 * math.pi, 2)
            self._set_geometry(epoch, float(raan_offset), float(arg_lat_offset))
        lo, hi = cfg.target_rate_range_per_hour
        self.rate_per_hour = (
            float(cfg.target_rate_per_hour) if cfg.target_rate_per_hour is not None else float(rate_rng.uniform(lo, hi))
        )
        # The scenario's providers (tipcue.mission.scenario): the targets, the imaging opportunities.
        context = self.episode_context = EpisodeContext(
            self.epoch_utc, self.theta0_rad, self.episode_s, self.control_period_s, self.ephemeris, self.rate_per_hour
        )  # fmt: skip
        generator = target_generator(cfg.targets, cfg.target_options)
        self.targets = checked_targets(generator(target_rng, context), generator, context)
        self.windows = compute_access_windows(
            self.ephemeris,
            self.theta0_rad,
            self.targets.u_ecef,
            t_end_s=self.episode_s,
            appear_time_s=self.targets.appear_time_s,
            min_elevation_rad=math.radians(cfg.min_elevation_deg),
        )
        if cfg.daylight_min_sun_elevation_deg is not None:  # optical images in daylight only
            self.windows = clip_windows_to_daylight(self.windows, self.targets.u_ecef, self.epoch_utc, self.theta0_rad,
                                                    math.radians(cfg.daylight_min_sun_elevation_deg))  # fmt: skip
        if cfg.imaging_opportunities is not None:
            opportunity_filter = resolve(cfg.imaging_opportunities, "imaging_opportunities")
            opportunities = opportunity_filter(self.windows, self.targets, context)
            self.windows = checked_windows(opportunities, opportunity_filter, self.targets, context)
        n, n_t = self.n_satellites, self.targets.n_targets
        self.knowledge = Knowledge(n, n_t, cfg.comm_config, record_learning=cfg.log_knowledge)
        self._link_plan, self._arrival = self._plan_links()
        self.ledger = RewardLedger(self.targets.priority)
        self.upcoming = UpcomingTargets(self.windows)
        self._has_opportunity = self.windows.has_opportunity()  # fixed for the episode
        self.log = EventLog(n)
        sigma, omega, wheels = random_initial_state(attitude_rng, n, cfg.initial_wheel_speed_max_rpm)
        if cfg.initial_attitude == "nadir":
            sigma, omega = self._nadir_tracking_state()
        self.attitude.reset(sigma, omega, wheels)
        self.k = 0
        self.actions = ActionTable(n, self.scan_phases)
        self.last_decision_k = np.zeros(n, dtype=np.int64)
        self.deciding = np.ones(n, dtype=bool)
        self.truncated = False
        self._obs_rows = np.full((n, self.n_obs), -1, dtype=np.intp)
        self.first_reveal_s = np.full(n_t, np.inf)
        self.first_scanner = np.full(n_t, -1, dtype=np.intp)
        self.first_imager = np.full(n_t, -1, dtype=np.intp)
        p = self.scan_phases
        w = self.windows
        sources = SlotSources(w.target, w.t_open_s, w.t_close_s, self.targets.r_ecef_m, self.targets.priority)
        last_arrival = self._arrival.max(axis=2) if self._arrival.size else np.zeros((0, 0), dtype=np.int32)
        zi = ZIndex(self.targets.u_ecef, self.targets.appear_time_s)
        lam = self._scan_radius_rad
        chord = float(chord_from_central_angle(lam))
        scan = _instants.ScanRows(
            self.ephemeris.grid, float(self.ephemeris.step_s), self.theta0_rad, lam, chord * (1.0 - 1e-9),
            chord * (1.0 + 1e-9), zi.u, zi.lon, zi.appear_time_s, zi.band_start, zi.order,
            np.ascontiguousarray(self.targets.u_ecef, dtype=float), np.ascontiguousarray(self.targets.appear_time_s, dtype=float),
        )  # fmt: skip
        # The loop completes the scans itself unless an observation builder's hook or the oracle needs
        # the Python side (:meth:`_finish_instant`).
        loop_scans = self.observation_builder_class is None and cfg.knowledge != "oracle"
        self._episode_rows = _instants.EpisodeRows(
            self.control_period_s, p.warmup_k, p.active_k, p.duration_k, self._scan_tol_mrp, self.k_final,
            self._k_comm, self._link_plan, self._arrival, last_arrival, self.layout.kernel_offsets, loop_scans,
            sources, scan,
        )  # fmt: skip
        self._env_rows = _instants.EnvRows(self.deciding, self.last_decision_k, self._obs_rows, self.first_imager,
                                           self.first_reveal_s, self.first_scanner)  # fmt: skip
        # The observation builder's features after Table 1 ("plus", or the config's: tipcue.env.observing).
        cls = self.observation_builder_class
        self.observation_builder = cls(n) if cls is not None else None
        # Oracle knowledge (tipcue.env.oracle), or None: the paper's scans.
        self.oracle = OracleKnowledge(n) if cfg.knowledge == "oracle" else None
        if self.oracle is not None:
            self.oracle.reveal(self)

    def _plan_links(self) -> tuple[np.ndarray, np.ndarray]:
        """Who hears whom at each broadcast instant of the episode (the broadcasts are the instants
        ``b k_comm``, ``b = 1 .. k_final // k_comm``): ``(link_plan, arrival)``, the links of each
        broadcast (:meth:`Knowledge.link_plan`, or the config's ``comm_links``) or, with delayed
        delivery, the broadcast at which each receiver hears each sender's news
        (:meth:`Knowledge.arrival_plan`)."""
        no_arrival = np.zeros((0, 0, 0), dtype=np.int32)
        if not self._k_comm:
            return _NO_LINKS, no_arrival
        provider = resolve(self.config.comm_links, "comm_links")
        comm = self.knowledge.comm
        r_eci = times = None
        if comm.plans_per_broadcast or provider is not None:
            times = self.broadcast_times_s
            r_eci = self.ephemeris.at_time_major(times)[0]
        if provider is not None:
            plan = checked_links(provider(self.episode_context, times, r_eci), provider, times.size, self.n_satellites)
            return plan, no_arrival
        if comm.delayed:
            contact = None
            if comm.mode == "ground":
                stations = comm.ground_stations if comm.ground_stations is not None else DEFAULT_GROUND_STATIONS
                theta = self.theta0_rad + OMEGA_EARTH_RAD_S * times
                contact = ground_contact(r_eci, theta, stations, math.radians(comm.ground_min_elevation_deg)).any(axis=2)
            n = self.n_satellites
            return np.zeros((1, n, n), dtype=bool), self.knowledge.arrival_plan(r_eci, self._comm_rng, contact)
        return self.knowledge.link_plan(r_eci, self._comm_rng), no_arrival

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        for scratch in ("_scratch", "_no_request", "_state"):  # scratch space and caches, made again when needed
            state.pop(scratch, None)
        return state

    def communication_audit(self) -> dict:
        """What an audit of the episode's communication needs: ``broadcast_times_s [B]``, ``links [B,
        S, S]`` (sender, receiver: who heard whom at each broadcast; ``[1, S, S]`` when the same at
        every one; with delayed delivery ``arrival [B, S, S]``: at which broadcast each receiver heard
        what each sender sent at each, -1 never) and, with ``EnvConfig(log_knowledge=True)``, ``learned_s [S, T]``: when each
        satellite learned each target (by its scan, its image, a broadcast or the oracle; inf: never)."""
        return {"broadcast_times_s": self.broadcast_times_s, "links": self._link_plan.copy(),
                "arrival": self._arrival.copy() if self._arrival.size else None,
                "learned_s": self.knowledge.learned_s.copy() if self.config.log_knowledge else None}

    @property
    def broadcast_times_s(self) -> np.ndarray:
        """The episode's broadcast instants [s]: ``b k_comm Tc``, ``b = 1 .. k_final // k_comm`` (none
        without communication)."""
        k = self._k_comm
        if not k:
            return np.zeros(0)
        return np.arange(1, self.k_final // k + 1, dtype=np.int64) * k * self.control_period_s

    @property
    def comm_period_k(self) -> int:
        """Control periods between broadcasts (0: no communication)."""
        return self._k_comm

    @property
    def t_s(self) -> float:
        return self.k * self.control_period_s

    def target_outcomes(self) -> TargetOutcomes:
        """Every target's appearance, opportunity, knowledge and imaging so far."""
        return TargetOutcomes(
            appear_time_s=self.targets.appear_time_s.copy(),
            has_opportunity=self._has_opportunity.copy(),
            known_by_any=self.knowledge.known.any(axis=0),
            imaged=self.ledger.imaged.copy(),
            first_reveal_s=self.first_reveal_s.copy(),
            first_scanner=self.first_scanner.copy(),
            first_image_time_s=self.ledger.first_image_time_s.copy(),
            first_imager=self.first_imager.copy(),
        )

    def _nadir_tracking_state(self):
        """Attitude and body rate at t = 0 with the boresight on nadir, x along track, turning with
        the Hill frame: B = (o_theta, -o_h, -o_r)."""
        r, v = self.ephemeris.at(0.0)
        hn = hill_dcm(r, v)  # rows o_r, o_theta, o_h
        bn = np.stack([hn[:, 1], -hn[:, 2], -hn[:, 0]], axis=1)
        omega_B = np.einsum("sij,sj->si", bn, hill_angular_velocity_eci(r, v))
        return dcm_to_mrp(bn), omega_B

    # ------------------------------------------------------------------ observations
    def observe(self, sats: np.ndarray):
        """Observations [M, 12 + 7N] and action masks [M, N + 1] of satellites ``sats`` [M] now.

        Also fixes which window each of their image actions refers to (until they next observe).
        """
        t = self.t_s
        sats = np.asarray(sats, dtype=np.intp)
        if self.oracle is not None:
            self.oracle.reveal(self)
            for s in sats.tolist():
                self.oracle.offer(self, s)
        # The Table 1 part, the masks, each slot's window row and every list's length (counts: every
        # upcoming target, not only the first N; the plus observation's) in one compiled call.
        m = sats.size
        obs = np.zeros((m, self.layout.size), dtype=np.float32)
        mask = np.empty((m, self.n_obs + 1), dtype=np.int8)
        rows = np.empty((m, self.n_obs), dtype=np.intp)
        counts = np.empty(m, dtype=np.intp)
        _instants.observe_into((obs, mask, rows, counts), sats, t, self._engine_state())
        self._obs_rows[sats] = rows
        if self.observation_builder is not None:
            obs[:, self.layout.paper_size :] = self.observation_builder.features(self, sats, rows, counts)
        return obs, mask

    def observed_rows(self, sat: int) -> np.ndarray:
        """The access-window rows behind satellite ``sat``'s N observed target slots at its last
        observation (-1: a padded, masked slot): image action i targets ``windows.target[row i]``."""
        return self._obs_rows[sat].copy()

    # ------------------------------------------------------------------ actions
    def apply(self, sat: int, action: int) -> None:
        """Start ``action`` (an int in [0, N]: image slot i, or N = scan) for deciding satellite ``sat``
        at the current instant."""
        if not (isinstance(sat, (int, np.integer)) and 0 <= sat < self.n_satellites and self.deciding[sat]):
            deciding = np.flatnonzero(self.deciding).tolist()
            raise ValueError(f"sat must be a deciding satellite (now {deciding}), got {sat!r}")
        if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)) or not 0 <= action <= self.n_obs:
            raise ValueError(f"action must be an int in [0, {self.n_obs}] (image slot i, or {self.n_obs} = scan), got {action!r}")
        self.apply_actions(np.array([sat], dtype=np.intp), np.array([action], dtype=np.int64))

    def apply_actions(self, sats: np.ndarray, actions: np.ndarray) -> None:
        """Start ``actions [M]`` (checked: ints in [0, N]) for deciding satellites ``sats [M]`` (intp,
        ascending) at the current instant, in one compiled call (:func:`_instants.start_actions`)."""
        changed = _instants.start_actions(sats, actions, self.k, self._engine_state(log_room=sats.size))
        if changed:
            self.attitude.pointing_changed(two_axis=True)  # nadir or target pointing

    # ------------------------------------------------------------------ the event loop
    def _next_clock_event(self) -> int:
        """The next instant after now of the events that do not depend on the actions: a broadcast,
        a frame, the end of the episode."""
        k = self.k
        nxt = self.k_final
        if self._k_comm:
            nxt = min(nxt, (k // self._k_comm + 1) * self._k_comm)
        if self.frame_period_k:
            nxt = min(nxt, (k // self.frame_period_k + 1) * self.frame_period_k)
        return nxt

    def run(self) -> np.ndarray:
        """Advance until at least one action ends (or the episode ends); returns rewards [S].

        Between two scheduled instants (an action's latest end, a broadcast, a frame) the attitude
        is stepped in one call, stopping early at the first instant at which a satellite waiting
        in its image window is settled (each watched from its window's first instant on); the
        scanned instants in between are read from that call's record (:meth:`_run_compiled`).
        """
        return self._run(None)[0]

    def run_and_observe(self, obs: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, bool]:
        """:meth:`run`, then, where the compiled loop can (the Table 1 observation, scan knowledge,
        the back-end ``"numba"``, the step ending with decisions only), the deciding satellites'
        rows of ``obs [S, D]`` and ``mask [S, N + 1]`` filled in the same call, as :meth:`observe`
        would; returns ``(rewards [S], observed)`` (not observed: call :meth:`observe`)."""
        return self._run((obs, mask))

    def _run(self, observe_buffers) -> tuple[np.ndarray, bool]:
        if self.truncated:
            raise RuntimeError("the episode is over: call reset()")
        if self.deciding.any():
            raise RuntimeError(f"satellites {np.flatnonzero(self.deciding).tolist()} must be given an action first")
        rewards = np.zeros(self.n_satellites)
        if self.observation_builder is not None or self.oracle is not None:  # they need TipCueSimulation.observe
            observe_buffers = None
        return rewards, self._run_compiled(rewards, observe_buffers)

    def _run_compiled(self, rewards: np.ndarray, observe_buffers=None) -> bool:
        """:meth:`run` through the compiled loop (:func:`tipcue.env._instants.run_to_event`): the
        advances and the instants' images, closed windows and masked ends there, and the broadcasts
        at instants with nothing else; the rest of an event's instant (scan completions, the
        broadcasts after them, frames, the end) here (:meth:`_finish_instant`). With
        ``observe_buffers`` ``(obs, mask)``, True when the loop also wrote the deciding satellites'
        observations there."""
        n = self.n_satellites
        scratch = self._loop_scratch()
        scratch.attitude_status[0] = 0
        if observe_buffers is not None:
            request = (True, *observe_buffers)  # an ObserveRequest, as a plain tuple
        else:
            request = self.__dict__.get("_no_request")
            if request is None:  # placeholder buffers for the calls that do not observe
                request = self._no_request = (
                    False, np.zeros((0, self.layout.size), dtype=np.float32), np.zeros((0, self.n_obs + 1), dtype=np.int8)
                )  # fmt: skip
        # The broadcasts in the loop too (frames and the oracle's reveals are Python's): the loop may
        # then run to the episode's end.
        loop_broadcasts = bool(self._k_comm) and not (self.oracle is not None or self.frame_period_k)
        room = 0
        while True:
            k_clock = self._next_clock_event()
            att_state, k_att = self.attitude.compiled_loop_state((self.k_final if loop_broadcasts else k_clock) - self.k)
            state = self._engine_state(log_room=room, news_room=room, attitude=att_state)
            k_in = self.k
            k, status = _instants.run_to_event(k_in, k_clock, k_att, loop_broadcasts, state, rewards, request)
            self.k = k
            self.attitude.advanced(k - k_in, int(scratch.attitude_status[0]))  # raises if it diverged
            if status == _instants.OBSERVED:
                return True  # nothing else happens at this instant; the deciding satellites observed
            if status == _instants.DECIDE and self.oracle is None:
                return False  # nothing else happens at this instant
            if status == _instants.NEED_ROOM:
                room = n
                continue
            room = 0
            if self._finish_instant(scratch.flags):
                return False

    def _engine_state(self, log_room: int = 0, news_room: int = 0, attitude=None) -> _instants.EngineBox:
        """The engine's state now (:data:`tipcue.env._instants.EngineState`: each object's own record),
        with room for ``log_room`` more rows in each log table and ``news_room`` more news entries of
        each kind, boxed for the compiled entries (:func:`_instants.engine_box`; made again only when
        a record changed: a buffer's growth, a new episode)."""
        kn, up = self.knowledge.kernel_rows(news_room), self.upcoming.kernel_rows()
        log = self.log.kernel_rows(log_room)
        att = attitude if attitude is not None else self.attitude.loop_state()
        cached = self.__dict__.get("_state")
        if cached is None or not (cached[0].knowledge is kn and cached[0].upcoming is up and cached[0].log is log
                                  and cached[0].attitude is att and cached[0].actions is self.actions.kernel_rows()):
            state = _instants.EngineState(
                self._episode_rows, self._env_rows, self.actions.kernel_rows(), self.ledger.kernel_rows(), kn, up,
                log, att, self._loop_scratch(),
            )  # fmt: skip
            cached = self._state = (state, _instants.engine_box(state))
        return cached[1]

    def _loop_scratch(self) -> _instants.LoopScratch:
        """The compiled loop's scratch arrays, made once per simulation (not copied): room for the
        attitude record of one advance (a scan's length: longer advances, rare, allocate their
        own), ``stop_from [S]``, the action bits ``[S]``, the attitude kernel's status ``[1]``."""
        scratch = self.__dict__.get("_scratch")
        if scratch is None:
            n = self.n_satellites
            rows = max(self.scan_phases.duration_k, self._k_comm) + 1
            scratch = self._scratch = _instants.LoopScratch(
                np.empty((rows, n, N_REC)), np.empty(n, dtype=np.int64), np.zeros(n, dtype=np.uint8),
                np.zeros(1, dtype=np.int64),
            )  # fmt: skip
        return scratch

    def _finish_instant(self, flags: np.ndarray) -> bool:
        """The rest of an instant the compiled loop handled up to its scan completions: those it left
        (all of them with an observation builder or the oracle, else those that lacked room), then
        the clock's events; True when :meth:`run` returns (someone decides, or the episode ended)."""
        if self.oracle is not None:
            self.oracle.reveal(self)
        done = (flags & SCAN_ENDS).nonzero()[0]
        if done.size:
            for s in done.tolist():
                self._complete_scan(s)
            self._end_action(done)
        stop = self._clock_events()
        if self.frame_period_k and self.k % self.frame_period_k == 0:
            self.on_frame()
        return stop

    def _clock_events(self) -> bool:
        """The end of an instant, after its actions' handlers: on broadcast instants the broadcast,
        then the imaging satellites that heard their target was imaged give up; at the last instant
        the end of the episode. True when some satellite must decide (or the episode ended)."""
        k, t = self.k, self.t_s
        if self._k_comm and k > 0 and k % self._k_comm == 0:
            self._broadcast(t)
        if k >= self.k_final:
            self._finish(t)
            return True
        return bool(self.deciding.any())

    def _end_action(self, sats) -> None:
        self.actions.end(sats)
        self.deciding[sats] = True

    def _broadcast(self, t: float) -> None:
        """The broadcast at ``t`` at an instant finished here (after its scan completions, or with the
        oracle's reveals or a frame): the compiled loop's own :func:`_instants.broadcast`, with room."""
        kn = self.knowledge
        pending = kn.n_pending("known") + kn.n_pending("imaged")
        in_flight = int(kn.counts[N_IN_FLIGHT]) if self._arrival.size else 0
        self.upcoming.reserve(kn.n_pending("known") + in_flight)
        if self._arrival.size:
            kn.reserve_flight(pending)
        done = _instants.broadcast(t, self.k, self._engine_state(log_room=self.n_satellites))
        assert done, "the broadcast's room was reserved"

    def _finish(self, t: float) -> None:
        """The end of the episode (truncation): running scans are logged as incomplete."""
        self.truncated = True
        self.log.finish(t, self.actions.scanning(), self.actions.k_start * self.control_period_s)

    def _complete_scan(self, s: int) -> None:
        """Satellite ``s``'s scan completes now, outside the compiled loop: the observation builder's
        hook first (its ground track), then the loop's own kernel (:func:`_instants.complete_scan`),
        given room for the news and the upcoming list (grown as it asks)."""
        t = self.t_s
        if self.observation_builder is not None:
            ks = self.actions.scanned_instants(s)
            r_ecef = t_seen = None
            if ks.size:
                t_seen = ks * self.control_period_s
                r_ecef = np.empty((ks.size, 3))
                _instants.scan_ground_track(self.ephemeris.grid, self.ephemeris.step_s, t_seen, s, self.theta0_rad,
                                            r_ecef)  # fmt: skip
            self.observation_builder.on_scan(self, s, t, r_ecef, t_seen)
        self.log.rows["scans"].reserve(1)
        while (need := _instants.complete_scan(t, s, self._engine_state())) >= 0:
            self.knowledge.reserve_news("known", need)
            self.upcoming.reserve(need)
