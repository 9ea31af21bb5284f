"""Learning curve on fixed held-out episodes: kept checkpoints of a run (argmax) against the best
heuristic on the same seeds, as the share of its total reward, with the heuristic's level (100 %)
and the 110 % goal drawn as reference lines.

    python train/eval_curve.py --run runs/ring6-bc-ppo --every 2 --episodes 4 --start checkpoint:runs/bc/checkpoint.pt \\
        --out docs/figures/training_ring6_curve.png
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout

from train.evaluate import play  # noqa: E402


def decisions_at(run: Path, iteration: int) -> int:
    """Decisions trained on when checkpoint ``iteration`` was written (from the run's CSV logs).

    ``ckpt_K`` is written when batch K has been collected, before the update on it: its weights are
    those logged after batch K - 1's update (the CSV row of iteration K - 1).
    """
    rows = [line.split(",") for line in (run / "csv/scalars/counters/iteration.csv").read_text().split()]
    for step, it in rows:
        if int(float(it)) == iteration - 1:
            return int(float(step))
    raise ValueError(f"iteration {iteration - 1} (before checkpoint {iteration}) is not in {run}'s logs")


def final_decisions(run: Path) -> int:
    """Decisions trained on at the end of the run (the last row of its CSV logs): those of its final
    ``checkpoint.pt``, written after the last update."""
    rows = (run / "csv/scalars/counters/decisions.csv").read_text().split()
    if not rows:
        raise ValueError(f"{run}'s counters/decisions log is empty")
    return int(float(rows[-1].split(",")[0]))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="train/eval_curve.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--run", required=True, help="a train/ppo.py run folder with checkpoints/ckpt_*.pt")
    p.add_argument("--every", type=int, default=1, help="use every k-th kept checkpoint (the last always)")
    p.add_argument("--start", default=None, help="a policy at 0 decisions (e.g. the behaviour-cloned start)")
    p.add_argument("--with-final", action="store_true",
                   help="also the run's final checkpoint.pt (after its last update), at the decisions its logs end on")
    p.add_argument("--reference", default="greedy")
    p.add_argument("--episodes", type=int, default=4)
    p.add_argument("--first-seed", type=int, default=900_000)
    p.add_argument("--sats", type=int, default=6)
    p.add_argument("--episode-orbits", type=float, default=15.0)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--out", required=True, help="PNG; the numbers go to the same name with .json")
    p.add_argument("--earlier", default=None,
                   help="the JSON of an earlier curve of the same run on the same seeds (a resumed run whose early "
                        "checkpoints are gone): its points before this run's first kept checkpoint lead the curve")
    args = p.parse_args(argv)
    run = Path(args.run)
    ckpts = sorted((run / "checkpoints").glob("ckpt_*.pt"))
    if not ckpts:
        raise SystemExit(f"no checkpoints in {run / 'checkpoints'} (train with --keep-checkpoints)")
    chosen = ckpts[:: args.every]
    if chosen[-1] != ckpts[-1]:
        chosen.append(ckpts[-1])
    points = [(0, args.start)] if args.start else []
    points += [(decisions_at(run, int(c.stem.split("_")[1])), f"checkpoint:{c}") for c in chosen]
    if args.with_final:
        points.append((final_decisions(run), f"checkpoint:{run / 'checkpoint.pt'}"))
    fields = dict(constellation="ring", n_satellites=args.sats, episode_orbits=args.episode_orbits,
                  target_rate_per_hour=None)
    seeds = [args.first_seed + i for i in range(args.episodes)]
    jobs = [(args.reference, fields, s) for s in seeds] + [(pol, fields, s) for _, pol in points for s in seeds]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        rows = list(pool.map(play, *zip(*jobs)))
    ref = sum(r["total_reward"] for r in rows if r["policy"] == args.reference)
    curve = []
    if args.earlier:
        earlier = json.loads(Path(args.earlier).read_text())
        if (earlier["seeds"], earlier["env"], earlier["reference"]) != (seeds, fields, args.reference):
            raise SystemExit(f"{args.earlier} is a curve of other seeds, env or reference: "
                             f"{earlier['seeds']}, {earlier['env']}, {earlier['reference']}")
        first = min(d for d, pol in points if pol != args.start)  # this run's first kept checkpoint
        curve = [c for c in earlier["curve"] if c["decisions"] < first and c["policy"] != args.start]
        rows = [r for r in earlier["rows"] if any(r["policy"] == c["policy"] for c in curve)] + rows
    for decisions, pol in points:
        total = sum(r["total_reward"] for r in rows if r["policy"] == pol)
        curve.append(dict(decisions=decisions, policy=pol, share_pct=100.0 * total / ref))
        print(f"{decisions:>9} decisions  {100.0 * total / ref:6.1f} % of {args.reference}  ({pol})")
    curve.sort(key=lambda c: c["decisions"])
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(dict(seeds=seeds, env=fields, reference=args.reference,
                                                        curve=curve, rows=rows,
                                                        wall_s=time.perf_counter() - t0), indent=1))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=120)
    ax.plot([c["decisions"] for c in curve], [c["share_pct"] for c in curve], "o-", color="C0", label="trained (argmax)")
    ax.axhline(100.0, color="k", lw=1, ls="--", label=f"{args.reference} (best heuristic)")
    ax.axhline(110.0, color="C3", lw=1, ls=":", label="goal: 110 %")
    ax.set_xlabel("decisions trained on (PPO)")
    ax.set_ylabel(f"total reward, % of {args.reference}")
    ax.set_title(f"Ring-{args.sats}, 15-orbit episodes, {len(seeds)} held-out seeds (rate U[100, 1000]/h)", fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out)
    print(f"wrote {out} ({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
