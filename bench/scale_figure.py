"""The scaling figure: env time, the single-core MuJoCo floor, reset and construction against S.

Reads the JSON lines of ``bench/scale.py`` (the median run of each satellite count) and draws
them log-log, the 1x and 2x floor lines beside the env time, into a PNG.

    python bench/scale_figure.py docs/data/scale.jsonl --out docs/figures/scale.png
"""

from __future__ import annotations

import argparse
import json
import sys


def load(path: str) -> list[dict]:
    """The measured cases, one per satellite count: the run of median ``env_x_floor`` where a count
    ran several times (the lower middle one of an even count)."""
    rows: dict[int, list[dict]] = {}
    with open(path) as fh:
        for line in fh:
            line = line.strip()
            if line:
                row = json.loads(line)
                if "error" not in row:
                    rows.setdefault(int(row["n_satellites"]), []).append(row)
    out = []
    for n in sorted(rows):
        runs = sorted(rows[n], key=lambda r: r["env_x_floor"])
        out.append(runs[(len(runs) - 1) // 2])
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("jsonl")
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    rows = load(args.jsonl)
    if not rows:
        raise SystemExit(f"{args.jsonl} holds no measured case")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = [r["n_satellites"] for r in rows]
    per_orbit = [1.0 / r["orbits"] for r in rows]  # every series per simulated orbit
    env = [r["env_s"] * k for r, k in zip(rows, per_orbit)]
    floor = [r["mujoco_floor_s"] * k for r, k in zip(rows, per_orbit)]
    fig, ax = plt.subplots(figsize=(7.0, 4.6), dpi=110)
    ax.loglog(s, env, "o-", color="C0", label="env time (reset + steps, greedy)")
    ax.loglog(s, floor, "s--", color="k", label="single-core MuJoCo floor")
    ax.loglog(s, [2 * f for f in floor], ":", color="0.5", label="2x the floor")
    ax.loglog(s, [r["reset_s"] * k for r, k in zip(rows, per_orbit)], "^-", color="C1", label="reset")
    ax.loglog(s, [r["construct_s"] for r in rows], "v-", color="C2", label="construction (once)")
    for r, e in zip(rows, env):
        ax.annotate(f"{r['env_x_floor']:.2f}x", (r["n_satellites"], e), textcoords="offset points", xytext=(4, 6),
                    fontsize=8, color="C0")  # fmt: skip
    ax.set_xlabel("satellites S (Walker 550 km / 53 deg, 10 targets/h per satellite)")
    ax.set_ylabel("seconds per simulated orbit")
    ax.set_title("tipcue at scale: a greedy episode against the MuJoCo floor")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(args.out)
    print(f"wrote {args.out} ({len(rows)} cases)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
