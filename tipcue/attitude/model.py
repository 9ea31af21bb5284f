"""The MuJoCo model of S satellites, assembled with ``mujoco.MjSpec`` from ``models/satellite.xml``.

All S satellites live in one ``MjModel``/``MjData`` so that one ``mj_step`` advances the whole
constellation. Satellite ``i``'s elements are prefixed ``sat{i}/`` (``sat{i}/bus``,
``sat{i}/wheel_x``, ...) and its state is contiguous:

* ``qpos[7 i : 7 i + 4]``: the bus quaternion ``q_BN`` (scalar first; MuJoCo's ``R(q) = [NB]``),
* ``qpos[7 i + 4 : 7 i + 7]``: wheel angles [rad],
* ``qvel[6 i : 6 i + 3]``: ``omega_BN_B`` [rad/s] (a ball joint's velocity is in the body frame),
* ``qvel[6 i + 3 : 6 i + 6]``: wheel speeds relative to the bus ``Omega`` [rad/s],
* ``ctrl[3 i : 3 i + 3]``: wheel motor torques [N m] (positive spins the wheel up about its
  axis and the bus the other way).

Physics models are built without visual elements (geoms, sites, cameras, materials): they cost
about 20 % of every step (kinematics of 11 geoms per satellite) and play no part in the dynamics.
A visual model with the identical state layout is built with ``visual=True`` for rendering.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import mujoco
import numpy as np

from tipcue.assets import model_path
from tipcue.checks import check_int, check_real

#: Distance between neighbouring satellites in the (render-only) world layout [m].
SATELLITE_SPACING_M = 4.0

WHEEL_NAMES = ("wheel_x", "wheel_y", "wheel_z")

#: MuJoCo features switched off. Contacts, constraints and gravity are off by design, auto-reset
#: so that a diverging state raises instead of silently resetting; springs, dampers, joint limits,
#: friction loss, equality constraints and sensors do not exist in the model, and switching their
#: (empty) computations off saves about 4 % of a step. Control clamping stays on: ``ctrlrange`` is
#: the wheels' physical torque limit.
DISABLED_FLAGS = (
    "mjDSBL_CONTACT",
    "mjDSBL_CONSTRAINT",
    "mjDSBL_GRAVITY",
    "mjDSBL_AUTORESET",
    "mjDSBL_SPRING",
    "mjDSBL_DAMPER",
    "mjDSBL_LIMIT",
    "mjDSBL_FRICTIONLOSS",
    "mjDSBL_EQUALITY",
    "mjDSBL_SENSOR",
)


@dataclasses.dataclass(frozen=True)
class SatelliteParameters:
    """Mass properties read from the MJCF (each satellite is identical).

    ``hub_inertia_B_kg_m2`` is the bus alone (Basilisk's hub ``ISCPntB_B`` excludes the wheels);
    each wheel adds ``wheel_spin_inertia_kg_m2`` about its axis and ``wheel_transverse_inertia_kg_m2``
    about the other two, so the total inertia about each body axis is
    ``hub + spin + 2 transverse``.
    """

    hub_inertia_B_kg_m2: tuple[float, float, float]
    wheel_spin_inertia_kg_m2: float
    wheel_transverse_inertia_kg_m2: float

    @property
    def total_inertia_B_kg_m2(self) -> np.ndarray:
        """Inertia of bus plus wheels about body axes [kg m^2] (diagonal)."""
        extra = self.wheel_spin_inertia_kg_m2 + 2.0 * self.wheel_transverse_inertia_kg_m2
        return np.asarray(self.hub_inertia_B_kg_m2) + extra


def _strip_visual(spec: mujoco.MjSpec) -> None:
    for group in (spec.geoms, spec.sites, spec.cameras, spec.lights, spec.materials, spec.textures):
        for element in list(group):
            spec.delete(element)


def build_model(
    n_satellites: int,
    *,
    physics_step_s: float = 1.0,
    wheel_max_torque_N_m: float = 0.4,
    visual: bool = False,
    xml_path: str | Path | None = None,
) -> mujoco.MjModel:
    """Compile one ``MjModel`` holding ``n_satellites`` copies of the satellite MJCF.

    Parameters
    ----------
    n_satellites : int
        S >= 1.
    physics_step_s : float
        MuJoCo time step [s] (RK4), > 0.
    wheel_max_torque_N_m : float
        The wheels' physical torque limit, written to each motor's ``ctrlrange`` [N m], > 0 (default
        the paper's 0.4; BSK-RL's default is 0.2).
    visual : bool
        Keep geoms, sites, cameras and materials (for rendering). The state layout is the same.
    xml_path : path, optional
        The satellite MJCF; default: tipcue's ``models/satellite.xml``.
    """
    n = check_int(n_satellites, "n_satellites", 1)
    physics_step_s = check_real(physics_step_s, "physics_step_s", 0.0, low_open=True, unit="s")
    wheel_max_torque_N_m = check_real(wheel_max_torque_N_m, "wheel_max_torque_N_m", 0.0, low_open=True, unit="N m")
    xml = str(xml_path if xml_path is not None else model_path("satellite.xml"))

    parent = mujoco.MjSpec.from_file(xml)
    parent.delete(parent.body("bus"))
    for actuator in list(parent.actuators):
        parent.delete(actuator)
    _strip_visual(parent)  # the parent keeps only options; each satellite brings its own assets
    for i in range(n):
        child = mujoco.MjSpec.from_file(xml)
        if not visual:
            _strip_visual(child)
        for actuator in child.actuators:
            actuator.ctrlrange = [-wheel_max_torque_N_m, wheel_max_torque_N_m]
            actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        frame = parent.worldbody.add_frame(pos=[SATELLITE_SPACING_M * i, 0.0, 0.0])
        parent.attach(child, prefix=f"sat{i}/", frame=frame)

    opt = parent.option
    opt.timestep = float(physics_step_s)
    opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    opt.gravity = [0.0, 0.0, 0.0]
    for bit in DISABLED_FLAGS:
        opt.disableflags |= int(getattr(mujoco.mjtDisableBit, bit))
    model = parent.compile()
    check_layout(model, n)
    return model


def _id(model, kind, name: str) -> int:
    i = mujoco.mj_name2id(model, kind, name)
    if i < 0:
        raise ValueError(f"the satellite model has no {kind.name[6:].lower()} named {name!r}")
    return i


def check_layout(model: mujoco.MjModel, n_satellites: int) -> None:
    """Raise ``ValueError`` unless the model has the contiguous per-satellite layout and options
    that tipcue.attitude relies on (see the module docstring)."""
    J = mujoco.mjtObj.mjOBJ_JOINT
    A = mujoco.mjtObj.mjOBJ_ACTUATOR
    if model.nq != 7 * n_satellites or model.nv != 6 * n_satellites or model.nu != 3 * n_satellites:
        raise ValueError(
            f"expected nq, nv, nu = {7 * n_satellites}, {6 * n_satellites}, {3 * n_satellites} for "
            f"{n_satellites} satellites (ball joint + 3 wheel hinges + 3 motors each), got "
            f"{model.nq}, {model.nv}, {model.nu}"
        )
    for i in range(n_satellites):
        ball = _id(model, J, f"sat{i}/attitude")
        if model.jnt_type[ball] != mujoco.mjtJoint.mjJNT_BALL:
            raise ValueError(f"sat{i}/attitude must be a ball joint")
        if model.jnt_qposadr[ball] != 7 * i or model.jnt_dofadr[ball] != 6 * i:
            raise ValueError(f"sat{i}'s state is not contiguous in qpos/qvel")
        for k, name in enumerate(WHEEL_NAMES):
            jid = _id(model, J, f"sat{i}/{name}")
            if model.jnt_type[jid] != mujoco.mjtJoint.mjJNT_HINGE:
                raise ValueError(f"sat{i}/{name} must be a hinge joint")
            if model.jnt_qposadr[jid] != 7 * i + 4 + k or model.jnt_dofadr[jid] != 6 * i + 3 + k:
                raise ValueError(f"sat{i}/{name} is not where expected in qpos/qvel")
            if not np.allclose(model.jnt_axis[jid], np.eye(3)[k]):
                raise ValueError(f"sat{i}/{name} must spin about body axis {'xyz'[k]}")
            aid = _id(model, A, f"sat{i}/{name}")
            if aid != 3 * i + k or model.actuator_trnid[aid, 0] != jid:
                raise ValueError(f"actuator sat{i}/{name} must drive joint sat{i}/{name} at ctrl[{3 * i + k}]")
    if model.opt.integrator != mujoco.mjtIntegrator.mjINT_RK4:
        raise ValueError("the model must use the RK4 integrator")
    if not model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_AUTORESET):
        raise ValueError("the model must disable auto-reset (a diverging state must raise, not reset)")


def satellite_parameters(model: mujoco.MjModel) -> SatelliteParameters:
    """Read the (identical) satellites' mass properties and check the wheel geometry.

    Raises ``ValueError`` if the bus's principal axes are not the body axes, if a wheel is not at
    the bus's centre of mass, or if the wheels differ.
    """
    B = mujoco.mjtObj.mjOBJ_BODY
    n = model.nu // 3
    bus = _id(model, B, "sat0/bus")
    if not np.allclose(model.body_iquat[bus], [1, 0, 0, 0]) or not np.allclose(model.body_ipos[bus], 0):
        raise ValueError("the bus's inertia must be diagonal in body axes, centred on the joint")
    hub = tuple(float(x) for x in model.body_inertia[bus])
    spins, transverse = [], []
    for i in range(n):
        bus_i = _id(model, B, f"sat{i}/bus")
        if not np.allclose(model.body_inertia[bus_i], hub):
            raise ValueError("all satellites must have the same bus inertia")
        for k, name in enumerate(WHEEL_NAMES):
            w = _id(model, B, f"sat{i}/{name}")
            if not (np.allclose(model.body_pos[w], 0) and np.allclose(model.body_ipos[w], 0)):
                raise ValueError(f"sat{i}/{name} must sit at the bus's centre of mass")
            if not np.allclose(model.body_iquat[w], [1, 0, 0, 0]) or not np.allclose(model.body_quat[w], [1, 0, 0, 0]):
                raise ValueError(f"sat{i}/{name}'s inertia must be diagonal in body axes")
            inertia = model.body_inertia[w]
            others = [inertia[j] for j in range(3) if j != k]
            if not np.isclose(others[0], others[1]):
                raise ValueError(f"sat{i}/{name} must be axisymmetric about its spin axis")
            spins.append(float(inertia[k]))
            transverse.append(float(others[0]))
    if not (np.allclose(spins, spins[0]) and np.allclose(transverse, transverse[0])):
        raise ValueError("all wheels must have the same inertia")
    return SatelliteParameters(hub, spins[0], transverse[0])
