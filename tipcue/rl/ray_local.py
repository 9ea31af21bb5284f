"""A Ray cluster of several nodes on this one machine, for trying (and testing) multi-node training.

``local_cluster(nodes=2)`` starts a head node and ``nodes - 1`` more, each a raylet of its own with
``cpus_per_node`` CPUs, all on loopback (127.0.0.1), connects this process to it, and stops
everything on exit. Ray's scheduler then treats them as separate machines: remote collectors that
each reserve a node's CPUs land on different nodes, and objects move between object stores as
they would between hosts. It uses Ray's own test utility (``ray.cluster_utils.Cluster``).

    with local_cluster(nodes=2) as cluster:
        PPOTrainer(make_config("smoke", backend="ray", ray_collectors=2)).run()

Needs ray (``pip install "tipcue[ray]"``).
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Iterator

__all__ = ["local_cluster"]

# Ray binds to the host's network address unless told otherwise; this variable (read by every Ray
# process it starts, meant for single-machine use on laptops) keeps them all on loopback.
_LOOPBACK_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


@contextlib.contextmanager
def local_cluster(nodes: int = 2, cpus_per_node: int = 1, object_store_mb: int = 100,
                  pythonpath: str | os.PathLike | None = None) -> Iterator[object]:
    """Start ``nodes`` Ray nodes here on loopback, ``ray.init`` to them, yield the cluster
    (``ray.cluster_utils.Cluster``), then shut Ray and every node down. ``pythonpath`` (default:
    this checkout) is put on the workers' ``PYTHONPATH`` so that they import the same tipcue."""
    if isinstance(nodes, bool) or not isinstance(nodes, int) or nodes < 1:
        raise ValueError(f"local_cluster: nodes must be an int >= 1, got {nodes!r}")
    if isinstance(cpus_per_node, bool) or not isinstance(cpus_per_node, int) or cpus_per_node < 1:
        raise ValueError(f"local_cluster: cpus_per_node must be an int >= 1, got {cpus_per_node!r}")
    if object_store_mb < 80:  # Ray refuses an object store below 75 MiB
        raise ValueError(f"local_cluster: object_store_mb must be >= 80, got {object_store_mb!r}")
    import ray
    import ray._private.ray_constants as ray_constants
    from ray.cluster_utils import Cluster

    if ray.is_initialized():
        raise RuntimeError("local_cluster: this process is already connected to Ray (ray.shutdown() first)")
    saved_env = os.environ.get(_LOOPBACK_ENV)
    os.environ[_LOOPBACK_ENV] = "0"  # read by the Ray processes started below
    saved_flag = ray_constants.ENABLE_RAY_CLUSTER
    ray_constants.ENABLE_RAY_CLUSTER = False  # this process too (the module may have been imported before)
    node = dict(num_cpus=cpus_per_node, object_store_memory=int(object_store_mb) * 1024**2)
    root = Path(pythonpath) if pythonpath is not None else Path(__file__).resolve().parents[2]
    cluster = None
    try:
        cluster = Cluster(initialize_head=True, head_node_args={**node, "include_dashboard": False})
        for _ in range(nodes - 1):
            cluster.add_node(**node)
        cluster.wait_for_nodes()
        ray.init(address=cluster.address, log_to_driver=False,
                 runtime_env={"env_vars": {"PYTHONPATH": str(root)}})
        yield cluster
    finally:
        ray.shutdown()
        if cluster is not None:
            cluster.shutdown()
        ray_constants.ENABLE_RAY_CLUSTER = saved_flag
        if saved_env is None:
            os.environ.pop(_LOOPBACK_ENV, None)
        else:
            os.environ[_LOOPBACK_ENV] = saved_env
