"""Frames of a running tip-and-cue environment: :class:`EnvRenderer` (behind ``env.render()``).

:func:`scene_state` reads the environment's simulation (``env.sim``) without changing it: time,
Earth rotation angle, the satellites' positions (ephemeris), attitudes and wheel angles (the
attitude simulation), the targets that have appeared and their status (unknown to everyone,
known to some satellite, imaged: the reward ledger), what each satellite is doing (its scan, or
the target it is slewing to / imaging) and the images taken at this very instant.
"""

from __future__ import annotations

import numpy as np

from tipcue.checks import Limits
from tipcue.env.actions import ActionKind
from tipcue.orbit.constants import OMEGA_EARTH_RAD_S

from . import scene as _scene
from .compose import compose_frame

#: What ``env.render()`` draws unless ``env.render_options`` says otherwise.
#: Frame width and height [px] (tipcue render's --width / --height too).
FRAME_SIZE_LIMITS = Limits(16, 4096, integer=True)

DEFAULT_OPTIONS = {
    "camera": "chase",  # "chase", "boresight" or "both" (chase with the boresight view inset)
    "sat": 0,  # which satellite the cameras follow
    "width": 640,
    "height": 480,
    "markers": True,  # targets, boresight lines, scan circles
}


def _sim_of(env_or_sim):
    sim = getattr(env_or_sim, "sim", env_or_sim)
    if not hasattr(sim, "attitude") or not hasattr(sim, "ephemeris"):
        raise ValueError(f"expected a tipcue environment or its simulation, got {type(env_or_sim).__name__}")
    if not hasattr(sim, "targets"):
        raise RuntimeError("the environment has not been reset: call env.reset() before rendering")
    return sim


def target_status(sim, outcomes=None) -> np.ndarray:
    """Status of every target now [T] (``UNSEEN`` / ``UNKNOWN`` / ``KNOWN`` / ``IMAGED``), from
    ``outcomes`` (``sim.target_outcomes()``, read once by the caller that also needs it)."""
    out = outcomes if outcomes is not None else sim.target_outcomes()
    status = np.full(out.imaged.shape, _scene.UNKNOWN, dtype=np.int8)
    status[out.known_by_any] = _scene.KNOWN
    status[out.imaged] = _scene.IMAGED
    status[out.appear_time_s > sim.t_s] = _scene.UNSEEN
    return status


def images_now(sim) -> dict[int, int]:
    """``{satellite: target}`` of the images taken at the current instant."""
    return sim.log.images_at(sim.t_s)


def scene_state(env_or_sim, qpos: np.ndarray) -> _scene.SceneState:
    """The :class:`~tipcue.render.scene.SceneState` of an environment now. ``qpos`` is the attitude
    state (see :meth:`EnvRenderer.render`, which fills it with ``AttitudeSim.copy_state_to``)."""
    sim = _sim_of(env_or_sim)
    t = sim.t_s
    r, v = sim.ephemeris.at(t)
    n = sim.n_satellites
    actions = sim.actions
    kind = np.asarray(actions.kind)
    # The renderer's activity codes are ActionKind's; a masked action shows as idle.
    activity = np.where(kind == ActionKind.MASKED, _scene.IDLE, kind).astype(np.int8)
    image_target = np.where(actions.imaging(), actions.target, -1).astype(np.intp)
    imaging = np.zeros(n, dtype=bool)
    for s, j in images_now(sim).items():
        imaging[s] = True
        image_target[s] = j
        activity[s] = _scene.IMAGE
    cfg = sim.config
    scanning = actions.scan_active(sim.k)
    outcomes = sim.target_outcomes()
    return _scene.SceneState(
        t_s=t,
        theta_rad=sim.theta0_rad + OMEGA_EARTH_RAD_S * t,
        r_eci_m=r,
        v_eci_m_s=v,
        qpos=np.asarray(qpos, dtype=float),
        targets_ecef_m=sim.targets.r_ecef_m,
        target_status=target_status(sim, outcomes),
        target_imager=outcomes.first_imager,
        image_target=image_target,
        activity=activity,
        imaging=imaging,
        scanning=scanning,
        sun_eci=_scene.sun_direction_eci(sim.epoch_utc, t),
        scan_radius_m=float(cfg.scan_radius_km) * 1e3,
    )


class EnvRenderer:
    """Renders an environment's current state; made by the env on its first ``render()`` call.

    ``options`` (see :data:`DEFAULT_OPTIONS`): ``camera`` ``"chase"`` | ``"boresight"`` | ``"both"``,
    ``sat``, ``width``, ``height``, ``markers``. The OpenGL context is created on the first frame,
    at the size asked for; smaller frames later reuse it, a larger one makes a new one.
    """

    def __init__(self, env, options: dict | None = None):
        self.env = env
        self.options = dict(DEFAULT_OPTIONS)
        self.options.update(options or {})
        self._renderer: _scene.SceneRenderer | None = None

    def _check(self, opts) -> None:
        cam = opts["camera"]
        if cam not in ("chase", "boresight", "both"):
            raise ValueError(f"render_options['camera'] must be 'chase', 'boresight' or 'both', got {cam!r}")
        for key in ("width", "height"):
            FRAME_SIZE_LIMITS.check(opts[key], f"render_options[{key!r}]")

    def render(self, options: dict | None = None) -> np.ndarray:
        """One ``uint8 [height, width, 3]`` frame of the environment now."""
        opts = dict(self.options)
        opts.update(getattr(self.env, "render_options", None) or {})
        opts.update(options or {})
        self._check(opts)
        sim = _sim_of(self.env)
        size = (int(opts["width"]), int(opts["height"]))
        rend = self._renderer
        if rend is None or size[0] > rend.width or size[1] > rend.height:
            # One context serves every frame size up to its own (smaller frames are viewports).
            big = size if rend is None else (max(size[0], rend.width), max(size[1], rend.height))
            self.close()
            rend = self._renderer = _scene.SceneRenderer(sim.n_satellites, *big)
        sat = int(opts["sat"])
        if not 0 <= sat < sim.n_satellites:
            raise ValueError(f"render_options['sat'] must be in [0, {sim.n_satellites - 1}], got {opts['sat']!r}")
        sim.attitude.copy_state_to(rend.model, rend.data)
        state = scene_state(sim, rend.data.qpos.copy())
        rend.pose(state)
        if opts["camera"] == "both":
            return compose_frame(rend, sat, size[0], size[1], markers=bool(opts["markers"]))
        return rend.render(None, opts["camera"], sat, width=size[0], height=size[1], markers=bool(opts["markers"]))

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
