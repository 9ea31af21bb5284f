"""Time the episode ephemeris precompute (J2, 15 orbits) for ring constellations of S = 1, 6, 36.

Prints one JSON line per case: the median process CPU time over --repeats runs (CPU time, not
wall time, so that a busy shared machine inflates it less).

    python bench/orbit_ephemeris.py [--repeats 7] [--orbits 15]
"""

import argparse
import json
import statistics
import time

from tipcue import orbit


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--orbits", type=float, default=15.0)
    args = parser.parse_args()
    for n_sat in (1, 6, 36):
        c = orbit.ring(n_sat)
        r0, v0 = c.initial_state_eci()
        duration = args.orbits * float(c.period_s[0])
        cpu = []
        for _ in range(args.repeats):
            t0 = time.process_time()
            eph = orbit.Ephemeris.compute(r0, v0, duration)
            cpu.append(time.process_time() - t0)
        print(json.dumps({
            "case": f"ring-{n_sat}",
            "n_satellites": n_sat,
            "orbits": args.orbits,
            "simulated_s": eph.duration_s,
            "grid_step_s": eph.step_s,
            "median_cpu_s": round(statistics.median(cpu), 4),
            "min_cpu_s": round(min(cpu), 4),
            "repeats": args.repeats,
        }))


if __name__ == "__main__":
    main()
