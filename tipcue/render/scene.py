"""The render model (satellites + Earth + chase camera) and :class:`SceneRenderer`.

One frame is described by a :class:`SceneState` (time, Earth rotation angle, satellite positions,
attitudes and wheel angles, targets and their status, what each satellite is doing); the renderer
poses the render model from it and draws with MuJoCo's offscreen renderer (``mjr_render`` into the
offscreen framebuffer of a headless context, see :mod:`tipcue.render.gl`).

Cameras: ``"chase"`` (behind and above a satellite, up = local vertical, framing the satellite, the
Earth's limb and, when it has one, its target) and ``"boresight"`` (the satellite's own
``sat{i}/boresight_cam``, looking along +z body: what the imager sees). Both exist for every
satellite: pass ``sat=i``.

Markers are drawn as scene decorations each frame (not model geoms, so that 20,000 targets cost
nothing to compile): flat discs on the ground (targets that have appeared and are above the
camera's horizon: unknown grey, known white, imaged in the imaging satellite's colour; a
satellite's current image target magenta and larger), the boresight line from each instrument to
the ground (red while slewing, green while an image is taken), and the 500 km scan circle of a
scanning satellite.
"""

from __future__ import annotations

import atexit
import dataclasses
import datetime as _dt
import math
import weakref

import mujoco
import numpy as np

from tipcue.assets import model_path
from tipcue.attitude.model import check_layout
from tipcue.env.actions import ActionKind
from tipcue.orbit.constants import R_EARTH_M
from tipcue.orbit.frames import cross

from .gl import create_context

#: Scene metres per metre for the Earth and the orbits (the satellites are drawn at true size).
EARTH_SCALE = 1e-3
EARTH_TEXTURE = "earth_bluemarble_2048.png"
#: UV-sphere resolution of the Earth mesh: the facets lie at most R (1 - cos(pi / 120)) = 2.2 km
#: inside the sphere, which the markers clear.
EARTH_MESH_SLICES = 120

# Target status codes (SceneState.target_status).
UNSEEN, UNKNOWN, KNOWN, IMAGED = -1, 0, 1, 2
# Satellite activity codes (SceneState.activity): the env's action kinds.
IDLE, SCAN, IMAGE = int(ActionKind.IDLE), int(ActionKind.SCAN), int(ActionKind.IMAGE)

#: Colours (RGBA).
COLOR_UNKNOWN = (0.55, 0.55, 0.55, 1.0)
COLOR_KNOWN = (1.0, 1.0, 1.0, 1.0)
COLOR_TARGET = (1.0, 0.0, 1.0, 1.0)  # a satellite's current image target (magenta)
COLOR_RAY = (1.0, 0.15, 0.1, 1.0)
COLOR_RAY_IMAGING = (0.1, 1.0, 0.2, 1.0)
COLOR_SCAN = (0.2, 0.9, 1.0, 1.0)

#: Ground marker radii [m] (true size on the ground).
TARGET_RADIUS_M = 9_000.0
CURRENT_TARGET_RADIUS_M = 14_000.0


_LINE = int(mujoco.mjtGeom.mjGEOM_LINE)
_ZERO3 = np.zeros(3)
_EYE9 = np.eye(3).reshape(-1)
#: Satellites farther than this from the camera get no boresight line or scan circle [scene m].
DECORATION_RANGE = 4000.0
_RING_PHI = np.linspace(0.0, 2 * np.pi, 37)


def satellite_colors(n: int) -> np.ndarray:
    """One distinct RGBA colour per satellite ([n, 4]); the same as the constellation figure's."""
    base = np.array(
        [
            (0.12, 0.47, 0.71), (1.0, 0.50, 0.05), (0.17, 0.63, 0.17), (0.84, 0.15, 0.16),
            (0.58, 0.40, 0.74), (0.55, 0.34, 0.29), (0.89, 0.47, 0.76), (0.74, 0.74, 0.13),
            (0.09, 0.75, 0.81), (0.99, 0.75, 0.44),
        ]
    )  # fmt: skip  (matplotlib's tab10 without its grey)
    rgb = base[np.arange(n) % len(base)]
    return np.hstack([rgb, np.ones((n, 1))])


def sun_direction_eci(epoch_utc: _dt.datetime, t_s: float = 0.0) -> np.ndarray:
    """Unit vector to the Sun in ECI (equatorial, mean equinox of date) at ``epoch + t_s``.

    The Astronomical Almanac's low-precision formula (0.01 deg from 1950 to 2050), good enough for
    lighting a picture."""
    j2000 = _dt.datetime(2000, 1, 1, 12, tzinfo=_dt.timezone.utc)
    n = ((epoch_utc - j2000).total_seconds() + float(t_s)) / 86400.0
    mean_lon = math.radians((280.460 + 0.9856474 * n) % 360.0)
    anomaly = math.radians((357.528 + 0.9856003 * n) % 360.0)
    ecl_lon = mean_lon + math.radians(1.915) * math.sin(anomaly) + math.radians(0.020) * math.sin(2 * anomaly)
    obliquity = math.radians(23.439 - 4.0e-7 * n)
    return np.array(
        [math.cos(ecl_lon), math.cos(obliquity) * math.sin(ecl_lon), math.sin(obliquity) * math.sin(ecl_lon)]
    )


@dataclasses.dataclass
class SceneState:
    """Everything one frame shows. Arrays over satellites [S, ...] and targets [T, ...].

    ``qpos`` is the attitude layer's state vector (``AttitudeSim`` layout: per satellite the bus
    quaternion ``q_BN`` and three wheel angles); ``target_status`` uses ``UNSEEN`` (not appeared:
    not drawn), ``UNKNOWN``, ``KNOWN``, ``IMAGED``; ``target_imager`` the satellite that took the
    first image (for its colour, -1 if none); ``image_target`` each satellite's current image target
    (-1: none); ``activity`` ``IDLE`` / ``SCAN`` / ``IMAGE``; ``imaging`` True at an instant where the
    satellite takes its image; ``scanning`` True while its scan is recording (drawn as the circle of
    ``scan_radius_m`` around its sub-satellite point); ``sun_eci`` the unit vector to the Sun (None:
    the scene's default light direction).
    """

    t_s: float
    theta_rad: float
    r_eci_m: np.ndarray
    v_eci_m_s: np.ndarray
    qpos: np.ndarray
    targets_ecef_m: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))
    target_status: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, dtype=np.int8))
    target_imager: np.ndarray | None = None
    image_target: np.ndarray | None = None
    activity: np.ndarray | None = None
    imaging: np.ndarray | None = None
    scanning: np.ndarray | None = None
    sun_eci: np.ndarray | None = None
    scan_radius_m: float = 500_000.0

    @property
    def n_satellites(self) -> int:
        return int(np.shape(self.r_eci_m)[0])


# ----------------------------------------------------------------------------- the model
def _earth_mesh(spec: mujoco.MjSpec, radius: float, slices: int) -> None:
    """A UV sphere in ECEF axes with equirectangular texture coordinates (u east from lon -180,
    v south from the north pole), seam vertices duplicated."""
    n_lat, n_lon = slices // 2, slices
    lat = np.pi / 2 - np.pi * np.arange(n_lat + 1) / n_lat  # north to south
    lon = -np.pi + 2 * np.pi * np.arange(n_lon + 1) / n_lon
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    vert = radius * np.stack([np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)], axis=-1)
    u, v = np.meshgrid(np.arange(n_lon + 1) / n_lon, np.arange(n_lat + 1) / n_lat)
    tex = np.stack([u, v], axis=-1)
    idx = np.arange((n_lat + 1) * (n_lon + 1)).reshape(n_lat + 1, n_lon + 1)
    a, b = idx[:-1, :-1], idx[:-1, 1:]  # row i (north)
    c, d = idx[1:, :-1], idx[1:, 1:]  # row i + 1 (south)
    # Counter-clockwise seen from outside: north-west, south-west, south-east / north-west, south-east, north-east.
    t1 = np.stack([a, c, d], axis=-1)[1:]  # the north-pole row's first triangles are degenerate
    t2 = np.stack([a, d, b], axis=-1)[:-1]  # the south-pole row's second ones too
    faces = np.concatenate([t1.reshape(-1, 3), t2.reshape(-1, 3)])
    mesh = spec.add_mesh(name="earth")
    mesh.uservert = vert.reshape(-1).tolist()
    mesh.usertexcoord = tex.reshape(-1).tolist()
    mesh.userface = faces.reshape(-1).astype(int).tolist()
    mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL


def build_scene_model(
    n_satellites: int,
    *,
    width: int = 640,
    height: int = 480,
    earth_slices: int = EARTH_MESH_SLICES,
    satellite_xml=None,
) -> mujoco.MjModel:
    """Compile the render model: ``models/scene.xml`` (Earth, chase camera, lights) with
    ``n_satellites`` copies of the satellite MJCF attached as ``sat{i}/``, in the state layout of
    the physics model (checked with :func:`tipcue.attitude.model.check_layout`). Never stepped."""
    spec = mujoco.MjSpec.from_file(str(model_path("scene.xml")))
    spec.visual.global_.offwidth = int(width)
    spec.visual.global_.offheight = int(height)
    _earth_mesh(spec, R_EARTH_M * EARTH_SCALE, int(earth_slices))
    spec.body("earth").add_geom(
        name="earth", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="earth", material="earth",
        contype=0, conaffinity=0, group=0, mass=1.0,
    )  # fmt: skip
    xml = str(satellite_xml if satellite_xml is not None else model_path("satellite.xml"))
    # The satellites' options (never used: this model is not stepped), so that attaching them
    # does not warn about conflicts.
    opt = spec.option
    opt.timestep = 1.0
    opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    opt.gravity = [0.0, 0.0, 0.0]
    opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    for i in range(int(n_satellites)):
        child = mujoco.MjSpec.from_file(xml)
        frame = spec.worldbody.add_frame(pos=[0.0, 0.0, 0.0])
        spec.attach(child, prefix=f"sat{i}/", frame=frame)
    model = spec.compile()
    check_layout(model, int(n_satellites))
    return model


# ----------------------------------------------------------------------------- the renderer
_LIVE: "weakref.WeakSet[SceneRenderer]" = weakref.WeakSet()
_atexit_registered = False


def _close_all() -> None:
    """Free live renderers at exit, before the GL backends tear down (EGL terminates its display
    in an atexit handler registered when the first context was made: this one runs before it)."""
    for r in list(_LIVE):
        try:
            r.close()
        except Exception:
            pass


def _look_quat(cam_pos: np.ndarray, look_at: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Quaternion of a MuJoCo camera frame at ``cam_pos`` looking at ``look_at`` (cameras look
    along their -z, with +y up)."""
    z = cam_pos - look_at
    z = z / np.linalg.norm(z)
    x = np.cross(up, z)
    if np.linalg.norm(x) < 1e-9:
        x = np.cross([1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0], z)
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.column_stack([x, y, z]).reshape(-1))
    return q


def _rotz(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _basis_z(n: np.ndarray) -> np.ndarray:
    """Rotation matrices [..., 3, 3] whose third column is the unit vector ``n`` [..., 3]."""
    n = np.asarray(n, dtype=float)
    shape = n.shape
    n = n.reshape(-1, 3)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    x = cross(helper, n)
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    y = cross(n, x)
    return np.stack([x, y, n], axis=-1).reshape(shape + (3,))


class SceneRenderer:
    """Offscreen renderer of S satellites over the textured Earth.

    Creating one creates the OpenGL context, uploads the model (meshes, the Earth texture) and
    allocates the scene; nothing of that happens before. Frames are ``uint8`` arrays
    ``[height, width, 3]``; :meth:`render` may be asked for any size up to the one given here.

    Parameters
    ----------
    n_satellites : int
    width, height : int
        Largest frame size [px].
    chase_distance_m : float
        Chase camera distance from its satellite [scene m = true m at the satellite].
    chase_elevation_deg : float
        Chase camera height above the satellite's local horizontal, seen from the satellite.
    max_markers : int
        At most this many ground targets are drawn per frame (the nearest first).
    """

    def __init__(
        self,
        n_satellites: int,
        width: int = 640,
        height: int = 480,
        *,
        chase_distance_m: float = 7.0,
        chase_elevation_deg: float = 40.0,
        max_markers: int = 4000,
    ):
        self.n_satellites = int(n_satellites)
        self.width, self.height = int(width), int(height)
        self.chase_distance_m = float(chase_distance_m)
        self.chase_elevation_rad = math.radians(chase_elevation_deg)
        self.max_markers = int(max_markers)
        self.model = build_scene_model(self.n_satellites, width=self.width, height=self.height)
        m = self.model
        self.data = mujoco.MjData(m)
        B, C = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_CAMERA
        self._bus = np.array([mujoco.mj_name2id(m, B, f"sat{i}/bus") for i in range(self.n_satellites)])
        self._earth_mocap = m.body_mocapid[mujoco.mj_name2id(m, B, "earth")]
        self._chase_mocap = m.body_mocapid[mujoco.mj_name2id(m, B, "chase")]
        self._chase_cam = mujoco.mj_name2id(m, C, "chase")
        self._bore_cam = np.array(
            [mujoco.mj_name2id(m, C, f"sat{i}/boresight_cam") for i in range(self.n_satellites)]
        )
        self._sun_light = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_LIGHT, "sun")
        root = m.body_rootid[m.geom_bodyid]
        self._geom_sat = np.full(m.ngeom, -1, dtype=np.int64)
        for i, b in enumerate(self._bus):
            self._geom_sat[root == b] = i
        self._instrument_tip_B = np.array([0.0, 0.0, 0.99])  # the boresight site
        self.colors = satellite_colors(self.n_satellites)
        self._ctx = None
        self._mjr = None
        self._scene = mujoco.MjvScene(m, maxgeom=m.ngeom + self.max_markers + 64 * self.n_satellites + 64)
        self._option = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._ctx = create_context(self.width, self.height)
        global _atexit_registered
        if not _atexit_registered:
            atexit.register(_close_all)
            _atexit_registered = True
        _LIVE.add(self)
        self._mjr = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_100.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._mjr)
        self.frames_rendered = 0

    # ------------------------------------------------------------------ posing
    def pose(self, state: SceneState) -> None:
        """Pose the render model from ``state`` (positions, attitudes, wheels, Earth, Sun)."""
        m, d = self.model, self.data
        S = self.n_satellites
        if state.n_satellites != S:
            raise ValueError(f"the state holds {state.n_satellites} satellites, the renderer {S}")
        self._state = state
        m.body_pos[self._bus] = np.asarray(state.r_eci_m, dtype=float) * EARTH_SCALE
        d.qpos[:] = np.asarray(state.qpos, dtype=float)
        d.qvel[:] = 0.0
        th = float(state.theta_rad)
        d.mocap_quat[self._earth_mocap] = [math.cos(th / 2), 0.0, 0.0, math.sin(th / 2)]
        d.mocap_pos[self._earth_mocap] = 0.0
        if state.sun_eci is not None:
            m.light_dir[self._sun_light] = -np.asarray(state.sun_eci, dtype=float)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_camlight(m, d)

    def _chase_pose(self, sat: int) -> tuple[np.ndarray, np.ndarray]:
        st = self._state
        p = np.asarray(st.r_eci_m[sat], dtype=float) * EARTH_SCALE
        up = p / np.linalg.norm(p)
        # Look over the satellite towards its target if it has one, else along its velocity.
        # The view is tilted from the satellite towards the target (or nadir) so that both show.
        ahead = np.asarray(st.v_eci_m_s[sat], dtype=float)
        toward = -up
        tgt = -1 if st.image_target is None else int(st.image_target[sat])
        if tgt >= 0:
            to_t = self._target_world(np.asarray(st.targets_ecef_m[tgt])[None])[0] - p
            toward = to_t / np.linalg.norm(to_t)
            horiz = to_t - np.dot(to_t, up) * up
            if np.linalg.norm(horiz) > 1e-3 * np.linalg.norm(to_t):
                ahead = horiz
        ahead = ahead - np.dot(ahead, up) * up
        ahead = ahead / np.linalg.norm(ahead)
        side = np.cross(up, ahead)
        e = self.chase_elevation_rad
        offset = -math.cos(e) * ahead + math.sin(e) * up + 0.25 * side
        cam = p + self.chase_distance_m * offset / np.linalg.norm(offset)
        look_at = p + (0.45 if tgt >= 0 else 0.25) * self.chase_distance_m * toward
        return cam, _look_quat(cam, look_at, up)

    def _target_world(self, r_ecef_m: np.ndarray) -> np.ndarray:
        return (np.asarray(r_ecef_m, dtype=float) @ _rotz(float(self._state.theta_rad)).T) * EARTH_SCALE

    # ------------------------------------------------------------------ decorations
    def _add(self, type_, size, pos, mat, rgba, emission=0.6):
        scn = self._scene
        if scn.ngeom >= scn.maxgeom:
            return None
        g = scn.geoms[scn.ngeom]
        mujoco.mjv_initGeom(g, int(type_), np.asarray(size, float), np.asarray(pos, float),
                            np.asarray(mat, float).reshape(-1), np.asarray(rgba, np.float32))  # fmt: skip
        g.objtype = int(mujoco.mjtObj.mjOBJ_UNKNOWN)
        g.objid = -1
        g.emission = emission
        g.specular = 0.0
        g.shininess = 0.0
        g.reflectance = 0.0
        g.category = mujoco.mjtCatBit.mjCAT_DECOR
        g.segid = scn.ngeom
        scn.ngeom += 1
        return g

    def _add_line(self, a, b, rgba, width=2.0):
        scn = self._scene
        if scn.ngeom >= scn.maxgeom:
            return
        g = scn.geoms[scn.ngeom]
        mujoco.mjv_initGeom(g, _LINE, _ZERO3, _ZERO3, _EYE9, np.asarray(rgba, np.float32))
        mujoco.mjv_connector(g, _LINE, float(width), np.asarray(a, float), np.asarray(b, float))
        g.objtype = int(mujoco.mjtObj.mjOBJ_UNKNOWN)
        g.objid = -1
        g.emission = 1.0
        g.category = mujoco.mjtCatBit.mjCAT_DECOR
        g.segid = scn.ngeom
        scn.ngeom += 1

    def _decorate(self, cam_pos: np.ndarray, own: int = -1) -> None:
        st = self._state
        S = self.n_satellites
        R = R_EARTH_M * EARTH_SCALE
        image_target = st.image_target if st.image_target is not None else np.full(S, -1)
        current = {int(j) for j in np.asarray(image_target) if j >= 0}
        # Targets above the camera's horizon, nearest first.
        T = np.shape(st.targets_ecef_m)[0]
        if T and self.max_markers > 0:
            status = np.asarray(st.target_status)
            drawn = np.flatnonzero(status >= UNKNOWN)
            if drawn.size:
                u = self._target_world(np.asarray(st.targets_ecef_m)[drawn]) / R
                c = np.linalg.norm(cam_pos)
                cosang = u @ (cam_pos / c)
                visible = cosang > 0.995 * R / c
                drawn, u, cosang = drawn[visible], u[visible], cosang[visible]
                if drawn.size > self.max_markers:
                    keep = np.argpartition(-cosang, self.max_markers)[: self.max_markers]
                    drawn, u = drawn[keep], u[keep]
                mats = _basis_z(u)
                imager = st.target_imager
                for j, uj, mj in zip(drawn.tolist(), u, mats):
                    s = status[j]
                    if j in current:
                        continue  # drawn below, on top
                    if s == IMAGED:
                        k = int(imager[j]) if imager is not None and imager[j] >= 0 else 0
                        rgba = self.colors[k]
                    elif s == KNOWN:
                        rgba = COLOR_KNOWN
                    else:
                        rgba = COLOR_UNKNOWN
                    r = TARGET_RADIUS_M * EARTH_SCALE
                    g = self._add(mujoco.mjtGeom.mjGEOM_CYLINDER, [r, r, 0.3], uj * (R + 0.3), mj, rgba, 0.5)
                    if g is not None:
                        g.objid = j
        for j in sorted(current):
            uj = self._target_world(np.asarray(st.targets_ecef_m[j])[None])[0] / R
            r = CURRENT_TARGET_RADIUS_M * EARTH_SCALE
            g = self._add(mujoco.mjtGeom.mjGEOM_CYLINDER, [r, r, 0.4], uj * (R + 0.6), _basis_z(uj), COLOR_TARGET, 1.0)
            if g is not None:
                g.objid = j
        # Boresight lines and scan circles.
        xmat = self.data.xmat[self._bus].reshape(S, 3, 3)
        for s in range(S):
            p = self.data.xpos[self._bus[s]]
            if np.linalg.norm(p - cam_pos) > DECORATION_RANGE:
                continue
            b = xmat[s][:, 2]
            tip = p + xmat[s] @ self._instrument_tip_B
            # Ray-sphere: where the boresight meets the ground (or 1000 km out if it misses).
            pb = float(np.dot(tip, b))
            disc = pb * pb - (float(np.dot(tip, tip)) - R * R)
            dist = -pb - math.sqrt(disc) if disc >= 0 and -pb > 0 else 1000.0
            imaging = st.imaging is not None and bool(st.imaging[s])
            active = image_target[s] >= 0 or (st.activity is not None and st.activity[s] != IDLE)
            if active and s != own:
                self._add_line(tip, tip + dist * b, COLOR_RAY_IMAGING if imaging else COLOR_RAY, 2.5)
            if st.scanning is not None and st.scanning[s]:
                nadir = p / np.linalg.norm(p)
                basis = _basis_z(nadir)
                ang = float(st.scan_radius_m) / R_EARTH_M
                phi = _RING_PHI
                ring = (math.cos(ang) * nadir[None, :]
                        + math.sin(ang) * (np.cos(phi)[:, None] * basis[:, 0] + np.sin(phi)[:, None] * basis[:, 1]))
                ring *= R + 1.0
                for a, c in zip(ring[:-1], ring[1:]):
                    self._add_line(a, c, COLOR_SCAN, 2.0)

    # ------------------------------------------------------------------ rendering
    def render(
        self,
        state: SceneState | None = None,
        camera: str = "chase",
        sat: int = 0,
        *,
        width: int | None = None,
        height: int | None = None,
        markers: bool = True,
        segmentation: bool = False,
    ) -> np.ndarray:
        """One RGB frame ``uint8 [height, width, 3]`` of ``camera`` (``"chase"`` or ``"boresight"``)
        of satellite ``sat``; ``state`` poses the scene first (else the last pose is used).

        ``segmentation=True`` returns instead ``int32 [height, width, 2]``: per pixel the object id
        and type (``mujoco.mjtObj``) drawn there, ``(-1, -1)`` for the background; model geoms are
        ``(geom id, mjOBJ_GEOM)`` (see :meth:`satellite_mask`), ground markers ``(target index,
        mjOBJ_UNKNOWN)``, lines and circles ``(-1, mjOBJ_UNKNOWN)``."""
        if self._mjr is None:
            raise RuntimeError("this renderer was closed")
        if state is not None:
            self.pose(state)
        if not hasattr(self, "_state"):
            raise RuntimeError("nothing to render: pass a SceneState")
        if not 0 <= int(sat) < self.n_satellites:
            raise ValueError(f"sat must be in [0, {self.n_satellites - 1}], got {sat!r}")
        w = self.width if width is None else int(width)
        h = self.height if height is None else int(height)
        if not (0 < w <= self.width and 0 < h <= self.height):
            raise ValueError(f"frame size must be within {self.width} x {self.height}, got {w} x {h}")
        m, d = self.model, self.data
        if camera == "chase":
            cam_pos, quat = self._chase_pose(int(sat))
            d.mocap_pos[self._chase_mocap] = cam_pos
            d.mocap_quat[self._chase_mocap] = quat
            mujoco.mj_kinematics(m, d)
            mujoco.mj_camlight(m, d)
            self._camera.fixedcamid = self._chase_cam
        elif camera == "boresight":
            self._camera.fixedcamid = int(self._bore_cam[sat])
            cam_pos = d.cam_xpos[self._bore_cam[sat]].copy()
        else:
            raise ValueError(f"camera must be 'chase' or 'boresight', got {camera!r}")
        opt = self._option
        # The imager sees the ground, not its own satellite's sites.
        opt.sitegroup[:] = 0 if camera == "boresight" else 1
        opt.sitegroup[3:] = 0
        mujoco.mjv_updateScene(m, d, opt, None, self._camera, mujoco.mjtCatBit.mjCAT_ALL.value, self._scene)
        if markers:
            self._decorate(cam_pos, own=int(sat) if camera == "boresight" else -1)
        rect = mujoco.MjrRect(0, 0, w, h)
        self._ctx.make_current()
        scn = self._scene
        flags = (mujoco.mjtRndFlag.mjRND_SEGMENT, mujoco.mjtRndFlag.mjRND_IDCOLOR)
        for f in flags:
            scn.flags[f] = 1 if segmentation else 0
        mujoco.mjr_render(rect, scn, self._mjr)
        rgb = np.empty((h, w, 3), dtype=np.uint8)
        mujoco.mjr_readPixels(rgb, None, rect, self._mjr)
        rgb = np.flipud(rgb)
        self.frames_rendered += 1
        if not segmentation:
            return np.ascontiguousarray(rgb)
        for f in flags:
            scn.flags[f] = 0
        seg = rgb[..., 0].astype(np.int64) + (rgb[..., 1].astype(np.int64) << 8) + (rgb[..., 2].astype(np.int64) << 16)
        table = np.full((scn.ngeom + 2, 2), -1, dtype=np.int32)
        for i in range(scn.ngeom):
            g = scn.geoms[i]
            if 0 <= g.segid < scn.ngeom + 1:
                table[g.segid + 1] = (g.objid, g.objtype)
        return table[np.clip(seg, 0, scn.ngeom + 1)]

    def satellite_mask(self, segmentation: np.ndarray, sat: int) -> np.ndarray:
        """Pixels [H, W] (bool) of a segmentation frame that show satellite ``sat`` (any of its geoms)."""
        seg = np.asarray(segmentation)
        geom = mujoco.mjtObj.mjOBJ_GEOM
        ids = np.where(seg[..., 1] == int(geom), seg[..., 0], -1)
        owner = np.append(self._geom_sat, -1)
        return owner[np.where(ids >= 0, ids, len(owner) - 1)] == int(sat)

    def close(self) -> None:
        """Free the OpenGL context and MuJoCo's render context."""
        if self._mjr is not None:
            if self._ctx is not None:
                self._ctx.make_current()
            self._mjr.free()
            self._mjr = None
        if self._ctx is not None:
            self._ctx.free()
            self._ctx = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
