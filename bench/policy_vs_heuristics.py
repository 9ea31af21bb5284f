"""A policy against the best heuristic in every cell of a ``tipcue bench`` grid.

Reads the grid's ``results.csv`` (one row per episode) and, for each cell (constellation, S, rate,
comm) with episodes of the policy and of every heuristic named, the seeds they all played: the
policy's mean reward, the best heuristic's (the heuristic with the higher mean reward in that cell)
and the policy's share of it. Then the summed share over all those cells (the policy's total reward
over the best heuristics' total) and how many cells the policy is at or above the best heuristic.
Prints a Markdown table; ``--out`` also writes the cells as JSON.

    python bench/policy_vs_heuristics.py docs/data/bench-full/results.csv --policy general \\
        --heuristics greedy scan-when-few --out docs/data/bench-full/general_vs_heuristics.json
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections import defaultdict
from pathlib import Path

CELL = ("constellation", "n_satellites", "rate", "comm")


def cells(rows: list[dict], policy: str, heuristics: list[str]) -> list[dict]:
    """One dict per cell with episodes of ``policy`` and of all ``heuristics`` on common seeds."""
    reward = defaultdict(dict)  # (cell, policy) -> {seed: total reward}
    for r in rows:
        key = (r["constellation"], int(r["n_satellites"]), float(r["rate"]), r["comm"])
        reward[key, r["policy"]][int(r["seed"])] = float(r["total_reward"])
    out = []
    for key in sorted({k for k, _ in reward}):
        by = {p: reward.get((key, p), {}) for p in (policy, *heuristics)}
        seeds = sorted(set.intersection(*(set(v) for v in by.values())))
        if not seeds:
            continue
        mean = {p: sum(v[s] for s in seeds) / len(seeds) for p, v in by.items()}
        best = max(heuristics, key=lambda h: mean[h])
        out.append(dict(zip(CELL, key)) | {
            "seeds": seeds, "policy_reward": mean[policy], "best_heuristic": best,
            "best_heuristic_reward": mean[best],
            "share_pct": 100.0 * mean[policy] / mean[best] if mean[best] > 0 else float("nan"),
            "heuristics": {h: mean[h] for h in heuristics},
        })
    return out


def summary(table: list[dict]) -> dict:
    total = sum(c["policy_reward"] for c in table)
    best = sum(c["best_heuristic_reward"] for c in table)
    at_least = [c for c in table if c["policy_reward"] >= c["best_heuristic_reward"]]
    worst = min(table, key=lambda c: c["share_pct"]) if table else None
    return {"cells": len(table), "cells_at_or_above": len(at_least),
            "summed_share_pct": 100.0 * total / best if best > 0 else float("nan"),
            "lowest_cell": None if worst is None else {k: worst[k] for k in (*CELL, "share_pct", "best_heuristic")}}


def markdown(table: list[dict], policy: str) -> str:
    lines = [f"| constellation | S | rate /h | comm | seeds | `{policy}` | best heuristic | its reward | share |",
             "|---|---|---|---|---|---|---|---|---|"]
    for c in table:
        mark = "" if c["policy_reward"] >= c["best_heuristic_reward"] else " (below)"
        lines.append(f"| {c['constellation']} | {c['n_satellites']} | {c['rate']:.0f} | {c['comm']} | {len(c['seeds'])} | "
                     f"{c['policy_reward']:,.1f} | {c['best_heuristic']} | {c['best_heuristic_reward']:,.1f} | "
                     f"{c['share_pct']:.1f} %{mark} |")
    s = summary(table)
    lines.append("")
    lines.append(f"{s['cells_at_or_above']} of {s['cells']} cells at or above the best heuristic; summed over the "
                 f"cells, {s['summed_share_pct']:.1f} % of the best heuristics' reward.")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="bench/policy_vs_heuristics.py", description=__doc__.split("\n\n")[0])
    p.add_argument("results", help="a tipcue bench results.csv")
    p.add_argument("--policy", required=True)
    p.add_argument("--heuristics", nargs="+", default=["greedy", "scan-when-few"])
    p.add_argument("--out", default=None, help="also write the cells and the summary as JSON here")
    a = p.parse_args(argv)
    path = Path(a.results)
    if not path.is_file():
        p.exit(2, f"{p.prog}: error: {path}: no such file (the results.csv of a tipcue bench --out DIR)\n")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    names = {r["policy"] for r in rows}
    missing = [n for n in (a.policy, *a.heuristics) if n not in names]
    if missing:
        p.exit(2, f"{p.prog}: error: no episodes of {missing} in {path} (it has {sorted(names)})\n")
    table = cells(rows, a.policy, a.heuristics)
    print(markdown(table, a.policy))
    if a.out:
        Path(a.out).write_text(json.dumps({"policy": a.policy, "heuristics": a.heuristics, "summary": summary(table),
                                           "cells": table}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
