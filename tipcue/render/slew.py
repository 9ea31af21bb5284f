"""The slew movie: one satellite, pointing at nadir, slews to a ground target and images it.

The same physics and flight software as the environment (:class:`tipcue.attitude.AttitudeSim` on a
:mod:`tipcue.orbit` ephemeris, 1 s control period): the satellite starts settled on nadir with its
wheels spinning, is commanded to the target at ``slew_start_s`` and takes the image at the first
control instant at which it is settled (``|sigma_BR| <= 0.01``) and sees the target at elevation
>= 58 deg, as the environment does. One frame per control instant.

The wheels spin at hundreds to thousands of rpm; one frame per simulated second would alias that
into noise, so the movie turns the wheel marks at the true speed divided by ``wheel_slowdown``
(240: even 6000 rpm moves a mark by less than half a turn per frame; the sense and the changes of
speed during the slew read directly). ``wheel_slowdown=None`` draws the true angles.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from tipcue import orbit
from tipcue.attitude import AttitudeSim, dcm_to_mrp
from tipcue.attitude.config import RPM_TO_RAD_S
from tipcue.orbit.constants import OMEGA_EARTH_RAD_S, R_EARTH_M

from . import scene as _scene
from .compose import compose_frame, overlay_text

MIN_ELEVATION_DEG = 58.0


@dataclasses.dataclass(eq=False)
class SlewMovie:
    """Frames and facts of one slew movie (one row per frame / control instant)."""

    frames: list  # uint8 [H, W, 3] each
    t_s: np.ndarray  # [K]
    error_deg: np.ndarray  # [K] attitude error (boresight to desired direction; nadir, then target)
    elevation_deg: np.ndarray  # [K] the target's elevation angle of the satellite
    wheel_speed_rpm: np.ndarray  # [K, 3]
    slew_start_s: float
    image_time_s: float  # NaN if the image was never taken
    image_frame: int  # index into frames, -1 if never
    target_lat_deg: float
    target_lon_deg: float
    initial_off_nadir_deg: float
    states: list = dataclasses.field(default_factory=list)  # the SceneState of every frame (to re-render)

    @property
    def slew_duration_s(self) -> float:
        return self.image_time_s - self.slew_start_s

    def summary(self) -> dict:
        return {
            "frames": len(self.frames),
            "slew_start_s": self.slew_start_s,
            "image_time_s": self.image_time_s,
            "slew_to_image_s": self.slew_duration_s,
            "initial_off_nadir_deg": round(self.initial_off_nadir_deg, 2),
            "target_lat_deg": round(self.target_lat_deg, 3),
            "target_lon_deg": round(self.target_lon_deg, 3),
            "error_at_image_deg": (
                round(float(self.error_deg[self.image_frame]), 3) if self.image_frame >= 0 else None
            ),
            "elevation_at_image_deg": (
                round(float(self.elevation_deg[self.image_frame]), 2) if self.image_frame >= 0 else None
            ),
        }


def nadir_state(r_eci_m: np.ndarray, v_eci_m_s: np.ndarray):
    """Attitude and body rate of a satellite settled on nadir: body z down, x along track.
    Returns ``(sigma_BN [3], omega_BN_B [3])``."""
    hn = orbit.hill_dcm(r_eci_m, v_eci_m_s)  # rows o_r, o_theta, o_h
    bn = np.stack([hn[1], -hn[2], -hn[0]])
    omega_hn = orbit.hill_angular_velocity_eci(r_eci_m, v_eci_m_s)
    return dcm_to_mrp(bn), bn @ omega_hn


def target_ahead(ephemeris, theta0_rad: float, t_s: float, cross_track_km: float, sat: int = 0) -> np.ndarray:
    """ECEF position [m] of the ground point that satellite ``sat`` passes over at ``t_s``, moved
    ``cross_track_km`` to the left of its track (negative: right)."""
    r, v = ephemeris.at(float(t_s))
    theta = theta0_rad + OMEGA_EARTH_RAD_S * float(t_s)
    u = r[sat] / np.linalg.norm(r[sat])
    h = np.cross(r[sat], v[sat])
    h /= np.linalg.norm(h)
    a = cross_track_km * 1e3 / R_EARTH_M
    u_eci = math.cos(a) * u + math.sin(a) * h
    return orbit.eci_to_ecef(u_eci * R_EARTH_M, theta)


def render_slew(
    *,
    width: int = 640,
    height: int = 480,
    slew_start_s: float = 400.0,
    target_lead_s: float = 110.0,
    cross_track_km: float = 180.0,
    wheel_speeds_rpm=(900.0, -700.0, 500.0),
    hold_before_s: int = 8,
    hold_after_s: int = 12,
    max_slew_s: int = 400,
    camera: str = "both",
    hud: bool = True,
    wheel_slowdown: float | None = 240.0,
    epoch_utc=None,
    renderer: _scene.SceneRenderer | None = None,
) -> SlewMovie:
    """Simulate and render the slew movie (see the module docstring).

    The satellite is a one-satellite ring (800 km, i = 90 deg); at ``slew_start_s`` (default 400 s
    after the epoch: over north-west Africa in daylight at the default epoch) it is commanded to the
    point it will pass over ``target_lead_s`` later, moved ``cross_track_km`` across its track.
    ``camera``: ``"both"`` (chase view with the imager's view inset), ``"chase"`` or ``"boresight"``.
    """
    if camera not in ("both", "chase", "boresight"):
        raise ValueError(f"camera must be 'both', 'chase' or 'boresight', got {camera!r}")
    for name, value in (("hold_before_s", hold_before_s), ("hold_after_s", hold_after_s), ("max_slew_s", max_slew_s)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
            raise ValueError(f"{name} must be an int >= 0 [s], got {value!r}")
    if not (math.isfinite(slew_start_s) and slew_start_s >= hold_before_s):
        raise ValueError(f"slew_start_s must be >= hold_before_s ({hold_before_s} s), got {slew_start_s!r}")
    epoch = epoch_utc if epoch_utc is not None else orbit.DEFAULT_EPOCH_UTC
    constellation = orbit.ring(1)
    t_begin = float(slew_start_s - hold_before_s)
    t_end = float(slew_start_s + max_slew_s + hold_after_s + 2)
    duration = max(t_end, slew_start_s + target_lead_s) + 60.0
    eph = orbit.Ephemeris.compute(*constellation.initial_state_eci(), duration_s=duration)
    theta0 = orbit.earth_rotation_angle_rad(epoch)
    sim = AttitudeSim(1, ephemeris=eph, theta0_rad=theta0)
    r0, v0 = eph.at(t_begin)
    sigma, omega = nadir_state(r0[0], v0[0])
    wheels = np.asarray(wheel_speeds_rpm, dtype=float).reshape(1, 3) * RPM_TO_RAD_S
    sim.reset(sigma[None], omega[None], wheels, t_s=t_begin)
    sim.point_nadir()
    target = target_ahead(eph, theta0, slew_start_s + target_lead_s, cross_track_km)
    t_lat, t_lon, _ = orbit.ecef_to_latlon(target)

    own = renderer is None
    rend = renderer if renderer is not None else _scene.SceneRenderer(1, width, height)
    frames, states, ts, errs, elevs, wspeeds = [], [], [], [], [], []
    display_wheels = None
    image_time, image_frame = math.nan, -1
    off_nadir0 = math.nan
    try:
        commanded = False
        while True:
            t = sim.t_s
            if not commanded and t >= slew_start_s - 1e-9:
                sim.point_at([0], target[None])
                commanded = True
            r, v = eph.at(t)
            theta = theta0 + OMEGA_EARTH_RAD_S * t
            r_ecef = orbit.eci_to_ecef(r[0], theta)
            elev = math.degrees(float(orbit.elevation_rad(r_ecef, target)))
            slewing = commanded
            err = float(sim.attitude_error_deg[0])
            if slewing and math.isnan(off_nadir0):
                los = target - r_ecef
                cos_off = float(np.dot(los, -r_ecef) / np.linalg.norm(los) / np.linalg.norm(r_ecef))
                off_nadir0 = math.degrees(math.acos(min(1.0, cos_off)))
            taking = (
                slewing and math.isnan(image_time) and t > slew_start_s and bool(sim.settled[0])
                and elev >= MIN_ELEVATION_DEG
            )  # fmt: skip
            if taking:
                image_time, image_frame = t, len(frames)
            # Pose: attitude from the simulation, the wheel marks slowed down.
            sim.copy_state_to(rend.model, rend.data)
            qpos = rend.data.qpos.copy()
            w = sim.wheel_speed_rad_s[0]
            if wheel_slowdown is not None:
                step = w * sim.config.control_period_s / wheel_slowdown
                display_wheels = np.zeros(3) if display_wheels is None else display_wheels + step
                qpos[4:7] = np.mod(display_wheels, 2 * math.pi)
            imaged = not math.isnan(image_time)
            state = _scene.SceneState(
                t_s=t,
                theta_rad=theta,
                r_eci_m=r,
                v_eci_m_s=v,
                qpos=qpos,
                targets_ecef_m=target[None],
                target_status=np.array([_scene.IMAGED if imaged and not taking else _scene.KNOWN], dtype=np.int8),
                target_imager=np.array([0 if imaged else -1]),
                image_target=np.array([0 if (slewing and (not imaged or taking)) else -1]),
                activity=np.array([_scene.IMAGE if slewing else _scene.SCAN]),
                imaging=np.array([taking]),
                scanning=np.array([not slewing]),
                sun_eci=_scene.sun_direction_eci(epoch, t),
            )
            rend.pose(state)
            if camera == "both":
                frame = compose_frame(rend, 0, width, height)
            else:
                frame = rend.render(None, camera, 0, width=width, height=height)
            if hud:
                if taking:
                    phase = "IMAGE TAKEN"
                else:
                    phase = "imaged" if imaged else ("slewing to target" if slewing else "nadir (scanning)")
                rpm = sim.wheel_speed_rpm[0]
                lines = [
                    f"t = {t - slew_start_s:+5.0f} s   {phase}",
                    f"pointing error {err:6.2f} deg   target elevation {elev:5.1f} deg",
                    "wheels " + " ".join(f"{x:+6.0f}" for x in rpm) + " rpm"
                    + (f" (marks {wheel_slowdown:g}x slower)" if wheel_slowdown else ""),
                ]
                frame = overlay_text(frame, lines)
            frames.append(frame)
            states.append(state)
            ts.append(t)
            errs.append(err)
            elevs.append(elev)
            wspeeds.append(sim.wheel_speed_rpm[0].copy())
            if imaged and t >= image_time + hold_after_s:
                break
            if not imaged and t >= slew_start_s + max_slew_s:
                break
            sim.advance(1)
    finally:
        if own:
            rend.close()
    return SlewMovie(
        frames=frames,
        t_s=np.asarray(ts),
        error_deg=np.asarray(errs),
        elevation_deg=np.asarray(elevs),
        wheel_speed_rpm=np.asarray(wspeeds),
        slew_start_s=float(slew_start_s),
        image_time_s=float(image_time),
        image_frame=int(image_frame),
        target_lat_deg=float(np.degrees(t_lat)),
        target_lon_deg=float(np.degrees(t_lon)),
        initial_off_nadir_deg=float(off_nadir0),
        states=states,
    )
