"""Unpickling of env states through an allow-list: a checkpoint from someone else cannot run code.

A collector env's state (:meth:`~tipcue.rl.adapter.AsyncMultiAgentEnv.collection_state`, stored in a
checkpoint with ``save_env_state``) is a pickle of tipcue's env mid-episode. A plain
``pickle.loads`` of it would call whatever the pickle names, e.g. ``os.system``. :func:`loads`
resolves only the classes and functions an env state holds (:data:`ENV_STATE_GLOBALS`: tipcue's
own state classes, numpy arrays, dtypes and random generators, gymnasium's spaces, datetimes) and
refuses anything else with :class:`UnsafePickleError`, before it is called.

MuJoCo's ``MjModel``/``MjData`` are not in the pickle: ``AttitudeSim`` pickles MuJoCo's whole
integration state as one float array (``mj_getState``) and rebuilds the model from tipcue's own
XML when it is unpickled.

A class added to the env's state must be added here too; the exact-resume tests
(tests/test_rl_exact_resume.py, tests/test_safe_loading.py) fail until it is, with an error that
names it.
"""

from __future__ import annotations

import io
import pickle
from typing import Any

__all__ = ["ENV_STATE_GLOBALS", "UnsafePickleError", "loads"]

_TIPCUE_CLASSES = {
    "tipcue.attitude.config": ("AttitudeConfig", "FlightSoftwareParameters"),
    "tipcue.attitude.control": ("ControllerGains",),
    "tipcue.attitude.model": ("SatelliteParameters",),
    "tipcue.attitude.profiles": ("AttitudeSettings",),
    "tipcue.attitude.shards": ("ShardPlan",),
    "tipcue.attitude.sim": ("AttitudeSim",),
    # (the *Rows records: the engine's named records of the objects' own arrays, tipcue.env._instants)
    "tipcue.env._instants": ("EpisodeRows", "EnvRows", "ScanRows"),
    "tipcue.env.actions": ("ActionTable", "ActionRows", "ScanPhases"),
    "tipcue.env.config": ("EnvConfig",),
    "tipcue.env.core": ("TipCueSimulation",),
    "tipcue.env.events": ("EventLog", "EventRows", "LogRows"),
    "tipcue.env.observation": ("ObsLayout", "SlotSources"),
    "tipcue.env.observing": ("PlusObservation",),
    "tipcue.env.oracle": ("OracleKnowledge",),
    "tipcue.env.parallel": ("TipCueParallelEnv",),
    "tipcue.mission.access": ("AccessWindows",),
    "tipcue.mission.comm": ("CommConfig", "Knowledge", "KnowledgeRows"),
    "tipcue.mission.ledger": ("RewardLedger", "LedgerRows"),
    "tipcue.mission.scenario": ("EpisodeContext",),
    "tipcue.mission.targets": ("Targets",),
    "tipcue.mission.upcoming": ("UpcomingTargets", "UpcomingRows"),
    "tipcue.orbit.constellations": ("Constellation",),
    "tipcue.orbit.propagator": ("DragModel", "Ephemeris"),
    "tipcue.rl.toy": ("ToyAsyncEnv", "ToyConfig"),
}

_OTHER = {
    # numpy arrays and scalars (contiguous ones by _frombuffer, others by _reconstruct), under
    # numpy 2's module names and numpy 1's
    "numpy": ("dtype", "ndarray"),
    "numpy._core.multiarray": ("_reconstruct", "scalar"),
    "numpy._core.numeric": ("_frombuffer",),
    "numpy.core.multiarray": ("_reconstruct", "scalar"),
    "numpy.core.numeric": ("_frombuffer",),
    # numpy random generators (the env's, the targets', the adapter's sampling noise)
    "numpy.random._pickle": ("__generator_ctor", "__bit_generator_ctor"),
    "numpy.random._pcg64": ("PCG64",),
    "numpy.random.bit_generator": ("SeedSequence", "__pyx_unpickle_SeedSequence"),
    # the PettingZoo env's spaces
    "gymnasium.spaces.box": ("Box",),
    "gymnasium.spaces.dict": ("Dict",),
    "gymnasium.spaces.discrete": ("Discrete",),
    # the episode's epoch
    "datetime": ("datetime", "timedelta", "timezone"),
}

#: ``(module, name)`` of every global an env state may refer to.
ENV_STATE_GLOBALS = frozenset((m, n) for table in (_TIPCUE_CLASSES, _OTHER) for m, names in table.items()
                              for n in names)


class UnsafePickleError(ValueError):
    """A pickle that refers to something an env state never holds (it is not loaded)."""


class _AllowListUnpickler(pickle.Unpickler):
    def __init__(self, data: bytes, what: str) -> None:
        super().__init__(io.BytesIO(data))
        self.what = what

    def find_class(self, module: str, name: str):
        if (module, name) not in ENV_STATE_GLOBALS:
            raise UnsafePickleError(
                f"{self.what} refers to {module}.{name}, which an env state never holds: refused, nothing was "
                "loaded (only tipcue's env state classes, numpy arrays and generators, gymnasium spaces and "
                "datetimes are; see tipcue.rl.safe_pickle)"
            )
        return super().find_class(module, name)

    def persistent_load(self, pid):
        raise UnsafePickleError(f"{self.what} holds a persistent reference ({pid!r}), which an env state never has")


def loads(data: bytes, what: str = "the env state") -> Any:
    """Unpickle ``data`` (an env state), resolving only :data:`ENV_STATE_GLOBALS`; ``what`` names it in
    errors. Raises :class:`UnsafePickleError` for anything else and ``ValueError`` for a damaged pickle."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise ValueError(f"{what} must be bytes (a pickle), got {type(data).__name__}")
    try:
        return _AllowListUnpickler(bytes(data), what).load()
    except UnsafePickleError:
        raise
    except Exception as exc:  # truncated or damaged: pickle raises many kinds
        raise ValueError(f"{what} is not a readable env state ({type(exc).__name__}: {exc})") from None
