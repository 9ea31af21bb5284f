"""Time to a good policy: held-out share of greedy's reward against the training wall time of each
recipe (behaviour cloning, then PPO), drawn for several recipes in one figure (issue 29, item 4).

The points live in one JSON file (``--data``, default ``docs/data/time_to_policy.json``): per recipe its
cloning time (``bc_s``: playing the teacher's episodes and fitting) and points, each a policy of the
recipe evaluated on held-out episodes (``share_pct`` of the reference's total reward on the same
episodes), the PPO decisions it had trained on and the PPO loop's wall time to it (the run's
``counters/wall_s`` log). Wall time on the figure = ``bc_s`` + the PPO wall time.

    # a run's kept checkpoints, evaluated by train/eval_curve.py, timed from its logs:
    python train/time_to_policy.py from-curve --name "1-hour recipe" --bc-report runs/r1h/bc/checkpoint.json \\
        --run runs/r1h/ppo --curve docs/figures/training_r1h_curve.json
    # one evaluated policy whose run is gone (its decisions and wall time read from its logs):
    python train/time_to_policy.py from-eval --name "old recipe" --bc-s 759 --decisions 3006484 --wall-s 9591.6 \\
        --eval docs/eval/ring6_heldout.json --policy checkpoint:runs/ring6-slots-bc-ppo/checkpoints/ckpt_001400.pt
    python train/time_to_policy.py plot --out docs/figures/time_to_policy.png
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout

from tipcue.rl.plotting import read_scalar  # noqa: E402

DEFAULT_DATA = Path("docs/data/time_to_policy.json")


def wall_s_at(run: Path, decisions: int) -> float:
    """The PPO loop's wall time when the run had trained on ``decisions`` (its ``counters/wall_s`` row
    of that step; 0 at 0)."""
    if decisions == 0:
        return 0.0
    steps, wall = read_scalar(run, "counters/wall_s")
    if steps.size == 0:
        raise SystemExit(f"{run} has no counters/wall_s log: it is not a train/ppo.py run folder with CSV logs")
    hit = steps == decisions
    if not hit.any():
        raise SystemExit(f"{run}'s counters/wall_s log has no row at {decisions} decisions")
    return float(wall[hit][0])


def _load(data: Path) -> dict:
    return json.loads(data.read_text()) if data.exists() else {"recipes": []}


def _recipe(doc: dict, name: str, description: str | None, bc_s: float) -> dict:
    for r in doc["recipes"]:
        if r["name"] == name:
            if abs(r["bc_s"] - bc_s) > 1e-6:
                raise SystemExit(f"recipe {name!r} has bc_s {r['bc_s']}, not {bc_s}")
            if description:
                r["description"] = description
            return r
    r = {"name": name, "description": description or "", "bc_s": bc_s, "points": []}
    doc["recipes"].append(r)
    return r


def _add(recipe: dict, point: dict) -> None:
    recipe["points"] = [p for p in recipe["points"] if p["decisions"] != point["decisions"]] + [point]
    recipe["points"].sort(key=lambda p: p["decisions"])


def _save(doc: dict, data: Path) -> None:
    data.parent.mkdir(parents=True, exist_ok=True)
    data.write_text(json.dumps(doc, indent=1) + "\n")


def from_curve(args) -> None:
    report = json.loads(Path(args.bc_report).read_text())
    bc_s = float(report["collect_wall_s"]) + float(report["wall_s"])
    curve = json.loads(Path(args.curve).read_text())
    doc = _load(args.data)
    recipe = _recipe(doc, args.name, args.description, bc_s)
    for c in curve["curve"]:
        _add(recipe, {"decisions": int(c["decisions"]), "ppo_wall_s": wall_s_at(Path(args.run), int(c["decisions"])),
                      "share_pct": float(c["share_pct"]), "episodes": len(curve["seeds"]),
                      "first_seed": int(curve["seeds"][0]), "source": f"{args.curve}#{c['policy']}"})
    _save(doc, args.data)


def from_eval(args) -> None:
    ev = json.loads(Path(args.eval).read_text())
    stats = ev["summary"]["stats"]
    if args.policy not in stats:
        raise SystemExit(f"{args.eval} has no policy {args.policy!r}; it has {sorted(stats)}")
    doc = _load(args.data)
    recipe = _recipe(doc, args.name, args.description, float(args.bc_s))
    _add(recipe, {"decisions": int(args.decisions), "ppo_wall_s": float(args.wall_s),
                  "share_pct": float(stats[args.policy]["share_of_reference_pct"]),
                  "episodes": int(stats[args.policy]["n"]), "first_seed": int(ev["summary"]["seeds"][0]),
                  "source": f"{args.eval}#{args.policy}"})
    _save(doc, args.data)


def plot(args) -> None:
    doc = _load(args.data)
    if not doc["recipes"]:
        raise SystemExit(f"{args.data} holds no recipe")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_t, ax_d) = plt.subplots(1, 2, figsize=(10.0, 3.8), dpi=120, sharey=True)
    for i, r in enumerate(doc["recipes"]):
        pts = r["points"]
        minutes = [(r["bc_s"] + p["ppo_wall_s"]) / 60.0 for p in pts]
        share = [p["share_pct"] for p in pts]
        ax_t.plot(minutes, share, "o-", color=f"C{i}", label=r["name"])
        ax_d.plot([p["decisions"] / 1e6 for p in pts], share, "o-", color=f"C{i}", label=r["name"])
    for ax in (ax_t, ax_d):
        ax.axhline(100.0, color="k", lw=1, ls="--")
        ax.axhline(110.0, color="C3", lw=1, ls=":")
        ax.grid(alpha=0.3)
    ax_t.axvline(60.0, color="0.5", lw=1, ls="-.")
    ax_t.set_xlabel("training wall time on 2 cores [min] (cloning + PPO)")
    ax_d.set_xlabel("PPO decisions trained on [millions]")
    ax_t.set_ylabel("held-out reward, % of greedy")
    ax_t.legend(fontsize=8, loc="lower right")
    seeds = sorted({(p["episodes"], p["first_seed"]) for r in doc["recipes"] for p in r["points"]})
    fig.suptitle("Ring-6, 15-orbit episodes, rate U[100, 1000]/h; held-out episodes "
                 + ", ".join(f"{n} from seed {s}" for n, s in seeds) + "; dotted: 110 %, dash-dot: 1 hour",
                 fontsize=9)
    fig.tight_layout()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    print(f"wrote {out}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="train/time_to_policy.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--data", type=Path, default=DEFAULT_DATA, help="the points file")
    sub = p.add_subparsers(dest="command", required=True)
    c = sub.add_parser("from-curve", help="add a run's evaluated checkpoints (a train/eval_curve.py JSON)")
    c.add_argument("--name", required=True)
    c.add_argument("--description", default=None)
    c.add_argument("--bc-report", required=True, help="train/bc.py's report JSON (its collect and fit times)")
    c.add_argument("--run", required=True, help="the PPO run folder (its CSV logs)")
    c.add_argument("--curve", required=True, help="train/eval_curve.py's JSON of the run")
    e = sub.add_parser("from-eval", help="add one policy of a train/evaluate.py JSON")
    e.add_argument("--name", required=True)
    e.add_argument("--description", default=None)
    e.add_argument("--bc-s", type=float, required=True)
    e.add_argument("--decisions", type=int, required=True)
    e.add_argument("--wall-s", type=float, required=True, help="the PPO loop's wall time to it")
    e.add_argument("--eval", required=True)
    e.add_argument("--policy", required=True, help="its key in the evaluation")
    g = sub.add_parser("plot", help="draw every recipe")
    g.add_argument("--out", required=True)
    args = p.parse_args(argv)
    {"from-curve": from_curve, "from-eval": from_eval, "plot": plot}[args.command](args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
