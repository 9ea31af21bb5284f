"""Environment throughput: full 15-orbit episodes of a policy on a ring at 1000 targets/h.

One JSON line per case (S = 1, 6, 36 by default), each case in a fresh process so that its peak
RSS is its own: reset seconds (the first reset builds the episode: targets, access windows,
attitude state), simulated seconds per wall second, decisions per wall second, episode wall time
(reset included) and peak RSS. Beside it, the MuJoCo floor: the same S buses with their three
wheels stepped by ``mujoco.mj_step`` alone (RK4 at 1 s, no controller) for the episode's simulated
time, in the same process, and ``env_x_floor``: the episode's wall time (reset included) less the
policy's own time, over the floor (the faster of two floor runs, before and after the episode),
and ``env_x_floor_cpu`` the same in CPU seconds. ``--policy greedy`` is the decision-heavy case (7,000-9,000
decisions in a 15-orbit Ring-6 episode); ``random`` decides rarely. ``--soak N`` instead runs N
consecutive episodes (``--soak-orbits`` each) in one process and reports the RSS growth.
``--warmup-orbits W`` first plays a W-orbit episode of the same case (another seed) in the child
process, so that the compiled kernels are loaded (numba's cache: a few ms each at first call) before
the timed episode: the per-episode cost of a process that plays many, as training does (default 0:
the timed episode pays them, as the first episode of a process does).

    python bench/env_throughput.py [--sats 1 6 36] [--repeats 3] [--policy random|greedy] [--seed 0] [--warmup-orbits 0.3]
    python bench/env_throughput.py --soak 50 --soak-orbits 1
"""

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time


def rss_mb() -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def mujoco_floor_s(n_sat: int, n_steps: int) -> tuple[float, float]:
    """Wall and CPU seconds of ``n_steps`` RK4 steps of 1 s of the S-satellite model alone (no controller)."""
    import mujoco
    import numpy as np

    from tipcue.attitude import build_model

    model = build_model(n_sat, physics_step_s=1.0)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    data.qvel[:] = rng.uniform(-1e-3, 1e-3, data.qvel.shape)
    mujoco.mj_step(model, data, nstep=10)
    t0, c0 = time.perf_counter(), time.process_time()
    mujoco.mj_step(model, data, nstep=n_steps)
    return time.perf_counter() - t0, time.process_time() - c0


def one_case(n_sat: int, policy_name: str, orbits: float, rate: float, seed: int, warmup_orbits: float = 0.0) -> dict:
    from tipcue.benchmark.runner import TimedPolicy
    from tipcue.env import EnvConfig, TipCueParallelEnv
    from tipcue.policies import make_policy
    from tipcue.rollout import run_episode

    if warmup_orbits > 0:  # load the compiled kernels before anything is timed
        warm = EnvConfig(n_satellites=n_sat, target_rate_per_hour=rate, episode_orbits=warmup_orbits)
        run_episode(TipCueParallelEnv(warm), make_policy(policy_name, seed=seed + 1), seed=seed + 1)
    t0 = time.perf_counter()
    config = EnvConfig(n_satellites=n_sat, target_rate_per_hour=rate, episode_orbits=orbits)
    env = TipCueParallelEnv(config)
    construct_s = time.perf_counter() - t0
    # The floor before and after the episode (a shared host's speed drifts): the faster of the two.
    floor_before = mujoco_floor_s(n_sat, env.sim.k_final)
    cpu0 = time.process_time()
    policy = TimedPolicy(make_policy(policy_name, seed=seed), config.n_obs_targets + 1)  # its own time is not the env's
    m = run_episode(env, policy, seed=seed)
    cpu = time.process_time() - cpu0
    floor, floor_cpu = min(floor_before, mujoco_floor_s(n_sat, env.sim.k_final))
    return {
        "case": f"ring-{n_sat}",
        "policy": policy_name,
        "rate_per_hour": rate,
        "orbits": orbits,
        "construct_s": round(construct_s, 3),
        "reset_s": round(m["reset_wall_s"], 3),
        "episode_wall_s": round(m["wall_s"], 3),
        "episode_cpu_s": round(cpu, 3),
        "sim_s_per_wall_s": round(m["t_s"] / m["wall_s"], 1),
        "decisions_per_wall_s": round(m["decisions"] / m["wall_s"], 1),
        "decisions": m["decisions"],
        "steps": m["steps"],
        "policy_s": round(policy.wall_s, 3),
        "mujoco_floor_s": round(floor, 3),
        "env_x_floor": round((m["wall_s"] - policy.wall_s) / floor, 2),
        # CPU time (less sensitive to a shared host's other work; the policy's wall time is its CPU)
        "env_x_floor_cpu": round((cpu - policy.wall_s) / floor_cpu, 2),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1),
        "warmup_orbits": warmup_orbits,
    }


def soak(n_episodes: int, orbits: float, n_sat: int) -> dict:
    from tipcue.env import EnvConfig, TipCueParallelEnv
    from tipcue.policies import make_policy
    from tipcue.rollout import run_episode

    env = TipCueParallelEnv(EnvConfig(n_satellites=n_sat, target_rate_per_hour=1000.0, episode_orbits=orbits))
    policy = make_policy("random", seed=0)
    run_episode(env, policy, seed=0)  # warm: numba, caches
    rss = [rss_mb()]
    for i in range(n_episodes):
        run_episode(env, policy, seed=i + 1)
        rss.append(rss_mb())
    return {"case": f"soak ring-{n_sat}", "episodes": n_episodes, "orbits": orbits, "rss_start_mb": round(rss[0], 1),
            "rss_end_mb": round(rss[-1], 1), "rss_growth_mb": round(rss[-1] - rss[0], 1),
            "rss_max_mb": round(max(rss), 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sats", type=int, nargs="+", default=[1, 6, 36])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--policy", default="random")
    parser.add_argument("--orbits", type=float, default=15.0)
    parser.add_argument("--rate", type=float, default=1000.0)
    parser.add_argument("--seed", type=int, default=None,
                        help="every repeat plays this episode seed (default: repeat i plays seed i)")
    parser.add_argument("--warmup-orbits", type=float, default=0.0,
                        help="play an episode of this many orbits (another seed) before the timed one (0: none)")
    parser.add_argument("--soak", type=int, default=0, help="episodes of the soak test (0: no soak)")
    parser.add_argument("--soak-orbits", type=float, default=1.0)
    parser.add_argument("--soak-sats", type=int, default=6)
    parser.add_argument("--child", nargs=2, metavar=("S", "SEED"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(one_case(int(args.child[0]), args.policy, args.orbits, args.rate, int(args.child[1]),
                                  args.warmup_orbits)))
        return
    if args.soak:
        print(json.dumps(soak(args.soak, args.soak_orbits, args.soak_sats)))
        return
    for n_sat in args.sats:
        runs = []
        for rep in range(args.repeats):
            out = subprocess.run(
                [sys.executable, __file__, "--child", str(n_sat), str(rep if args.seed is None else args.seed),
                 "--policy", args.policy,
                 "--orbits", str(args.orbits), "--rate", str(args.rate), "--warmup-orbits", str(args.warmup_orbits)],
                check=True, capture_output=True, text=True, env=dict(os.environ),
            )
            runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
        summary = dict(runs[0])
        for key in ("construct_s", "reset_s", "episode_wall_s", "episode_cpu_s", "sim_s_per_wall_s",
                    "decisions_per_wall_s", "policy_s", "mujoco_floor_s", "env_x_floor", "env_x_floor_cpu",
                    "peak_rss_mb"):
            summary[key] = round(statistics.median(r[key] for r in runs), 3)
        summary["repeats"] = args.repeats
        summary["decisions"] = [r["decisions"] for r in runs]
        del summary["steps"]
        print(json.dumps(summary), flush=True)


if __name__ == "__main__":
    main()
