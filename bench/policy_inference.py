"""A shipped policy's cost per call: its numpy copy (how it acts) against the torch forward it copies.

For each policy and number of satellites deciding together (M), the median over ``--repeats`` blocks
of ``--calls`` calls each of (a) the net's numpy copy (``NumpyPolicyLogits.mode``, what a shipped
policy runs up to ``ArgmaxActor.NUMPY_MAX_ROWS`` rows) and (b) the torch net's forward and
masked-categorical mode on one torch thread (what it runs above), on the same observations of a real
episode, alternating the two so that machine load hits both alike. Prints one JSON line per case.

    python bench/policy_inference.py --policies ring6 general ring6-mlp --deciding 1 6 36
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout


def observations(n_rows: int, seed: int = 0):
    """``n_rows`` observations and masks of deciding satellites from a real Ring-6 episode."""
    import tipcue
    from tipcue.policies import make_policy

    env = tipcue.parallel_env(tipcue.EnvConfig(n_satellites=6, target_rate_per_hour=1000.0, episode_orbits=1.0))
    greedy = make_policy("greedy", 32)
    obs, infos = env.reset(seed=seed)
    rows, masks = [], []
    while env.agents and len(rows) < n_rows:
        deciding = [a for a in env.agents if infos[a]["needs_action"]]
        o = np.stack([obs[a]["observation"] for a in deciding]) if deciding else None
        if deciding:
            m = np.stack([obs[a]["action_mask"] for a in deciding]).astype(bool)
            rows += list(o)
            masks += list(m)
            acts = dict(zip(deciding, greedy(o, {"action_mask": m}).tolist()))
        else:
            acts = {}
        obs, _, _, _, infos = env.step(acts)
    env.close()
    reps = -(-n_rows // max(len(rows), 1))
    return np.array(rows * reps)[:n_rows], np.array(masks * reps)[:n_rows]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--policies", nargs="+", default=["ring6", "general", "ring6-mlp"])
    p.add_argument("--deciding", nargs="+", type=int, default=[1, 6, 36])
    p.add_argument("--calls", type=int, default=200)
    p.add_argument("--repeats", type=int, default=7)
    args = p.parse_args(argv)
    import torch

    from tipcue.policies import make_policy
    from tipcue.rl.models import masked_dist
    from tipcue.rl.process import inference_threads

    obs_all, mask_all = observations(max(args.deciding) * args.calls)
    for name in args.policies:
        policy = make_policy(name, 32)
        for m in args.deciding:
            batches = [(obs_all[i * m:(i + 1) * m], mask_all[i * m:(i + 1) * m]) for i in range(args.calls)]

            numpy_copy = policy.actor.numpy

            def run_numpy():
                for o, k in batches:
                    numpy_copy.mode(o, k)

            def run_torch():
                with torch.no_grad(), inference_threads(1):
                    for o, k in batches:
                        masked_dist(policy.net(torch.from_numpy(o)), torch.from_numpy(k)).mode.numpy()

            times = {"numpy": [], "torch": []}
            for _ in range(args.repeats):
                for label, fn in (("numpy", run_numpy), ("torch", run_torch)):
                    t0 = time.perf_counter()
                    fn()
                    times[label].append((time.perf_counter() - t0) / args.calls * 1e6)
            agree = all(np.array_equal(numpy_copy.mode(o, k),
                                       masked_dist(policy.net(torch.from_numpy(o)), torch.from_numpy(k)).mode.numpy())
                        for o, k in batches[:50])
            med = {k: statistics.median(v) for k, v in times.items()}
            print(json.dumps({"policy": name, "deciding": m, "numpy_us_per_call": round(med["numpy"], 1),
                              "torch_us_per_call": round(med["torch"], 1),
                              "torch_over_numpy": round(med["torch"] / med["numpy"], 2), "same_actions": agree}),
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
