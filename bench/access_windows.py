"""Time the access-window computation for ring constellations of S = 1, 6, 36 (rate 1000/h, 15 orbits).

One JSON line per case: the median process CPU time of ``compute_access_windows`` over --repeats
runs (the ephemeris and the targets are computed once, outside the timing), the number of targets
and windows, and the peak memory the computation allocates (numpy allocations traced by
tracemalloc, in a separate untimed run). Windows are those after each target's appearance (what
the environment uses); --geometric times all windows of all targets over the whole episode.

    python bench/access_windows.py [--repeats 5] [--orbits 15] [--rate 1000] [--sats 1 6 36] [--geometric]
"""

import argparse
import json
import statistics
import time
import tracemalloc

import numpy as np

from tipcue import mission, orbit


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--orbits", type=float, default=15.0)
    parser.add_argument("--rate", type=float, default=1000.0, help="targets per hour")
    parser.add_argument("--sats", type=int, nargs="+", default=[1, 6, 36])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--geometric", action="store_true", help="ignore appearance times")
    args = parser.parse_args()
    theta0 = orbit.earth_rotation_angle_rad(orbit.DEFAULT_EPOCH_UTC)
    for n_sat in args.sats:
        c = orbit.ring(n_sat)
        eph = orbit.Ephemeris.compute(*c.initial_state_eci(), duration_s=args.orbits * float(c.period_s[0]))
        targets = mission.sample_targets(np.random.default_rng(args.seed), args.rate, eph.duration_s)
        appear = None if args.geometric else targets.appear_time_s

        def run():
            return mission.compute_access_windows(eph, theta0, targets.u_ecef, appear_time_s=appear)

        windows = run()  # warm-up
        cpu, wall = [], []
        for _ in range(args.repeats):
            t_cpu, t_wall = time.process_time(), time.perf_counter()
            run()
            cpu.append(time.process_time() - t_cpu)
            wall.append(time.perf_counter() - t_wall)
        tracemalloc.start()
        run()
        peak_alloc = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        print(json.dumps({
            "case": f"ring-{n_sat}",
            "n_satellites": n_sat,
            "orbits": args.orbits,
            "simulated_s": round(eph.duration_s, 1),
            "rate_per_hour": args.rate,
            "n_targets": targets.n_targets,
            "n_windows": windows.n_windows,
            "n_targets_with_opportunity": int(windows.has_opportunity().sum()),
            "geometric": args.geometric,
            "median_cpu_s": round(statistics.median(cpu), 4),
            "min_cpu_s": round(min(cpu), 4),
            "median_wall_s": round(statistics.median(wall), 4),
            "peak_alloc_mb": round(peak_alloc / 2**20, 1),
            "repeats": args.repeats,
        }), flush=True)


if __name__ == "__main__":
    main()
