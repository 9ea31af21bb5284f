"""Policies at scale: shipped policies and greedy on one large Walker episode, same seed.

Each policy plays the same 1-orbit episode (Walker 550 km / 53 deg, 25 planes of 40 = 1,000
satellites by default, 10 targets/h per satellite) in a fresh process. One JSON line per policy: its
total reward and the ratio to greedy's, the decisions and the policy's own time (all its calls,
each batched over the satellites deciding at that instant): per decision and per call.

    python bench/scale_policies.py [--sats 1000] [--orbits 1] [--policies greedy ring6] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import sys

from scale import child_row, emit, walker_layout  # bench/ is the script's own directory, on sys.path


def one(policy_name: str, n_sat: int, orbits: float, rate_per_sat: float, seed: int) -> dict:
    from tipcue.benchmark.runner import TimedPolicy
    from tipcue.env import EnvConfig, TipCueParallelEnv
    from tipcue.policies import make_policy
    from tipcue.rollout import run_episode

    planes, phasing = walker_layout(n_sat)
    config = EnvConfig(constellation="walker", n_satellites=n_sat, walker_planes=planes, walker_phasing=phasing,
                       alt_km=550.0, inclination_deg=53.0, target_rate_per_hour=rate_per_sat * n_sat,
                       episode_orbits=orbits)  # fmt: skip
    env = TipCueParallelEnv(config)
    policy = TimedPolicy(make_policy(policy_name, n_obs_targets=config.n_obs_targets, seed=seed),
                         config.n_obs_targets + 1)  # fmt: skip
    # A small episode first loads the compiled kernels and makes a network's first calls.
    run_episode(TipCueParallelEnv(EnvConfig(n_satellites=6, target_rate_per_hour=100.0, episode_orbits=0.05)), policy,
                seed=seed + 1)  # fmt: skip
    policy.calls = policy.decisions = 0
    policy.wall_s = 0.0
    m = run_episode(env, policy, seed=seed)
    return {
        "policy": policy_name, "n_satellites": n_sat, "orbits": orbits, "rate_per_hour": rate_per_sat * n_sat,
        "seed": seed, "total_reward": round(float(m["total_reward"]), 3), "unique_images": int(m["unique_images"]),
        "decisions": int(m["decisions"]), "policy_calls": policy.calls, "policy_s": round(policy.wall_s, 3),
        "policy_us_per_decision": round(1e6 * policy.wall_s / max(policy.decisions, 1), 2),
        "policy_ms_per_call": round(1e3 * policy.wall_s / max(policy.calls, 1), 3),
        "mean_batch": round(policy.decisions / max(policy.calls, 1), 2), "episode_wall_s": round(m["wall_s"], 3),
    }  # fmt: skip


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sats", type=int, default=1000)
    p.add_argument("--orbits", type=float, default=1.0)
    p.add_argument("--rate-per-sat", type=float, default=10.0)
    p.add_argument("--policies", nargs="+", default=["greedy", "scan-when-few", "ring6"])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="append the JSON lines to this file too")
    p.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child is not None:
        print(json.dumps(one(args.child, args.sats, args.orbits, args.rate_per_sat, args.seed)))
        return 0
    greedy = None
    for name in args.policies:
        cmd = [sys.executable, __file__, "--child", name, "--sats", str(args.sats), "--orbits", str(args.orbits),
               "--rate-per-sat", str(args.rate_per_sat), "--seed", str(args.seed)]  # fmt: skip
        row = child_row(cmd, {"policy": name})
        if "error" not in row:
            if name == "greedy":
                greedy = row["total_reward"]
            if greedy:
                row["reward_vs_greedy"] = round(row["total_reward"] / greedy, 4)
        emit(row, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
