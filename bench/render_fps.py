"""Offscreen rendering speed: frames per second at 640 x 480 and 84 x 84 (one JSON line per case).

Cases: the scene renderer alone (pose + render + read back) for the chase camera, the boresight
camera and the composite (chase with the imager inset), over the recorded poses of a slew; and
``env.render()`` of a Ring-6 environment mid-episode (which also reads the state of the env). Each
case renders ``--frames`` frames ``--repeats`` times; the line holds the median frames per second
over the repeats, and the fastest and slowest. ``--backend`` picks EGL or OSMesa (set before
mujoco is imported); by default tipcue's rule picks (EGL, else OSMesa).

    python bench/render_fps.py                       # EGL (default rule)
    python bench/render_fps.py --backend osmesa
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", choices=["auto", "egl", "osmesa"], default="auto")
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sizes", default="640x480,84x84")
    args = parser.parse_args()
    if args.backend != "auto":
        os.environ["MUJOCO_GL"] = args.backend
    import tipcue.render as render  # the GL rule runs before mujoco is imported

    backend = render.gl_backend()
    import numpy as np

    import tipcue
    from tipcue.policies import GreedyPolicy
    from tipcue.render.compose import compose_frame
    from tipcue.render.scene import SceneRenderer
    from tipcue.render.slew import render_slew

    sizes = [tuple(int(v) for v in s.split("x")) for s in args.sizes.split(",")]
    common = {"backend": backend, "cpus": os.cpu_count(), "machine": platform.machine(), "frames": args.frames,
              "repeats": args.repeats}  # fmt: skip

    def emit(case, width, height, rates, **extra):
        line = {"case": case, "width": width, "height": height, "fps_median": round(statistics.median(rates), 1),
                "fps_min": round(min(rates), 1), "fps_max": round(max(rates), 1), **common, **extra}  # fmt: skip
        print(json.dumps(line), flush=True)

    # Poses of a slew (nadir hold, slew, image), recorded once.
    movie = render_slew(width=64, height=48, camera="boresight", hud=False, hold_before_s=5, hold_after_s=10)
    states = movie.states
    for width, height in sizes:
        t0 = time.perf_counter()
        rend = SceneRenderer(1, width, height)
        construct_s = time.perf_counter() - t0
        for camera in ("chase", "boresight", "both"):
            rates = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                for k in range(args.frames):
                    st = states[k % len(states)]
                    if camera == "both":
                        rend.pose(st)
                        compose_frame(rend, 0, width, height)
                    else:
                        rend.render(st, camera, 0)
                rates.append(args.frames / (time.perf_counter() - t0))
            emit(f"scene-{camera}", width, height, rates, renderer_construct_s=round(construct_s, 3))
        rend.close()

    # env.render() mid-episode: Ring-6, 1000 targets/h, greedy, after 2000 s.
    env = tipcue.parallel_env(n_satellites=6, target_rate_per_hour=1000.0, render_mode="rgb_array")
    obs, infos = env.reset(seed=0)
    policy = GreedyPolicy()
    while env.sim.t_s < 2000.0:
        deciding = [a for a in env.agents if infos[a]["needs_action"]]
        acts = policy(np.stack([obs[a]["observation"] for a in deciding]),
                      {"action_mask": np.stack([obs[a]["action_mask"] for a in deciding])})  # fmt: skip
        obs, _, _, _, infos = env.step(dict(zip(deciding, acts.tolist())))
    for width, height in sizes:
        for camera in ("chase", "boresight"):
            env.close()
            env.render_options = {"camera": camera, "width": width, "height": height}
            t0 = time.perf_counter()
            env.render()
            first_s = time.perf_counter() - t0
            rates = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                for _ in range(args.frames):
                    env.render()
                rates.append(args.frames / (time.perf_counter() - t0))
            appeared = int((env.sim.targets.appear_time_s <= env.sim.t_s).sum())
            emit(f"env.render-{camera}", width, height, rates, first_frame_s=round(first_s, 3), sats=6,
                 targets_appeared=appeared)  # fmt: skip
    env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
