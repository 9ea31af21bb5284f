"""Offscreen rendering of tipcue's satellites and constellations (a layer above the environment).

* ``env.render()`` (``render_mode="rgb_array"``): frames of the environment now, from MuJoCo's
  offscreen renderer (:class:`EnvRenderer`; what it draws: ``env.render_options``).
* :class:`SceneRenderer`: the satellites over the textured Earth from a chase camera or each
  satellite's boresight camera, posed from a :class:`SceneState`.
* :func:`render_slew`: the movie of a satellite slewing from nadir to a target and imaging it
  (``tipcue render``).
* :func:`constellation_figure` / :func:`save_constellation_figure`: the Figure-1 picture of a
  constellation (matplotlib): ground tracks, targets unknown / known / imaged, satellites scanning
  or imaging, at any time of an episode.

Importing this package applies the OpenGL backend rule of :mod:`tipcue.render.gl` (EGL, else
OSMesa; ``MUJOCO_GL`` written only while ``mujoco`` is not imported yet) and nothing else: no
context, no model and no texture exists before a renderer is made. Lower layers never import it.
"""

from __future__ import annotations

from .gl import DEBIAN_PACKAGES, GLBackendError, backend_reason, gl_backend

try:  # choose before anything imports mujoco, where possible; errors surface when rendering
    gl_backend()
except GLBackendError:
    pass

_LAZY = {
    "SceneRenderer": "scene",
    "SceneState": "scene",
    "EARTH_SCALE": "scene",
    "build_scene_model": "scene",
    "satellite_colors": "scene",
    "sun_direction_eci": "scene",
    "EnvRenderer": "env_view",
    "scene_state": "env_view",
    "render_slew": "slew",
    "SlewMovie": "slew",
    "write_video": "video",
    "RecordVideo": "record",
    "constellation_figure": "figure",
    "save_constellation_figure": "figure",
}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        module = importlib.import_module(f".{_LAZY[name]}", __name__)
        return getattr(module, name)
    raise AttributeError(f"module 'tipcue.render' has no attribute {name!r}")


__all__ = ["DEBIAN_PACKAGES", "GLBackendError", "backend_reason", "gl_backend", *_LAZY]
