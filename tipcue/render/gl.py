"""Headless OpenGL for MuJoCo's offscreen renderer: choosing the backend and creating contexts.

The rule (why it is this way: MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is first imported,
and PyOpenGL fixes its platform, ``PYOPENGL_PLATFORM``, when ``OpenGL.platform`` is first loaded;
tipcue's lower layers import ``mujoco`` as soon as the environment is imported, so an environment
variable set later cannot steer ``mujoco.Renderer``):

1. ``MUJOCO_GL`` set by the user to ``egl``, ``osmesa`` or ``glfw``: that backend, no fallback
   (an error if it does not work).
2. Otherwise, if PyOpenGL already loaded its platform in this process (``egl`` or ``osmesa``):
   that one (PyOpenGL cannot switch platforms inside one process).
3. Otherwise: **EGL** if it can initialize a device display (probed with ``ctypes``, without
   loading PyOpenGL, so that a failed probe leaves the fallback open), else **OSMesa** if
   ``libOSMesa`` loads, else :class:`GLBackendError` naming the Debian packages to install.

:func:`gl_backend` applies the rule once per process. Where ``mujoco`` has not been imported yet
it also writes the choice to ``os.environ["MUJOCO_GL"]`` (and ``PYOPENGL_PLATFORM``), so that
``mujoco.Renderer`` and child processes use it too; where ``mujoco`` was imported first it
leaves the variables alone. Either way tipcue's renderer does not depend on what ``mujoco``
chose at import: it creates its own context of the chosen backend (``mujoco.egl.GLContext`` or
``mujoco.osmesa.GLContext``) and drives MuJoCo's ``mjr_*`` functions on it. Importing
:mod:`tipcue.render` applies the rule; nothing here creates a context until a renderer is made.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys

BACKENDS = ("egl", "osmesa", "glfw")

#: Debian packages each headless backend needs (the set-up installs both).
DEBIAN_PACKAGES = {
    "egl": ("libegl1", "libopengl0", "libgl1-mesa-dri"),
    "osmesa": ("libosmesa6",),
}

_EGL_PLATFORM_DEVICE_EXT = 0x313F
_EGL_TRUE = 1

_chosen: str | None = None
_reason: str = ""


class GLBackendError(RuntimeError):
    """No OpenGL backend usable for headless rendering (or the one asked for does not work)."""


def install_hint() -> str:
    egl = " ".join(DEBIAN_PACKAGES["egl"])
    osm = " ".join(DEBIAN_PACKAGES["osmesa"])
    return (
        f"install the Debian packages for EGL ({egl}) or OSMesa ({osm}), e.g. "
        f"`apt-get install {egl} {osm}`; or set MUJOCO_GL=egl|osmesa|glfw to pick one"
    )


def _load(names):
    for name in names:
        try:
            return ctypes.CDLL(name)
        except OSError:
            continue
    return None


def probe_egl() -> tuple[bool, str]:
    """Can EGL initialize a device display (what ``mujoco.egl`` needs)? Uses ``ctypes`` only."""
    lib = _load(["libEGL.so.1", ctypes.util.find_library("EGL") or "libEGL.so"])
    if lib is None:
        return False, "libEGL.so.1 not found"
    if _load(["libOpenGL.so.0", ctypes.util.find_library("OpenGL") or "libOpenGL.so"]) is None:
        return False, "libOpenGL.so.0 not found"
    get_proc = lib.eglGetProcAddress
    get_proc.restype = ctypes.c_void_p
    get_proc.argtypes = [ctypes.c_char_p]
    q_addr = get_proc(b"eglQueryDevicesEXT")
    d_addr = get_proc(b"eglGetPlatformDisplayEXT")
    if not q_addr or not d_addr:
        return False, "EGL lacks EGL_EXT_device_enumeration / EGL_EXT_platform_device"
    query_type = ctypes.CFUNCTYPE(
        ctypes.c_uint, ctypes.c_int, ctypes.POINTER(ctypes.c_void_p), ctypes.POINTER(ctypes.c_int)
    )
    query = query_type(q_addr)
    get_display = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_uint, ctypes.c_void_p, ctypes.c_void_p)(d_addr)
    devices = (ctypes.c_void_p * 16)()
    count = ctypes.c_int(0)
    if query(16, devices, ctypes.byref(count)) != _EGL_TRUE or count.value < 1:
        return False, "EGL found no device"
    initialize = lib.eglInitialize
    initialize.restype = ctypes.c_uint
    initialize.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
    terminate = lib.eglTerminate
    terminate.argtypes = [ctypes.c_void_p]
    for i in range(count.value):
        display = get_display(_EGL_PLATFORM_DEVICE_EXT, devices[i], None)
        if display and initialize(display, None, None) == _EGL_TRUE:
            terminate(display)
            return True, f"EGL device {i} of {count.value} initializes"
    return False, "no EGL device display initializes (missing driver? libgl1-mesa-dri provides the CPU one)"


def probe_osmesa() -> tuple[bool, str]:
    """Does ``libOSMesa`` load (what ``mujoco.osmesa`` needs)? Uses ``ctypes`` only."""
    lib = _load(["libOSMesa.so.8", "libOSMesa.so.6", ctypes.util.find_library("OSMesa") or "libOSMesa.so"])
    if lib is None:
        return False, "libOSMesa not found"
    if not hasattr(lib, "OSMesaCreateContextExt"):
        return False, "libOSMesa lacks OSMesaCreateContextExt"
    return True, "libOSMesa loads"


def _pyopengl_platform() -> str | None:
    """The platform PyOpenGL already loaded in this process, if any."""
    if "OpenGL.platform" not in sys.modules:
        return None
    name = (os.environ.get("PYOPENGL_PLATFORM") or "").lower()
    if name:
        return name
    plat = getattr(sys.modules["OpenGL.platform"], "PLATFORM", None)
    cls = type(plat).__name__.lower() if plat is not None else ""
    for known in ("egl", "osmesa", "glx"):
        if known in cls:
            return known
    return cls or None


def gl_backend() -> str:
    """The OpenGL backend tipcue renders with (``"egl"``, ``"osmesa"`` or ``"glfw"``), chosen once
    per process by the rule in this module's docstring; raises :class:`GLBackendError` if none works."""
    global _chosen, _reason
    if _chosen is not None:
        return _chosen
    asked = (os.environ.get("MUJOCO_GL") or "").strip().lower()
    if asked in ("glx",):
        asked = "glfw"
    if asked:
        if asked not in BACKENDS:
            raise GLBackendError(f"MUJOCO_GL={asked!r} is not one tipcue renders with; use one of {BACKENDS}")
        _chosen, _reason = asked, "MUJOCO_GL set by the user"
    else:
        loaded = _pyopengl_platform()
        if loaded is not None:
            if loaded not in ("egl", "osmesa"):
                raise GLBackendError(
                    f"PyOpenGL was already loaded with platform {loaded!r} in this process, which is not headless; "
                    "import tipcue.render (or set MUJOCO_GL=egl) before anything imports OpenGL"
                )
            _chosen, _reason = loaded, "PyOpenGL already loaded with this platform"
        else:
            ok_egl, why_egl = probe_egl()
            if ok_egl:
                _chosen, _reason = "egl", why_egl
            else:
                ok_osm, why_osm = probe_osmesa()
                if not ok_osm:
                    raise GLBackendError(
                        f"no headless OpenGL backend for MuJoCo: EGL: {why_egl}; OSMesa: {why_osm}. {install_hint()}"
                    )
                _chosen, _reason = "osmesa", f"EGL unusable ({why_egl}); {why_osm}"
        if "mujoco" not in sys.modules:
            os.environ["MUJOCO_GL"] = _chosen
    if _chosen in ("egl", "osmesa") and "OpenGL.platform" not in sys.modules:
        os.environ.setdefault("PYOPENGL_PLATFORM", _chosen)
    return _chosen


def backend_reason() -> str:
    """Why :func:`gl_backend` chose what it chose ("" before it ran)."""
    return _reason


def create_context(width: int, height: int):
    """A new OpenGL context (made current) of the chosen backend, for an offscreen framebuffer of
    at most ``width`` x ``height`` pixels. Raises :class:`GLBackendError` with the packages to install."""
    backend = gl_backend()
    try:
        if backend == "egl":
            from mujoco.egl import GLContext
        elif backend == "osmesa":
            from mujoco.osmesa import GLContext
        else:
            from mujoco.glfw import GLContext
        ctx = GLContext(int(width), int(height))
        ctx.make_current()
    except GLBackendError:
        raise
    except Exception as exc:  # ImportError, RuntimeError, OpenGL errors: all mean the same to the user
        raise GLBackendError(
            f"could not create a {backend} OpenGL context ({type(exc).__name__}: {exc}); {install_hint()}"
        ) from exc
    return ctx
