"""The environment's configuration: one frozen dataclass, validated once at construction."""

from __future__ import annotations

import dataclasses
import datetime as _dt

from ..attitude.profiles import AttitudeSettings, fold_attitude_options
from ..attitude.config import AttitudeConfig
from ..checks import Limits, check_int, check_real
from ..mission.comm import COMM_MODES, CommConfig
from ..mission.scenario import resolve, target_generator
from ..orbit import constellations as _constellations
from ..orbit.epoch import DEFAULT_EPOCH_UTC, check_epoch
from ..orbit.propagator import DragModel
from .observation import ObsLayout
from .observing import builder_class

CONSTELLATIONS = ("ring", "string", "walker")
KNOWLEDGE_MODES = ("scan", "oracle")
INITIAL_ATTITUDES = ("random", "nadir")
RENDER_MODES = (None, "human", "rgb_array", "rgb_array_list")
DEFAULT_INCLINATION_DEG = {"ring": 90.0, "string": 60.0, "walker": 53.0}
#: The ranges of the numeric fields the command lines take (tipcue.argtypes states them in --help).
FIELD_LIMITS = {
    "n_satellites": Limits(1, 10000, integer=True),
    "target_rate_per_hour": Limits(0.0, 1e5, low_open=True, unit="targets/h"),
    "episode_orbits": Limits(0.0, 100.0, low_open=True, unit="orbits"),
    "n_obs_targets": Limits(1, 1024, integer=True),
    "seed": Limits(0, integer=True),
}


def observation_layout(config: "EnvConfig") -> ObsLayout:
    """The layout of ``config``'s observations: Table 1, then the plus block or a builder's features."""
    cls = builder_class(config.observation)
    if cls is None or config.observation == "plus":
        return ObsLayout(config.n_obs_targets, config.observation if cls is not None else "paper")
    return ObsLayout(config.n_obs_targets, "custom", int(cls.size(config.n_obs_targets)))


def control_steps(seconds: float, control_period_s: float, name: str) -> int:
    """``seconds`` as a whole number of control periods, or a ``ValueError`` naming the field."""
    k = round(seconds / control_period_s)
    if abs(k * control_period_s - seconds) > 1e-9:
        raise ValueError(
            f"EnvConfig.{name} = {seconds} s must be a multiple of the control period {control_period_s} s "
            "(EnvConfig.control_period_s)"
        )
    return int(k)


def _real(value, name, *args, **kwargs):
    return check_real(value, f"EnvConfig.{name}", *args, **kwargs)


def _int(value, name, *args):
    return check_int(value, f"EnvConfig.{name}", *args)


def _limited(config, name):
    return FIELD_LIMITS[name].check(getattr(config, name), f"EnvConfig.{name}")


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """Everything that defines an episode distribution. Angles in degrees, lengths in km, times in s.

    ``target_rate_per_hour=None`` draws the rate U[``target_rate_range_per_hour``] per episode (the
    paper's training set-up, U[100, 1000]). ``seed`` seeds the first reset; later resets continue the
    same random stream unless ``reset(seed=...)`` is given.

    ``randomize_geometry=True`` (the default, as the paper's "reset and rerandomized" and BSK-RL)
    draws per episode an epoch (hence the Earth's rotation angle at t = 0; BSK-RL's
    ``random_epoch`` distribution, years 2000-2021) and one right-ascension offset and one
    argument-of-latitude offset U[0, 2 pi) for the whole constellation (BSK-RL's
    ``walker_delta_args`` ``randomize_lan`` / ``randomize_true_anomaly``), keeping its relative
    geometry. ``False``: every episode starts at ``epoch_utc`` with the constellation as built.

    The flight software is ``attitude`` (:class:`tipcue.attitude.AttitudeSettings`): a profile
    (``"paper"``: reference [11]'s gains, wheel torque and imaging tolerances; ``"bsk-rl-defaults"``:
    BSK-RL 1.3.8's defaults) with any of its settings overridden (``None``: the profile's value);
    :attr:`attitude_config` is the result. :meth:`from_options` and :meth:`replace` also take the
    settings flat (``servo_P=30``, ``attitude_profile="bsk-rl-defaults"``), as the command lines do. ``drag`` defaults to BSK-RL's exponential atmosphere (negligible at 800 km).
    """

    # Constellation.
    constellation: str = "ring"
    n_satellites: int = 6
    alt_km: float = 800.0
    inclination_deg: float | None = None  # None: 90 (ring), 60 (string), 53 (walker)
    string_spacing_deg: float = 10.0
    walker_planes: int = 1
    walker_phasing: int = 0
    # Several Walker shells, "i:T/P/F@alt_km" joined by "," (e.g. "53:1000/25/1@550, 70:500/10/1@570"):
    # with constellation="walker", they replace walker_planes / walker_phasing / alt_km / inclination_deg,
    # and n_satellites must be their total. Episode orbits are the first shell's.
    walker_shells: str | None = None
    # Targets.
    target_rate_per_hour: float | None = None
    target_rate_range_per_hour: tuple[float, float] = (100.0, 1000.0)
    # The target generator: "uniform" (the paper), "cities", "land", "hotspots", or a
    # tipcue.mission.scenario.TargetGenerator, (rng, context) -> Targets (or "module:name" naming one:
    # the providers below take that form too, as --env-option does).
    targets: object = "uniform"
    # The named distribution's options, (name, value) pairs: priority ("uniform", "constant",
    # ("constant", p), ("beta", a, b)), rate_profile ("module:name" of rate(t_s) per hour; the rate is
    # then its majorant), and each distribution's own (cities: offset_km, min_population; hotspots:
    # event_rate_per_hour, radius_km, burst_duration_s).
    target_options: tuple = ()
    # The imaging opportunities: None (the geometric access windows) or an OpportunityFilter,
    # (windows, targets, context) -> AccessWindows (tipcue.mission.scenario).
    imaging_opportunities: object = None
    # Communication.
    comm: str = "free"  # "free" (the paper), "none", "range" (range_km and line of sight), "los", "ground"
    comm_period_s: float = 50.0
    comm_range_km: float | None = None  # range: required; los: optional
    comm_los_margin_km: float = 100.0  # range, los: the link's segment clears the Earth by this much
    comm_relay_hops: int | None = 1  # range, los: news relayed over up to this many links (None: unlimited)
    comm_loss_probability: float = 0.0  # each link of each broadcast lost with this probability (seeded)
    comm_hop_latency_s: float = 0.0  # range, los: each relayed hop delays the news by this much
    # comm="ground": news goes down at a contact with a ground station (elevation >= the mask) and up
    # to the others at their next contact after ground_delay_s; ground_stations None: the default
    # network (tipcue.mission.links.DEFAULT_GROUND_STATIONS), or a tuple of GroundStation.
    ground_min_elevation_deg: float = 10.0
    ground_delay_s: float = 0.0
    ground_stations: tuple | None = None
    # Who hears whom at each broadcast: None (the comm mode's own) or a CommLinks,
    # (context, broadcast_times_s, r_eci_m) -> bool [B, S, S] (tipcue.mission.scenario; comm free or range).
    comm_links: object = None
    # Episode and interface.
    episode_orbits: float = 15.0
    n_obs_targets: int = 32
    # "paper" (Table 1, 12 + 7N floats), the opt-in "plus" (+ 4 + N: see tipcue.env.observation) or an
    # ObservationBuilder class whose features follow Table 1 (tipcue.env.observing; or "module:name").
    observation: object = "paper"
    epoch_utc: _dt.datetime = DEFAULT_EPOCH_UTC
    seed: int | None = None
    observe_all: bool = False  # refresh busy agents' observations at every step too
    knowledge: str = "scan"  # "scan" (the paper) or "oracle": every target is known to all at appearance
    log_knowledge: bool = False  # record when each satellite learned each target (sim.communication_audit())
    # None, "rgb_array" (render() draws the instant now), "rgb_array_list" (render() returns the
    # frames drawn every render_interval_s of simulated time since the last render() or reset()) or
    # "human" (those frames shown in a window as the episode plays; needs a display).
    render_mode: str | None = None
    render_interval_s: float = 30.0
    # Instruments.
    min_elevation_deg: float = 58.0
    # Daylight: an optical image needs the Sun this high above the target's horizon [deg] (None: off,
    # the paper; typical 10): the access windows are clipped to daylight (tipcue.mission.sun).
    daylight_min_sun_elevation_deg: float | None = None
    scan_radius_km: float = 500.0
    scan_warmup_s: float = 45.0
    scan_active_s: float = 90.0
    scan_processing_s: float = 45.0
    scan_nadir_tolerance_deg: float = 3.0
    # Dynamics.
    initial_attitude: str = "random"  # "random" (BSK-RL's) or "nadir" (boresight on nadir, tracking)
    initial_wheel_speed_max_rpm: float = 1500.0
    randomize_geometry: bool = True  # per-episode epoch, RAAN and argument-of-latitude offsets
    j2: bool = True
    drag: DragModel | None = dataclasses.field(default_factory=DragModel)  # BSK-RL's atmosphere; None: off
    # Flight software: a profile, and overrides of any of its settings (None: the profile's); the
    # command lines and EnvConfig.from_options take them flat too (servo_P=30, attitude_profile=...).
    attitude: AttitudeSettings = dataclasses.field(default_factory=AttitudeSettings)

    def __post_init__(self):
        if self.constellation not in CONSTELLATIONS:
            raise ValueError(f"EnvConfig.constellation must be one of {CONSTELLATIONS}, got {self.constellation!r}")
        _limited(self, "n_satellites")
        _real(self.alt_km, "alt_km", _constellations.MIN_ALTITUDE_KM, _constellations.MAX_ALTITUDE_KM, unit="km")
        if self.inclination_deg is not None:
            _real(self.inclination_deg, "inclination_deg", 0.0, 180.0, unit="deg")
        _real(self.string_spacing_deg, "string_spacing_deg", 0.0, 360.0, low_open=True, unit="deg")
        _int(self.walker_planes, "walker_planes", 1)
        _int(self.walker_phasing, "walker_phasing", 0)
        if self.walker_shells is not None:
            if self.constellation != "walker":
                raise ValueError(f"EnvConfig.walker_shells needs constellation='walker', got {self.constellation!r}")
            try:
                shells = _constellations.parse_walker_shells(self.walker_shells)
            except ValueError as exc:
                raise ValueError(f"EnvConfig.walker_shells: {exc}") from None
            total = sum(shell[1] for shell in shells)
            if total != self.n_satellites:
                raise ValueError(f"EnvConfig.walker_shells {self.walker_shells!r} hold {total} satellites; "
                                 f"n_satellites must be that total, got {self.n_satellites}")  # fmt: skip
        lo_hi = self.target_rate_range_per_hour
        if not (isinstance(lo_hi, tuple) and len(lo_hi) == 2):
            raise ValueError(f"EnvConfig.target_rate_range_per_hour must be a (low, high) tuple, got {lo_hi!r}")
        _real(lo_hi[0], "target_rate_range_per_hour[0]", 0.0, 1e5, low_open=True, unit="targets/h")
        _real(lo_hi[1], "target_rate_range_per_hour[1]", lo_hi[0], 1e5, unit="targets/h")
        if self.target_rate_per_hour is not None:
            _limited(self, "target_rate_per_hour")
        if self.comm not in COMM_MODES:
            raise ValueError(f"EnvConfig.comm must be one of {COMM_MODES}, got {self.comm!r}")
        try:
            self.comm_config  # validates the communication fields once, here
        except ValueError as exc:
            raise ValueError(f"EnvConfig: {exc}") from None
        target_generator(self.targets, self.target_options)  # a name, a "module:name" or a callable
        if self.imaging_opportunities is not None and not callable(resolve(self.imaging_opportunities,
                                                                           "imaging_opportunities")):
            raise ValueError(
                "EnvConfig.imaging_opportunities must be None or an OpportunityFilter (a callable (windows, targets, "
                f"context) -> AccessWindows), got {type(self.imaging_opportunities).__name__}"
            )
        if self.comm_links is not None:
            if not callable(resolve(self.comm_links, "comm_links")):
                raise ValueError(
                    "EnvConfig.comm_links must be None or a CommLinks (a callable (context, broadcast_times_s, "
                    f"r_eci_m) -> bool [B, S, S]), got {type(self.comm_links).__name__}"
                )
            if self.comm == "none":
                raise ValueError("EnvConfig.comm_links needs broadcasts: comm 'free' or 'range', not 'none'")
        _limited(self, "episode_orbits")
        _limited(self, "n_obs_targets")
        builder_class(self.observation)  # "paper", "plus", "module:name" or an ObservationBuilder class
        try:
            check_epoch(self.epoch_utc)
        except ValueError as exc:
            raise ValueError(f"EnvConfig.epoch_utc: {exc}") from None
        if self.seed is not None:
            _limited(self, "seed")
        if not isinstance(self.log_knowledge, bool):
            raise ValueError(f"EnvConfig.log_knowledge must be a bool, got {self.log_knowledge!r}")
        if not isinstance(self.observe_all, bool):
            raise ValueError(f"EnvConfig.observe_all must be a bool, got {self.observe_all!r}")
        if self.knowledge not in KNOWLEDGE_MODES:
            raise ValueError(f"EnvConfig.knowledge must be one of {KNOWLEDGE_MODES}, got {self.knowledge!r}")
        if self.render_mode not in RENDER_MODES:
            raise ValueError(f"EnvConfig.render_mode must be one of {RENDER_MODES}, got {self.render_mode!r}")
        _real(self.min_elevation_deg, "min_elevation_deg", 0.0, 90.0, low_open=True, unit="deg")
        if self.daylight_min_sun_elevation_deg is not None:
            _real(self.daylight_min_sun_elevation_deg, "daylight_min_sun_elevation_deg (None: no daylight constraint)",
                  -90.0, 90.0, unit="deg")  # fmt: skip
        _real(self.scan_radius_km, "scan_radius_km", 0.0, 5000.0, low_open=True, unit="km")
        _real(self.scan_warmup_s, "scan_warmup_s", 0.0, 3600.0, unit="s")
        _real(self.scan_active_s, "scan_active_s", 0.0, 3600.0, low_open=True, unit="s")
        _real(self.scan_processing_s, "scan_processing_s", 0.0, 3600.0, unit="s")
        _real(self.scan_nadir_tolerance_deg, "scan_nadir_tolerance_deg", 0.0, 90.0, low_open=True, unit="deg")
        if self.initial_attitude not in INITIAL_ATTITUDES:
            raise ValueError(
                f"EnvConfig.initial_attitude must be one of {INITIAL_ATTITUDES}, got {self.initial_attitude!r}"
            )
        _real(self.initial_wheel_speed_max_rpm, "initial_wheel_speed_max_rpm", 0.0, 6000.0, unit="rpm")
        if not isinstance(self.randomize_geometry, bool):
            raise ValueError(f"EnvConfig.randomize_geometry must be a bool, got {self.randomize_geometry!r}")
        if not isinstance(self.attitude, AttitudeSettings):
            raise ValueError(
                f"EnvConfig.attitude must be a tipcue.attitude.AttitudeSettings, got {type(self.attitude).__name__}"
            )
        try:
            tc = self.attitude_config.control_period_s  # validates every attitude field once, here
        except ValueError as exc:
            raise ValueError(f"EnvConfig (attitude settings): {exc}") from None
        _real(self.render_interval_s, "render_interval_s", 0.0, 86400.0, low_open=True, unit="s")
        names = ("scan_warmup_s", "scan_active_s", "scan_processing_s", "render_interval_s")
        for name in names + (("comm_period_s",) if self.comm != "none" else ()):
            control_steps(getattr(self, name), tc, name)
        if not isinstance(self.j2, bool):
            raise ValueError(f"EnvConfig.j2 must be a bool, got {self.j2!r}")
        if self.drag is not None and not isinstance(self.drag, DragModel):
            raise ValueError(f"EnvConfig.drag must be None or a tipcue.orbit.DragModel, got {self.drag!r}")
        # Geometry errors (string wrap, Walker divisibility) surface here, not at reset.
        self.build_constellation()

    @classmethod
    def from_options(cls, **options) -> "EnvConfig":
        """An EnvConfig from field values, the attitude settings also flat (``servo_P=30``,
        ``attitude_profile="bsk-rl-defaults"``: :data:`tipcue.attitude.profiles.FLAT_ATTITUDE_KEYS`),
        as the command lines' ``--env-option`` gives them."""
        return cls(**fold_attitude_options(options))

    def replace(self, **options) -> "EnvConfig":
        """A copy with ``options`` changed (the attitude settings also flat, on this config's)."""
        return dataclasses.replace(self, **fold_attitude_options(options, self.attitude))

    @property
    def attitude_profile(self) -> str:
        return self.attitude.profile

    @property
    def attitude_config(self) -> AttitudeConfig:
        """The flight software: the attitude profile with this config's overrides."""
        return self.attitude.config()

    @property
    def comm_config(self) -> CommConfig:
        return CommConfig(self.comm, self.comm_period_s, self.comm_range_km, self.comm_los_margin_km,
                          self.comm_relay_hops, self.comm_loss_probability, self.comm_hop_latency_s,
                          self.ground_delay_s, self.ground_min_elevation_deg, self.ground_stations)  # fmt: skip

    @property
    def obs_size(self) -> int:
        return observation_layout(self).size

    def build_constellation(self) -> _constellations.Constellation:
        inc = self.inclination_deg if self.inclination_deg is not None else DEFAULT_INCLINATION_DEG[self.constellation]
        try:
            if self.constellation == "ring":
                return _constellations.ring(self.n_satellites, alt_km=self.alt_km, inclination_deg=inc)
            if self.constellation == "string":
                return _constellations.string(
                    self.n_satellites, spacing_deg=self.string_spacing_deg, alt_km=self.alt_km, inclination_deg=inc
                )
            if self.walker_shells is not None:
                return _constellations.walker_shells(self.walker_shells)
            return _constellations.walker(self.n_satellites, self.walker_planes, self.walker_phasing, inc, self.alt_km)
        except ValueError as exc:
            raise ValueError(f"EnvConfig ({self.constellation}): {exc}") from None
