"""The collector back-ends of a training run: which envs they step and how they are built.

Three back-ends, picked by :func:`open_collection` from the :class:`~tipcue.rl.config.PPOConfig`:

* in the main process (``workers=0``): TorchRL's ``Collector`` around one env;
* in ``workers`` processes (``MultiSyncCollector``, one picklable
  :class:`~tipcue.rl.envs.EnvFactory` each, the policy weights shared through shared memory);
* on a Ray cluster (``backend="ray"``): TorchRL's ``RayCollector`` with ``ray_collectors`` remote
  collectors.

Each collector steps ``envs_per_worker`` envs together (one policy forward per step for all of them).
A :class:`Collection` is what a session holds of its collector: the TorchRL object, its weight sync,
the Ray nodes, and the way to fetch every env's state between two batches
(:meth:`~tipcue.rl.adapter.AsyncMultiAgentEnv.collection_state`) for a checkpoint. Given the states a
checkpoint holds, the envs restore them instead of being seeded (an exact resume).
"""

from __future__ import annotations

import contextlib
import os
from typing import Any, Iterator

from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from .config import PPOConfig, base_env_options, env_mixture
from .envs import EnvFactory

__all__ = ["env_options", "env_factory", "collector_layout", "frames_per_batch", "session_seed", "Collection",
           "open_collection", "close_weight_sync", "ray_node_id"]


def env_options(cfg: PPOConfig) -> dict[str, Any]:
    """Keyword arguments of the env constructor for ``cfg`` (with an env mixture: those its episodes
    start from, :func:`~tipcue.rl.config.base_env_options`)."""
    if cfg.env == "toy":
        return {"n_agents": cfg.n_satellites, **cfg.env_options}
    return base_env_options(cfg)


def env_factory(cfg: PPOConfig, seed: int | None = None) -> EnvFactory:
    """One collector's env: ``cfg.envs_per_worker`` envs stepped together when above 1; with
    ``cfg.env_mixture``, envs that draw each episode from it (:mod:`tipcue.rl.mixture`)."""
    mixture = env_mixture(cfg)
    if mixture is not None:
        from .mixture import MixtureEnvFactory

        return MixtureEnvFactory(cfg.env, env_options(cfg), seed, n_envs=cfg.envs_per_worker, mixture=mixture,
                                 max_agents=cfg.max_agents)
    return EnvFactory(cfg.env, env_options(cfg), seed, n_envs=cfg.envs_per_worker)


def collector_layout(cfg: PPOConfig) -> list:
    """What a saved env state belongs to: the backend, its number of collectors and (where above
    1) the envs each steps together; a layout saved before ``envs_per_worker`` existed is of 1.
    With an env mixture, also the mixture (its spec and weighting) and the rows its envs are padded to."""
    layout = ["ray", int(cfg.ray_collectors)] if cfg.backend == "ray" else ["local", int(cfg.workers)]
    layout += [int(cfg.envs_per_worker)] if cfg.envs_per_worker > 1 else []
    mixture = env_mixture(cfg)
    if mixture is not None:
        rows = mixture.max_satellites if cfg.max_agents is None else int(cfg.max_agents)
        layout += [f"mixture {mixture.spec} weighting={mixture.weighting} max_agents={rows}"]
    return layout


def frames_per_batch(cfg: PPOConfig, n_collectors: int) -> int:
    """``frames_per_batch`` rounded down to a multiple of all the envs (at least one step of each)."""
    n = n_collectors * cfg.envs_per_worker
    return max(n, cfg.frames_per_batch // n * n)


def session_seed(cfg: PPOConfig, sessions: int) -> int:
    """The seed of the fresh envs of a run's session ``sessions`` (0, then one more per resume)."""
    return cfg.seed + 100_003 * sessions


def ray_node_id(actor) -> str:
    """The id of the Ray node a remote collector (actor) runs on."""
    import ray

    return ray.get(actor.__ray_call__.remote(lambda _self: ray.get_runtime_context().get_node_id()))


class Collection:
    """A session's TorchRL collector and what belongs to it.

    ``in_process``: its envs step in this process (``workers=0``); ``weight_sync``: the worker
    processes' weight-sync scheme, closed with the collector; ``nodes`` (Ray): the node of each
    remote collector, whose envs are the batch rows ``w * E ..``.
    """

    def __init__(self, collector, *, in_process: bool, weight_sync=None, nodes: list[str] | None = None) -> None:
        self.collector = collector
        self.in_process = in_process
        self.weight_sync = weight_sync
        self.nodes = list(nodes or [])

    def __iter__(self) -> Iterator[TensorDictBase]:
        return iter(self.collector)

    def env_states(self) -> list[bytes]:
        """Every env's state, in batch-row order. Called between batches, while the workers wait:
        what they return is where they stand."""
        if self.in_process:
            return [self.collector.env.collection_state()]
        return self.collector.map_fn("env.collection_state")

    def update_weights(self) -> None:
        """Send the policy's current weights to the collector's envs."""
        self.collector.update_policy_weights_()

    def close(self) -> None:
        """Shut the collector down (its workers end, within TorchRL's 10 s grace) and its weight sync."""
        try:
            self.collector.shutdown()
        finally:
            close_weight_sync(self.weight_sync)
            self.weight_sync = None


def close_weight_sync(scheme) -> None:
    """Close the workers' weight-sync queues now. TorchRL leaves that to the scheme's ``__del__``,
    which, when the interpreter exits after a worker failed at start, waits forever to start a
    queue thread (the run then hangs instead of exiting with the worker's error)."""
    if scheme is not None:
        scheme.shutdown()


def open_collection(cfg: PPOConfig, actor: TensorDictModuleBase, seed: int,
                    env_states: list[bytes] | None = None) -> Collection:
    """The collector of ``cfg`` (Ray, in this process or in worker processes) with ``actor`` as its
    policy. Its envs are seeded from ``seed`` (env ``i``: ``seed + i``), or, given ``env_states`` (one
    per env, from a checkpoint), restore those states and are not seeded again."""
    if cfg.backend == "ray":
        return _ray_collection(cfg, actor, seed, env_states)
    if cfg.workers <= 0:
        return _in_process_collection(cfg, actor, seed, env_states)
    return _worker_collection(cfg, actor, seed, env_states)


def _env_factories(cfg: PPOConfig, seed: int, n: int, env_states: list[bytes] | None) -> list[EnvFactory]:
    factories = [env_factory(cfg, seed + i) for i in range(n)]
    if env_states is not None:
        factories = [f.resuming(b) for f, b in zip(factories, env_states, strict=True)]
    return factories


def _ray_collection(cfg: PPOConfig, actor, seed: int, env_states) -> Collection:
    """TorchRL's RayCollector: ``ray_collectors`` remote collectors (one env each)."""
    from torchrl.collectors import Collector
    from torchrl.collectors.distributed import RayCollector

    n = cfg.ray_collectors
    col = RayCollector(
        _env_factories(cfg, seed, n, env_states),
        policy=actor,
        frames_per_batch=frames_per_batch(cfg, n),
        total_frames=1 << 62,  # RayCollector has no "unbounded" (-1); we stop ourselves
        collector_class=Collector,
        collector_kwargs={"auto_register_policy_transforms": False},
        sync=True,
        ray_init_config=None if cfg.ray_address is None else {"address": cfg.ray_address},
        remote_configs={
            "num_cpus": cfg.ray_cpus_per_collector,
            "num_gpus": 0,
            "memory": int(cfg.ray_memory_gb * 1024**3),
        },
    )
    if env_states is None:
        col.set_seed(seed)
    col.update_policy_weights_(actor)  # initialise the Ray weight sync
    return Collection(col, in_process=False, nodes=[ray_node_id(c) for c in col.remote_collectors])


def _in_process_collection(cfg: PPOConfig, actor, seed: int, env_states) -> Collection:
    """One env stepped in this process."""
    from torchrl.collectors import Collector

    col = Collector(
        _env_factories(cfg, seed, 1, env_states)[0](),
        actor,
        frames_per_batch=frames_per_batch(cfg, 1),
        total_frames=-1,
        auto_register_policy_transforms=False,
    )
    # the env's first reset is seeded by the factory, and so is the policy's sampling noise
    # (the adapter's sample_noise): this process's torch RNG plays no part in collection
    return Collection(col, in_process=True)


#: The OpenMP setting the collector worker processes start with (unless the user's environment sets
#: it): ``PASSIVE`` makes torch's libgomp threads sleep at once when a parallel region ends instead of
#: spinning. With the default (spin, then sleep) the workers of a 2 x 4-env Ring-6 collection on 2
#: cores spent their time in libgomp's wait around each policy forward (tanh, log_softmax of the
#: deciding rows: py-spy, 2026-12-23) and collected 400 frames/s; PASSIVE: 1,700.
WORKER_OMP_WAIT_POLICY = "PASSIVE"


@contextlib.contextmanager
def _worker_environment():
    """The environment worker processes inherit while they start: ``OMP_WAIT_POLICY`` set to
    :data:`WORKER_OMP_WAIT_POLICY` unless already set (libgomp reads it when a process loads it; this
    process's own, loaded already, is not changed); the environment is restored after."""
    key = "OMP_WAIT_POLICY"
    before = os.environ.get(key)
    if before is None:
        os.environ[key] = WORKER_OMP_WAIT_POLICY
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(key, None)


def _worker_collection(cfg: PPOConfig, actor, seed: int, env_states) -> Collection:
    """``workers`` processes, one env each (MultiSyncCollector, shared-memory weight sync)."""
    from torchrl.collectors import MultiSyncCollector
    from torchrl.weight_update import SharedMemWeightSyncScheme

    W = cfg.workers
    # workers keep a private copy, refreshed by update_policy_weights_() after each update
    weight_sync = SharedMemWeightSyncScheme(atomic=True)
    try:
        with _worker_environment():  # the workers start (spawn) inside the constructor
            col = MultiSyncCollector(
                _env_factories(cfg, seed, W, env_states),
                actor,
                frames_per_batch=frames_per_batch(cfg, W),
                total_frames=-1,
                cat_results="stack",
                auto_register_policy_transforms=False,
                weight_sync_schemes={"policy": weight_sync},
                num_threads=cfg.threads,  # (it would otherwise lower this process to 1 thread)
            )
    except BaseException:  # a worker failed to start: TorchRL has ended the workers
        close_weight_sync(weight_sync)
        raise
    if env_states is None:
        col.set_seed(seed)
    return Collection(col, in_process=False, weight_sync=weight_sync)
