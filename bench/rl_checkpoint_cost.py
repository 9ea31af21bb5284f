"""What exact resume costs: the size of one env's saved state and the time to save a checkpoint
with and without the collector envs' states (``PPOConfig.save_env_state``).

1. The env: a Ring-6, 15-orbit, 1000 targets/h episode played by greedy; at 0, 1/4, 1/2, 3/4 and
   the end of it, the adapter's ``collection_state()`` (the pickled env, its last output and its
   sampling RNG): bytes and milliseconds (median of 5).
2. The trainer: the smoke preset's PPO on 15-orbit episodes with 2 collector processes; after
   each of ``--batches`` batches (2,048 steps), ``save()`` timed with the env states (fetched from
   the two worker processes) and without, and the checkpoint's size both ways.

    python bench/rl_checkpoint_cost.py            # prints JSON lines
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def env_states(reps: int) -> None:
    import torch

    from tipcue.policies import make_policy
    from tipcue.rl.adapter import AsyncMultiAgentEnv
    from tipcue.rl.envs import make_parallel_env

    env = AsyncMultiAgentEnv(make_parallel_env("tipcue", {"n_satellites": 6, "episode_orbits": 15,
                                                          "target_rate_per_hour": 1000}, 7))
    episode_s = env.base_env.sim.episode_s
    marks = [(0.0, "start"), (0.25, "1/4"), (0.5, "1/2"), (0.75, "3/4")]  # by simulated time
    policy = make_policy("greedy")

    def measure(at: str, step: int, t_s: float) -> None:
        times, blob = [], b""
        for _ in range(reps):
            t0 = time.perf_counter()
            blob = env.collection_state()
            times.append(time.perf_counter() - t0)
        print(json.dumps({"case": "env_state", "at": at, "step": step, "t_s": round(t_s, 1),
                          "bytes": len(blob), "ms": round(1e3 * statistics.median(times), 2)}), flush=True)

    td = env.reset()
    step = 0
    while True:
        t_s = float(td["agents", "t"].max())
        while marks and t_s >= marks[0][0] * episode_s:
            measure(marks.pop(0)[1], step, t_s)
        g = td["agents"]
        act = policy(g["observation"].numpy(), {"action_mask": g["action_mask"].numpy()})
        td["agents", "action"] = torch.as_tensor(act)
        out = env.step(td)["next"]
        step += 1
        if bool(out["done"]):  # the state after the last step
            measure("end", step, float(out["agents", "t"].max()))
            break
        td = out


def trainer_saves(batches: int, reps: int) -> None:
    from tipcue.rl.config import make_config
    from tipcue.rl.ppo import PPOTrainer

    with tempfile.TemporaryDirectory() as run_dir:
        cfg = make_config("smoke", episode_orbits=15.0, target_rate_per_hour=None, total_frames=2048 * batches,
                          run_dir=run_dir, progress=False, loggers="csv", checkpoint_every=0, plot=False)
        trainer = PPOTrainer(cfg)
        without = dataclasses.replace(cfg, save_env_state=False)
        # measured inside the loop, between batches, while the workers wait: wrap the batch hook
        results = []

        def timed_batch(it, _next=trainer._next_batch):
            batch = _next(it)
            row = {"case": "checkpoint", "batch": len(results) + 1}
            for with_envs in (True, False):
                trainer.cfg = cfg if with_envs else without
                times = []
                for _ in range(reps):
                    t0 = time.perf_counter()
                    path = trainer.save(Path(run_dir) / f"probe_{with_envs}.pt", keep=False)
                    times.append(time.perf_counter() - t0)
                key = "with_env_states" if with_envs else "without"
                row[f"{key}_ms"] = round(1e3 * statistics.median(times), 1)
                row[f"{key}_bytes"] = path.stat().st_size
            trainer.cfg = cfg
            results.append(row)
            print(json.dumps(row), flush=True)
            return batch

        trainer._next_batch = timed_batch
        trainer.run()


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--batches", type=int, default=4)
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--skip-env", action="store_true")
    a = p.parse_args()
    if not a.skip_env:
        env_states(a.reps)
    trainer_saves(a.batches, a.reps)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
