"""How much reward is left above a reference policy: an upper bound on any policy's share of it.

A policy can earn at most the priorities of the targets that had an imaging opportunity. The
reference's episode reward R and its I % (the share of those targets it imaged) give that ceiling
as ``R / (I % / 100)`` when the targets it missed carry its imaged targets' mean priority; greedy
prefers high priorities, so the missed ones carry less and the true ceiling is lower still: the
estimate is an upper bound. For each train/evaluate.py --out JSON, per policy: its share of the
reference's reward, the ceiling's share, and the part of the headroom (ceiling - reference) it took.

    python bench/headroom.py docs/eval/general_heldout_{ring6,string3,ring12,string6}.json
    python bench/headroom.py docs/eval/general_heldout_ring12.json --reference greedy --json out.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def headroom(evaluation: dict, reference: str = "greedy") -> dict:
    """``{"ceiling_pct", "n", "by_rate": [(rate, I %)], "policies": {policy: {"share_pct",
    "headroom_taken_pct"}}}`` of one evaluation (its rows: policy, seed, total_reward, imaged_pct, rate)."""
    rows = evaluation["rows"]
    ref = {r["seed"]: r for r in rows if r["policy"] == reference}
    if not ref:
        policies = sorted({r["policy"] for r in rows})
        raise ValueError(f"no rows of the reference {reference!r}; the policies: {policies}")
    if any(r["imaged_pct"] <= 0 for r in ref.values()):
        raise ValueError(f"{reference!r} imaged nothing in some episode: its ceiling is not defined")
    ref_total = sum(r["total_reward"] for r in ref.values())
    ceiling = sum(r["total_reward"] / (r["imaged_pct"] / 100.0) for r in ref.values())
    out = {"reference": reference, "n": len(ref), "ceiling_pct": 100.0 * ceiling / ref_total,
           "by_rate": sorted((r["rate"], r["imaged_pct"]) for r in ref.values()), "policies": {}}
    for policy in sorted({r["policy"] for r in rows} - {reference}):
        mine = {r["seed"]: r["total_reward"] for r in rows if r["policy"] == policy}
        seeds = sorted(set(mine) & set(ref))
        got = sum(mine[k] for k in seeds)
        base = sum(ref[k]["total_reward"] for k in seeds)
        cap = sum(ref[k]["total_reward"] / (ref[k]["imaged_pct"] / 100.0) for k in seeds)
        out["policies"][policy] = {"share_pct": 100.0 * got / base,
                                   "headroom_taken_pct": 100.0 * (got - base) / (cap - base) if cap > base else float("nan")}
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("evaluations", nargs="+", help="train/evaluate.py --out JSON files")
    p.add_argument("--reference", default="greedy")
    p.add_argument("--json", help="also write the numbers here")
    args = p.parse_args(argv)
    results = {}
    print(f"| evaluation | episodes | ceiling, % of {args.reference} | {args.reference}'s I %, lowest-highest | "
          f"policy: % of {args.reference}, headroom taken |")
    print("|---|---|---|---|---|")
    for path in args.evaluations:
        h = headroom(json.loads(Path(path).read_text()), args.reference)
        results[path] = h
        imaged = [i for _, i in h["by_rate"]]
        pol = "; ".join(f"{name}: {v['share_pct']:.1f} %, {v['headroom_taken_pct']:.0f} %"
                        for name, v in h["policies"].items())
        print(f"| {Path(path).name} | {h['n']} | {h['ceiling_pct']:.1f} % | {min(imaged):.1f}-{max(imaged):.1f} % | {pol} |")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
