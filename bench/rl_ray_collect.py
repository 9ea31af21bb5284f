"""Collection on Ray with TorchRL's RayCollector, end to end: on a local Ray instance, on a
multi-node Ray cluster started on this machine (``--local-nodes K``: a head and K - 1 more nodes,
each its own raylet, on loopback; :func:`tipcue.rl.ray_local.local_cluster`), or on a cluster you
started (``--address``).

It runs ``--collectors`` remote TorchRL collectors on the toy env (or the real one with ``--env
tipcue``: the smoke preset), turns their stacked ``[C, T]`` batches into decision sequences,
trains PPO on them and pushes the weights back, exactly as ``train/ppo.py --backend ray`` does
(it *is* that code path: ``PPOTrainer`` with ``backend="ray"``). ``--compare-local`` also runs the
same batches with ``--workers C`` local processes (``MultiSyncCollector``), one after the other in
the same run. Prints one JSON line per case; needs ray (``pip install "tipcue[ray]"``).

    python bench/rl_ray_collect.py                                  # local Ray, 2 collectors, toy env
    python bench/rl_ray_collect.py --env tipcue --local-nodes 2 --compare-local
    python bench/rl_ray_collect.py --address auto --collectors 30 --env tipcue
    python bench/rl_ray_collect.py --env tipcue --sats 1000 --rate 10000 --orbits 0.2 \
        --env-option physics_threads=1 --compare-local              # a 1,000-satellite Walker shell

``--sats`` above 100 plays a Walker-delta shell (550 km, 53 deg, planes of up to 40 satellites, as
``bench/scale.py``); ``--env-option`` sets any other ``EnvConfig`` field of the tipcue env.

On a cluster the same thing from the training script::

    python train/ppo.py --preset ring6 --backend ray --ray-address auto --ray-collectors 30
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def run_case(a, backend: str) -> dict:
    from tipcue.rl.config import make_config
    from tipcue.rl.plotting import read_scalar
    from tipcue.rl.ppo import PPOTrainer

    preset = "toy" if a.env == "toy" else "smoke"
    env = {}
    if a.env == "tipcue":
        env = {k: v for k, v in (("n_satellites", a.sats), ("target_rate_per_hour", a.rate), ("episode_orbits", a.orbits))
               if v is not None}  # fmt: skip
        options = dict(a.env_options)
        if a.sats is not None and a.sats > 100:  # a Walker shell, as bench/scale.py plays
            from scale import walker_layout  # bench/ is the script's own directory, on sys.path

            planes, phasing = walker_layout(a.sats)
            options = dict(constellation="walker", walker_planes=planes, walker_phasing=phasing, alt_km=550.0,
                           inclination_deg=53.0) | options  # fmt: skip
        if options:
            env["env_options"] = options
    extra = env | (dict(backend="ray", ray_address=a.address, ray_collectors=a.collectors,
                  ray_cpus_per_collector=a.cpus_per_collector, ray_memory_gb=0.5)
             if backend == "ray" else dict(backend="local", workers=a.collectors))
    with tempfile.TemporaryDirectory() as run_dir:
        cfg = make_config(
            preset, frames_per_batch=a.frames_per_batch, total_frames=a.frames_per_batch * a.batches,
            run_dir=run_dir, progress=False, loggers="csv", checkpoint_every=0, plot=False, **extra,
        )
        trainer = PPOTrainer(cfg)
        t0 = time.perf_counter()
        summary = trainer.run()
        wall = time.perf_counter() - t0
        _, it_s = read_scalar(run_dir, "time/iteration_s")
        _, n_dec = read_scalar(run_dir, "decision/count")
        steady = float(n_dec[1:].sum() / it_s[1:].sum()) if len(it_s) > 1 else None
    c = summary["counters"]
    last = summary["last"]
    nodes = summary["collector_nodes"]
    return {
        "case": "ray_collect" if backend == "ray" else "local_workers", "env": a.env,
        "n_satellites": cfg.n_satellites if a.env == "tipcue" else None,
        "collectors": a.collectors, "nodes": len(set(nodes)) if nodes else 1,
        "batches": c["iteration"], "frames": c["frames"], "decisions": c["decisions"],
        "wall_s": round(wall, 2), "decisions_per_s": round(c["decisions"] / wall, 1),
        "steady_decisions_per_s": None if steady is None else round(steady, 1),
        "lanes": int(trainer.sequencer.carry.shape[0]),
        "last_episode_reward_mean_100": last.get("episode/reward_mean_100"),
        "loss_finite": all(v == v for k, v in last.items() if k.startswith("loss/")),
    }


def main() -> int:
    from tipcue.argtypes import key_value

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--address", default=None, help="Ray address; default: start a local Ray")
    p.add_argument("--local-nodes", type=int, default=0,
                   help="start a Ray cluster of this many nodes on this machine (loopback)")
    p.add_argument("--collectors", type=int, default=2)
    p.add_argument("--cpus-per-collector", type=float, default=1.0)
    p.add_argument("--env", default="toy", choices=["toy", "tipcue"])
    p.add_argument("--frames-per-batch", type=int, default=1024)
    p.add_argument("--batches", type=int, default=6)
    p.add_argument("--sats", type=int, default=None, help="--env tipcue: satellites (default: the smoke preset's)")
    p.add_argument("--rate", type=float, default=None, help="--env tipcue: targets/h (default: the smoke preset's)")
    p.add_argument("--orbits", type=float, default=None, help="--env tipcue: episode length in orbits")
    p.add_argument("--env-option", dest="env_options", action="append", type=key_value, default=[],
                   metavar="KEY=VALUE", help="--env tipcue: any EnvConfig field (repeatable)")
    p.add_argument("--compare-local", action="store_true", help="also run --workers COLLECTORS locally")
    a = p.parse_args()
    try:
        import ray
    except ImportError:
        print(json.dumps({"case": "ray_collect", "skipped": "ray is not installed"}))
        return 0
    if a.local_nodes and a.address:
        p.error("--local-nodes starts its own cluster: do not give --address too")
    if a.local_nodes:
        from tipcue.rl.ray_local import local_cluster

        per_node = max(1, round(a.collectors * a.cpus_per_collector / a.local_nodes))
        ctx = local_cluster(nodes=a.local_nodes, cpus_per_node=per_node)
    elif a.address is None:  # a small local instance: no dashboard, workers import this checkout
        ctx = contextlib.nullcontext(ray.init(
            num_cpus=max(2, a.collectors), include_dashboard=False, log_to_driver=False,
            runtime_env={"env_vars": {"PYTHONPATH": str(ROOT)}}))
    else:
        ctx = contextlib.nullcontext()
    with ctx:
        print(json.dumps(run_case(a, "ray")), flush=True)
    ray.shutdown()
    if a.compare_local:
        print(json.dumps(run_case(a, "local")), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
