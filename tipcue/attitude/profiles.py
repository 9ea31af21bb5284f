"""Named flight-software profiles and the flat attitude settings the environment exposes.

Two profiles (:data:`ATTITUDE_PROFILES`):

``"paper"`` (the default everywhere)
    The paper's system parameters: "the defaults given in BSK-RL, other than those specified in
    reference [11]". Reference [11] (and BSK-RL's ``examples/multiagent_envs.ipynb`` by the same
    author) sets ``u_max = 0.4`` N m, ``omega_max = 0.087`` rad/s, ``K1 = 0.25``, ``K3 = 3``,
    ``servo_P = 150 / 5 = 30``, ``servo_Ki = 5``, ``imageAttErrorRequirement = 0.01`` and
    ``imageRateErrorRequirement = 0.01`` rad/s.
``"bsk-rl-defaults"``
    BSK-RL 1.3.8's own satellite defaults: ``u_max = 0.2`` N m, ``omega_max = 3`` deg/s,
    ``servo_P = 150``, ``servo_Ki = 5``, attitude tolerance 0.01 and no rate tolerance.

Both derive the servo's integral limit as BSK-RL does (``2 / Ki * 0.1``), pass ``u_max`` to the
wheels (the MuJoCo motors' ``ctrlrange`` and the flight software's torque limit) and run the
flight software every 1 s with RK4 at 1 s.

:data:`ATTITUDE_FIELDS` are the flat names (``servo_P``, ``steering_omega_max_rad_s``, ...) under
which every attitude setting can be overridden, from ``EnvConfig``, the command lines and
``train/ppo.py --env-option``.
"""

from __future__ import annotations

import dataclasses
import math

from .control import ControllerGains
from .config import AttitudeConfig

#: Flat override name -> (where, attribute): ``"config"`` is :class:`AttitudeConfig`, ``"gains"``
#: is :class:`ControllerGains`.
ATTITUDE_FIELDS: dict[str, tuple[str, str]] = {
    "control_period_s": ("config", "control_period_s"),
    "physics_step_s": ("config", "physics_step_s"),
    "settle_tolerance_mrp": ("config", "settle_tolerance_mrp"),
    "settle_rate_tolerance_rad_s": ("config", "settle_rate_tolerance_rad_s"),
    "wheel_max_torque_N_m": ("config", "wheel_max_torque_N_m"),
    "wheel_max_speed_rpm": ("config", "wheel_max_speed_rpm"),
    "fsw_inertia_B_kg_m2": ("config", "fsw_inertia_B_kg_m2"),
    "attitude_backend": ("config", "backend"),
    "shard_satellites": ("config", "shard_satellites"),
    "physics_threads": ("config", "physics_threads"),
    "steering_K1": ("gains", "K1"),
    "steering_K3": ("gains", "K3"),
    "steering_omega_max_rad_s": ("gains", "omega_max_rad_s"),
    "servo_P": ("gains", "P"),
    "servo_Ki": ("gains", "Ki"),
    "servo_integral_limit": ("gains", "integral_limit"),
    "steering_feedforward": ("gains", "feedforward"),
}

#: Each profile's values, by flat name; fields not named take :class:`AttitudeConfig`'s and
#: :class:`ControllerGains`'s defaults (which are the paper's).
ATTITUDE_PROFILES: dict[str, dict] = {
    "paper": {
        "wheel_max_torque_N_m": 0.4,
        "steering_omega_max_rad_s": 0.087,
        "steering_K1": 0.25,
        "steering_K3": 3.0,
        "servo_P": 30.0,
        "servo_Ki": 5.0,
        "settle_tolerance_mrp": 0.01,
        "settle_rate_tolerance_rad_s": 0.01,
    },
    "bsk-rl-defaults": {
        "wheel_max_torque_N_m": 0.2,
        "steering_omega_max_rad_s": math.radians(3.0),
        "steering_K1": 0.25,
        "steering_K3": 3.0,
        "servo_P": 150.0,
        "servo_Ki": 5.0,
        "settle_tolerance_mrp": 0.01,
        "settle_rate_tolerance_rad_s": math.inf,
    },
}

DEFAULT_PROFILE = "paper"


def attitude_config(profile: str = DEFAULT_PROFILE, **overrides) -> AttitudeConfig:
    """The :class:`AttitudeConfig` of ``profile`` with flat ``overrides`` (:data:`ATTITUDE_FIELDS`).

    ``None`` values are ignored (they mean "from the profile"). Overriding ``servo_Ki`` without
    ``servo_integral_limit`` re-derives the limit BSK-RL's way. Unknown names or bad values raise
    ``ValueError``.
    """
    if profile not in ATTITUDE_PROFILES:
        raise ValueError(f"attitude profile must be one of {tuple(ATTITUDE_PROFILES)}, got {profile!r}")
    unknown = sorted(set(overrides) - set(ATTITUDE_FIELDS))
    if unknown:
        raise ValueError(f"unknown attitude settings {unknown}; the settings are {sorted(ATTITUDE_FIELDS)}")
    values = {**ATTITUDE_PROFILES[profile], **{k: v for k, v in overrides.items() if v is not None}}
    config_kw: dict = {}
    gains_kw: dict = {}
    for name, value in values.items():
        where, attr = ATTITUDE_FIELDS[name]
        if name == "fsw_inertia_B_kg_m2" and value is not None:
            value = tuple(value)
        (config_kw if where == "config" else gains_kw)[attr] = value
    try:
        return AttitudeConfig(gains=ControllerGains(**gains_kw), **config_kw)
    except ValueError as exc:
        given = ", ".join(f"{k}={v!r}" for k, v in overrides.items() if v is not None)
        raise ValueError(f"{exc} (profile {profile!r}{'; settings given: ' + given if given else ''})") from None



@dataclasses.dataclass(frozen=True)
class AttitudeSettings:
    """The flight software an environment runs (``EnvConfig.attitude``): a profile
    (:data:`ATTITUDE_PROFILES`) and overrides of any of its settings, under the flat names of
    :data:`ATTITUDE_FIELDS` (``None``: the profile's value). :meth:`config` builds (and validates) the
    :class:`AttitudeConfig`."""

    profile: str = DEFAULT_PROFILE
    control_period_s: float | None = None  # flight-software period Tc [s] (profiles: 1)
    physics_step_s: float | None = None  # MuJoCo RK4 step [s] (profiles: 1)
    settle_tolerance_mrp: float | None = None  # imaging: |sigma_BR| <= this (profiles: 0.01)
    settle_rate_tolerance_rad_s: float | None = None  # imaging: |omega_BR| <= this (paper 0.01; inf: none)
    wheel_max_torque_N_m: float | None = None  # u_max (paper 0.4, bsk-rl-defaults 0.2)
    wheel_max_speed_rpm: float | None = None  # (6000)
    steering_K1: float | None = None  # (0.25)
    steering_K3: float | None = None  # (3.0)
    steering_omega_max_rad_s: float | None = None  # (paper 0.087, bsk-rl-defaults 3 deg/s)
    servo_P: float | None = None  # (paper 30, bsk-rl-defaults 150)
    servo_Ki: float | None = None  # (5)
    servo_integral_limit: float | None = None  # (None: BSK-RL's 2 / Ki * 0.1)
    steering_feedforward: bool | None = None  # (True)
    fsw_inertia_B_kg_m2: tuple[float, float, float] | None = None  # (None: the bus's hub inertia)
    attitude_backend: str | None = None  # ("auto")
    shard_satellites: int | None = None  # satellites per MuJoCo model (250); the cost, never the result
    physics_threads: int | None = None  # threads stepping the shards (all from 200 satellites on, else 1)

    def __post_init__(self):
        if self.profile not in ATTITUDE_PROFILES:
            raise ValueError(f"attitude profile (AttitudeSettings.profile; flat: attitude_profile) must be one of "
                             f"{tuple(ATTITUDE_PROFILES)}, got {self.profile!r}")  # fmt: skip
        if self.fsw_inertia_B_kg_m2 is not None and not isinstance(self.fsw_inertia_B_kg_m2, tuple):
            object.__setattr__(self, "fsw_inertia_B_kg_m2", tuple(self.fsw_inertia_B_kg_m2))

    def overrides(self) -> dict:
        """The settings given (not ``None``), by flat name."""
        return {name: getattr(self, name) for name in ATTITUDE_FIELDS if getattr(self, name) is not None}

    def config(self) -> AttitudeConfig:
        """The :class:`AttitudeConfig`: the profile with the overrides (``ValueError`` on a bad value)."""
        return attitude_config(self.profile, **self.overrides())


#: The flat names under which the command lines (``--env-option``, ``--attitude-profile``) and
#: ``EnvConfig.from_options`` take the attitude settings: ``attitude_profile`` and :data:`ATTITUDE_FIELDS`.
FLAT_ATTITUDE_KEYS = ("attitude_profile", *ATTITUDE_FIELDS)


def fold_attitude_options(options: dict, base: AttitudeSettings | None = None) -> dict:
    """``options`` with its flat attitude keys (:data:`FLAT_ATTITUDE_KEYS`) folded into one
    ``attitude`` :class:`AttitudeSettings` (on ``base``, or on an ``attitude`` given in ``options``)."""
    flat = {k: options[k] for k in FLAT_ATTITUDE_KEYS if k in options}
    if not flat:
        return dict(options)
    out = {k: v for k, v in options.items() if k not in flat}
    settings = out.get("attitude", base if base is not None else AttitudeSettings())
    if not isinstance(settings, AttitudeSettings):
        raise ValueError(f"EnvConfig.attitude must be an AttitudeSettings, got {type(settings).__name__}")
    if "attitude_profile" in flat:
        flat["profile"] = flat.pop("attitude_profile")
    out["attitude"] = dataclasses.replace(settings, **flat)
    return out
