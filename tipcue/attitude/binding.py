"""The MuJoCo side of :class:`tipcue.attitude.AttitudeSim`: its shards' models and data
(:mod:`tipcue.attitude.shards`), the raw addresses and array views the compiled stepping loop reads,
and the copies: pickling (MuJoCo's whole integration state, the models rebuilt from tipcue's XML) and
visual copies for rendering."""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

from . import _kernels as K
from .config import AttitudeConfig
from .model import build_model

#: MuJoCo state saved by a copy: all that ``mj_step`` reads (bit-for-bit continuation).
_MJ_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
#: Attributes bound to one process's MjModel / MjData: rebuilt on unpickling, never pickled.
_MUJOCO_BOUND = ("model", "data", "_shards", "_shard_arrays", "_m_address", "_d_address", "_mj_step_address",
                 "_loop_state")  # fmt: skip
#: The state views: MuJoCo's own arrays with one shard (rebuilt on unpickling), the constellation's
#: arrays (pickled) with several.
_STATE_VIEWS = ("_qpos", "_qvel", "_ctrl")


class Shard(NamedTuple):
    """One MuJoCo model and data stepping satellites ``first .. first + count - 1`` (their state at
    ``qpos[7 i]``, ``qvel[6 i]``, ``ctrl[3 i]`` of ``data`` for the shard's i-th satellite)."""

    model: mujoco.MjModel
    data: mujoco.MjData
    first: int
    count: int


def simulation_model(config: AttitudeConfig, n_satellites: int, xml_path=None, visual: bool = False) -> mujoco.MjModel:
    """The ``MjModel`` of ``n_satellites`` satellites with ``config``'s physics step and wheel torque
    limit (:func:`build_model`; ``visual``: with geoms, cameras and materials, the same state layout)."""
    return build_model(
        n_satellites,
        physics_step_s=config.physics_step_s,
        wheel_max_torque_N_m=config.wheel_max_torque_N_m,
        visual=visual,
        xml_path=xml_path,
    )


class MujocoBinding:
    """:class:`AttitudeSim`'s MuJoCo models and data, and their copies.

    The host sets ``config``, ``n_satellites``, ``_xml_path`` and ``shard_plan``; this part builds the
    shards (:meth:`_build_shards`: one compiled model per shard size, one data per shard), binds the
    views (:meth:`_bind_mujoco`), drops everything of :data:`_MUJOCO_BOUND` from a pickle and
    rebuilds it when unpickled. With one shard, ``model`` and ``data`` are its model and data (the
    whole constellation); with several they are ``None`` and :attr:`shards` holds them."""

    def _build_shards(self) -> None:
        plan = self.shard_plan
        models = {size: simulation_model(self.config, size, self._xml_path) for size in sorted(set(plan.sizes))}
        self._shards = tuple(Shard(models[size], mujoco.MjData(models[size]), first, size)
                             for first, size in zip(plan.first[:-1], plan.sizes))  # fmt: skip
        if len(self._shards) == 1:
            self.model, self.data = self._shards[0].model, self._shards[0].data
        else:
            self.model = self.data = None

    @property
    def shards(self) -> tuple[Shard, ...]:
        """The MuJoCo models and data that step the satellites (:class:`Shard`; one unless sharded)."""
        return self._shards

    def _bind_mujoco(self) -> None:
        """The raw addresses and array views of the shards' models and data the stepping loop uses."""
        self._mj_step_address = K.mj_step_address()
        n = self.n_satellites
        if len(self._shards) == 1:
            self._m_address = self.model._address
            self._d_address = self.data._address
            self._qpos, self._qvel, self._ctrl = self.data.qpos, self.data.qvel, self.data.ctrl
        else:
            self._m_address = self._d_address = 0
            if getattr(self, "_qpos", None) is None or self._qpos.shape != (7 * n,):
                self._qpos, self._qvel, self._ctrl = np.zeros(7 * n), np.zeros(6 * n), np.zeros(3 * n)
        plan = self.shard_plan
        address = lambda arrays: np.array([a.ctypes.data for a in arrays], dtype=np.int64)  # noqa: E731
        self._shard_arrays = (
            np.array([sh.model._address for sh in self._shards], dtype=np.int64),
            np.array([sh.data._address for sh in self._shards], dtype=np.int64),
            np.array(plan.first, dtype=np.int64),
            address(sh.data.qpos for sh in self._shards),
            address(sh.data.qvel for sh in self._shards),
            address(sh.data.ctrl for sh in self._shards),
            np.array(plan.groups, dtype=np.int64),
        )
        self._loop_state = None

    def _set_mujoco_time(self, t_s: float) -> None:
        for sh in self._shards:
            sh.data.time = t_s

    # ------------------------------------------------------------------ copies (pickle, deepcopy)
    def __getstate__(self) -> dict:
        """Everything but what is bound to this process's MuJoCo objects; each shard's whole MuJoCo
        integration state (time, qpos, qvel, act, ctrl, warm start, ...) as one array (``mj_getState``)."""
        bound = _MUJOCO_BOUND + (_STATE_VIEWS if len(self._shards) == 1 else ())
        state = {k: v for k, v in self.__dict__.items() if k not in bound}
        buffers = []
        for sh in self._shards:
            buf = np.empty(mujoco.mj_stateSize(sh.model, _MJ_STATE))
            mujoco.mj_getState(sh.model, sh.data, buf, _MJ_STATE)
            buffers.append(buf)
        state["_mj_state"] = buffers
        return state

    def __setstate__(self, state: dict) -> None:
        """Rebuild the MuJoCo models and data, restore their state, rebind the views: the copy steps
        on its own and continues exactly where the original was."""
        state = dict(state)
        buffers = state.pop("_mj_state")
        self.__dict__.update(state)
        self._build_shards()
        for sh, buf in zip(self._shards, buffers):
            mujoco.mj_setState(sh.model, sh.data, buf, _MJ_STATE)
        self._bind_mujoco()

    # ------------------------------------------------------------------ rendering support
    def make_visual(self):
        """A visual ``(MjModel, MjData)`` of the same satellites (geoms, cameras, materials) holding
        the current state; refresh it later with :meth:`copy_state_to`."""
        model = simulation_model(self.config, self.n_satellites, self._xml_path, visual=True)
        data = mujoco.MjData(model)
        self.copy_state_to(model, data)
        return model, data

    def copy_state_to(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Copy the state into another model's data of the same layout and run ``mj_forward`` on it
        (poses of bodies, geoms, sites and cameras, ready to render)."""
        data.qpos[:] = self._qpos
        data.qvel[:] = self._qvel
        data.ctrl[:] = self._ctrl
        data.time = self.t_s
        mujoco.mj_forward(model, data)
