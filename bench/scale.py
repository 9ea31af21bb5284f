"""Scaling: one greedy 1-orbit Walker episode per satellite count, against the MuJoCo floor.

One JSON line per case (S = 6, 36, 100, 300, 1000, 3000, 10000 by default; Walker-delta at 550 km,
53 deg, planes of up to 40 satellites, 10 targets/h per satellite), each in a fresh process so that
its peak RSS is its own: construction and reset seconds, the episode's env time (reset plus steps,
the policy's own time excluded; after a small warm-up episode that loads the compiled kernels) and
its wall time, the single-core MuJoCo floor for the same
satellites and simulated time (``mujoco.mj_step`` alone on one core, RK4 at 1 s, no controller, measured
in the same process on one model; above 1,000 satellites that of 1,000 scaled by S / 1,000), their
ratio, decisions per second, peak RSS, the shards and physics threads, targets and access windows.
A case the env cannot build (S above ``EnvConfig``'s satellite limit) is a line with its ``error``,
not a crash.

    python bench/scale.py [--sats 6 36 100 ...] [--orbits 1] [--rate-per-sat 10] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

CASES = (6, 36, 100, 300, 1000, 3000, 10000)


def walker_layout(n_sat: int) -> tuple[int, int]:
    """(planes, phasing): planes of at most 40 satellites that divide S (1000: 25 planes of 40)."""
    planes = next(p for p in range(max(1, -(-n_sat // 40)), n_sat + 1) if n_sat % p == 0)
    return planes, 1 if planes > 1 else 0


#: The largest single MuJoCo model the floor is measured on; above, the floor is that model's times
#: S / FLOOR_MODEL_SATELLITES (mj_step's cost per satellite is flat from 50 to 2,000 satellites per
#: model, and one model of 10,000 cannot be allocated).
FLOOR_MODEL_SATELLITES = 1000


def floor_s(n_sat: int, n_steps: int) -> float:
    """The single-core MuJoCo floor of ``n_sat`` satellites over ``n_steps`` steps [s]."""
    if n_sat > FLOOR_MODEL_SATELLITES:
        return floor_s(FLOOR_MODEL_SATELLITES, n_steps) * n_sat / FLOOR_MODEL_SATELLITES
    import mujoco
    import numpy as np

    from tipcue.attitude import build_model

    model = build_model(n_sat, physics_step_s=1.0)
    data = mujoco.MjData(model)
    data.qvel[:] = np.random.default_rng(0).uniform(-1e-3, 1e-3, data.qvel.shape)
    mujoco.mj_step(model, data, nstep=5)
    t0 = time.perf_counter()
    mujoco.mj_step(model, data, nstep=n_steps)
    return time.perf_counter() - t0


def one_case(n_sat: int, orbits: float, rate_per_sat: float, seed: int) -> dict:
    from tipcue.benchmark.runner import TimedPolicy
    from tipcue.env import EnvConfig, TipCueParallelEnv
    from tipcue.policies import make_policy
    from tipcue.rollout import run_episode

    # Load the compiled kernels first (numba's cache: a fixed 0.1-0.3 s that a process pays once), with
    # a small episode: the kernels do not depend on S.
    run_episode(TipCueParallelEnv(EnvConfig(n_satellites=6, target_rate_per_hour=100.0, episode_orbits=0.05)),
                make_policy("greedy", seed=seed + 1), seed=seed + 1)  # fmt: skip
    planes, phasing = walker_layout(n_sat)
    row = {"n_satellites": n_sat, "planes": planes, "rate_per_hour": rate_per_sat * n_sat, "orbits": orbits}
    try:
        config = EnvConfig(constellation="walker", n_satellites=n_sat, walker_planes=planes, walker_phasing=phasing,
                           alt_km=550.0, inclination_deg=53.0, target_rate_per_hour=rate_per_sat * n_sat,
                           episode_orbits=orbits)  # fmt: skip
    except ValueError as exc:
        return row | {"error": str(exc)}
    t0 = time.perf_counter()
    env = TipCueParallelEnv(config)
    construct_s = time.perf_counter() - t0
    policy = TimedPolicy(make_policy("greedy", seed=seed), config.n_obs_targets + 1)
    m = run_episode(env, policy, seed=seed)
    floor = floor_s(n_sat, env.sim.k_final)
    env_s = m["wall_s"] - policy.wall_s  # reset and steps; the policy's own time excluded
    plan = env.sim.attitude.shard_plan
    return row | {
        "shards": plan.n_shards,
        "physics_threads": plan.threads,
        "floor_extrapolated": n_sat > FLOOR_MODEL_SATELLITES,
        "targets": int(m["n_targets"]),
        "windows": int(env.sim.windows.n_windows),
        "construct_s": round(construct_s, 3),
        "reset_s": round(m["reset_wall_s"], 3),
        "episode_wall_s": round(m["wall_s"], 3),
        "env_s": round(env_s, 3),
        "policy_s": round(policy.wall_s, 3),
        "mujoco_floor_s": round(floor, 3),
        "env_x_floor": round(env_s / floor, 3),
        "decisions": int(m["decisions"]),
        "decisions_per_s": round(m["decisions"] / m["wall_s"], 1),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sats", type=int, nargs="+", default=list(CASES))
    p.add_argument("--orbits", type=float, default=1.0)
    p.add_argument("--rate-per-sat", type=float, default=10.0, help="targets per hour per satellite (default 10)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="append the JSON lines to this file too")
    p.add_argument("--child", type=int, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child is not None:
        print(json.dumps(one_case(args.child, args.orbits, args.rate_per_sat, args.seed)))
        return 0
    for n in args.sats:
        cmd = [sys.executable, __file__, "--child", str(n), "--orbits", str(args.orbits), "--rate-per-sat",
               str(args.rate_per_sat), "--seed", str(args.seed)]  # fmt: skip
        emit(child_row(cmd, {"n_satellites": n}), args.out)
    return 0


def child_row(cmd: list[str], key: dict) -> dict:
    """Run one case in a fresh process (``cmd``): its last stdout line as JSON, or ``key`` with the
    ``error`` it printed last when it failed."""
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode == 0 and out.stdout.strip():
        return json.loads(out.stdout.strip().splitlines()[-1])
    return key | {"error": (out.stderr.strip().splitlines() or ["no output"])[-1]}


def emit(row: dict, out: str | None) -> None:
    """Print one JSON line, and append it to ``out`` when given."""
    line = json.dumps(row)
    print(line, flush=True)
    if out:
        with open(out, "a") as fh:
            fh.write(line + "\n")


if __name__ == "__main__":
    sys.exit(main())
