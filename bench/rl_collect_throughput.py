"""Where the time of collection goes: raw env, TorchRL adapter, collectors, the whole PPO loop.

One JSON line per case (decisions and env steps per wall second):

* ``raw``: the PettingZoo env alone with a random policy (plain loop);
* ``adapter``: ``AsyncMultiAgentEnv.rollout`` with the collection policy (no collector);
* ``collector``: TorchRL ``Collector`` in this process, then ``MultiSyncCollector`` with
  1 and 2 worker processes;
* ``train_loop``: ``PPOTrainer`` end to end (collection + sequences + GAE + PPO epochs).

    python bench/rl_collect_throughput.py                    # toy env, ~1 minute
    python bench/rl_collect_throughput.py --env tipcue --hidden 256,256 --epochs 4
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
import torch  # noqa: E402


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default="toy", choices=["toy", "tipcue"])
    p.add_argument("--steps", type=int, default=4096, help="env steps per measurement")
    p.add_argument("--hidden", default="64,64")
    p.add_argument("--epochs", type=int, default=4)
    p.add_argument("--workers", nargs="+", type=int, default=[0, 1, 2])
    a = p.parse_args()
    torch.set_num_threads(2)
    from torchrl.collectors import Collector, MultiSyncCollector

    from tipcue.rl.config import make_config
    from tipcue.rl.envs import EnvFactory
    from tipcue.rl.evaluate import random_act_fn, run_episodes
    from tipcue.rl.models import ActorCritic, DecidingActor
    from tipcue.rl.ppo import PPOTrainer, env_options

    preset = "toy" if a.env == "toy" else "smoke"
    hidden = tuple(int(x) for x in a.hidden.split(","))
    cfg = make_config(preset, hidden=hidden, epochs=a.epochs)
    fac = EnvFactory(cfg.env, env_options(cfg), seed=0)
    out = lambda **kw: print(json.dumps({"env": a.env, **kw}), flush=True)  # noqa: E731

    # raw env
    penv = fac().base_env
    act = random_act_fn(0)
    t0 = time.perf_counter()
    eps = run_episodes(penv, act, 1, seed=0)
    dt = time.perf_counter() - t0
    out(case="raw", decisions_per_s=round(eps[0]["decisions"] / dt, 1), episode_s=round(dt, 3))

    # in the process that steps the env, torch must run 1 thread: with 2, OpenMP's spinning
    # threads take the CPU from the env (the real env ran 4-5x slower); the trainer does this
    torch.set_num_threads(1)
    env = fac()
    model = ActorCritic(env.obs_dim, env.n_actions, hidden)
    actor = DecidingActor(model.policy)
    with torch.no_grad():
        env.rollout(50, actor, break_when_any_done=False)
        t0 = time.perf_counter()
        r = env.rollout(a.steps, actor, break_when_any_done=False)
        dt = time.perf_counter() - t0
    n = int(r["agents", "mask"].sum())
    out(case="adapter", steps_per_s=round(a.steps / dt, 1), decisions_per_s=round(n / dt, 1),
        ms_per_step=round(1e3 * dt / a.steps, 3))

    for W in a.workers:
        if W == 0:
            col = Collector(fac(), actor, frames_per_batch=a.steps, total_frames=-1,
                            auto_register_policy_transforms=False)
        else:
            col = MultiSyncCollector([fac.with_seed(i) for i in range(W)], actor,
                                     frames_per_batch=a.steps // W * W, total_frames=-1,
                                     cat_results="stack", auto_register_policy_transforms=False)
        it = iter(col)
        next(it)  # start-up
        rates = []
        for _ in range(3):
            t0 = time.perf_counter()
            b = next(it)
            dt = time.perf_counter() - t0
            rates.append((b.numel() / dt, int(b["agents", "mask"].sum()) / dt))
        col.shutdown()
        steps_s, dec_s = np.median(np.array(rates), axis=0)
        out(case="collector", workers=W, steps_per_s=round(float(steps_s), 1),
            decisions_per_s=round(float(dec_s), 1))

    torch.set_num_threads(2)
    with tempfile.TemporaryDirectory() as d:
        W = max(a.workers)
        tcfg = make_config(preset, hidden=hidden, epochs=a.epochs, workers=W, run_dir=d,
                           total_frames=6 * a.steps, frames_per_batch=a.steps, progress=False,
                           loggers="csv", checkpoint_every=0)
        tr = PPOTrainer(tcfg)
        tr.run()
        from tipcue.rl.plotting import read_scalar

        _, it_s = read_scalar(d, "time/iteration_s")
        _, tr_s = read_scalar(d, "time/train_s")
        _, n_dec = read_scalar(d, "decision/count")
        out(case="train_loop", workers=W, hidden=list(hidden), epochs=a.epochs,
            decisions_per_s=round(float(n_dec[1:].sum() / it_s[1:].sum()), 1),
            train_fraction=round(float(tr_s[1:].sum() / it_s[1:].sum()), 3))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
