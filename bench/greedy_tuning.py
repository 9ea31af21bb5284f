"""Tune the greedy heuristic's slew-time model and horizon on the paper profile (one JSON line per
setting): mean total reward over the same episodes (Ring-6, free comm), each setting against the
current defaults on the same seeds.

    python bench/greedy_tuning.py [--orbits 4] [--rates 300 900] [--seeds 2]
"""

import argparse
import itertools
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import tipcue  # noqa: E402
from tipcue.policies import GreedyPolicy  # noqa: E402
from tipcue.rollout import run_episode  # noqa: E402


def episode(policy, fields, seed):
    return float(run_episode(tipcue.parallel_env(**fields), policy, seed=seed)["total_reward"])


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--orbits", type=float, default=4.0)
    p.add_argument("--rates", type=float, nargs="+", default=[300.0, 900.0])
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--sats", type=int, default=6)
    args = p.parse_args()
    grid = [dict()]  # the defaults first
    for base, per_deg, horizon, tau in itertools.product((8.0, 15.0), (0.6, 0.9, 1.2), (120.0, 240.0), (30.0,)):
        grid.append(dict(slew_base_s=base, slew_s_per_deg=per_deg, horizon_s=horizon, tau_s=tau))
    for tau in (15.0, 60.0):
        grid.append(dict(slew_base_s=8.0, slew_s_per_deg=0.9, horizon_s=120.0, tau_s=tau))
    cases = [(r, s) for r in args.rates for s in range(args.seeds)]
    for opts in grid:
        t0 = time.perf_counter()
        rewards = [episode(GreedyPolicy(**opts), dict(n_satellites=args.sats, target_rate_per_hour=r,
                                                      episode_orbits=args.orbits), s) for r, s in cases]
        print(json.dumps(dict(options=opts or "defaults", rewards=[round(x, 2) for x in rewards],
                              mean=round(float(np.mean(rewards)), 2), wall_s=round(time.perf_counter() - t0, 1))),
              flush=True)


if __name__ == "__main__":
    main()
