"""Collection on Ray with TorchRL's RayCollector, end to end, on a local Ray instance.

Ray is optional (not a tipcue dependency): ``pip install "ray[default]"``. This script starts a
local Ray (or joins ``--address``), runs ``--collectors`` remote TorchRL collectors on the toy env
(or the real one with ``--env tipcue``), turns their stacked ``[C, T]`` batches into decision
sequences, trains PPO on them and pushes the weights back, exactly as ``train/ppo.py --backend
ray`` does (it *is* that code path: ``PPOTrainer`` with ``backend="ray"``). Prints one JSON line.

    python bench/rl_ray_collect.py                       # local Ray, 2 collectors, toy env
    python bench/rl_ray_collect.py --address auto --collectors 30 --env tipcue

On a cluster the same thing from the training script::

    python train/ppo.py --preset ring6 --backend ray --ray-address auto --ray-collectors 30
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--address", default=None, help="Ray address; default: start a local Ray")
    p.add_argument("--collectors", type=int, default=2)
    p.add_argument("--cpus-per-collector", type=float, default=1.0)
    p.add_argument("--env", default="toy", choices=["toy", "tipcue"])
    p.add_argument("--frames-per-batch", type=int, default=1024)
    p.add_argument("--batches", type=int, default=6)
    a = p.parse_args()
    try:
        import ray
    except ImportError:
        print(json.dumps({"case": "ray_collect", "skipped": "ray is not installed"}))
        return 0
    from tipcue.rl.config import make_config
    from tipcue.rl.ppo import PPOTrainer

    if a.address is None:
        # a small local instance: no dashboard, and workers can import this checkout
        ray.init(num_cpus=max(2, a.collectors), include_dashboard=False,
                 runtime_env={"env_vars": {"PYTHONPATH": str(Path(__file__).resolve().parent.parent)}},
                 log_to_driver=False)
    preset = "toy" if a.env == "toy" else "smoke"
    with tempfile.TemporaryDirectory() as run_dir:
        cfg = make_config(
            preset, backend="ray", ray_address=a.address, ray_collectors=a.collectors,
            ray_cpus_per_collector=a.cpus_per_collector, ray_memory_gb=0.5,
            frames_per_batch=a.frames_per_batch, total_frames=a.frames_per_batch * a.batches,
            run_dir=run_dir, progress=False, loggers="csv", checkpoint_every=0, plot=False,
        )
        trainer = PPOTrainer(cfg)
        t0 = time.perf_counter()
        summary = trainer.run()
        wall = time.perf_counter() - t0
        from tipcue.rl.plotting import read_scalar

        _, it_s = read_scalar(run_dir, "time/iteration_s")
        _, n_dec = read_scalar(run_dir, "decision/count")
        steady = float(n_dec[1:].sum() / it_s[1:].sum()) if len(it_s) > 1 else None
    c = summary["counters"]
    last = summary["last"]
    print(json.dumps({
        "case": "ray_collect", "env": a.env, "collectors": a.collectors,
        "batches": c["iteration"], "frames": c["frames"], "decisions": c["decisions"],
        "wall_s": round(wall, 2), "decisions_per_s": round(c["decisions"] / wall, 1),
        "steady_decisions_per_s": None if steady is None else round(steady, 1),
        "lanes": int(trainer.sequencer.carry.shape[0]),
        "last_episode_reward_mean_100": last.get("episode/reward_mean_100"),
        "loss_finite": all(v == v for k, v in last.items() if k.startswith("loss/")),
    }))
    ray.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
