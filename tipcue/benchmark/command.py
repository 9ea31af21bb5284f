"""``tipcue bench``: arguments and the command (tipcue/cli.py holds only the subparser hook)."""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
import time
from pathlib import Path

from ..argtypes import add_env_arguments, env_field, env_overrides
from ..argtypes import positive_int as _positive_int
from ..mission.comm import COMM_MODES
from .grid import CONSTELLATIONS, Grid, paper_grid, quick_grid

DESCRIPTION = """\
Benchmark policies over a grid of episodes: policy x constellation (ring|string) x S x rate x comm
(free|none) x seed, episodes in parallel over processes, with a progress bar. Results are appended to
OUT/results.csv (one row per episode) and OUT/details/: a rerun skips finished episodes (resumable),
and an episode's metrics are identical when rerun with its seed. A results.csv.gz alone in OUT (a
table committed compressed) is read in its place, and unpacked beside it when more cells run. Then
the paper's Table 2 and Figures 3-9 analogues are written (PNG + Markdown/CSV) and its claims are
checked and printed.

Grids: the default is the paper's (4 baselines x ring|string x S in 1,2,3,6,12,24,36 x rate in
100,250,500,1000 x free|none x seeds 0,1,2, 15-orbit episodes: 1344 episodes, many hours on 2 cores);
--quick is S in 1,2,6,12 x rate in 500,1000 x one seed (0), 3-orbit episodes, plus one 15-orbit
Ring-6 @ 1000/h episode of the --focus policy for Figures 8 and 9 (129 episodes, a few minutes on 2
cores). Any axis option below replaces that axis of the chosen grid."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("grid")
    g.add_argument("--quick", action="store_true", help="the quick grid (a few minutes on 2 cores)")
    from ..policies import available_policies

    names = " ".join(p for p in available_policies() if not p.endswith(":..."))
    g.add_argument("--policies", nargs="+", metavar="P",
                   help=f"policies: {names}, or checkpoint:PATH (default: random greedy scan-when-few oracle)")
    g.add_argument("--constellations", nargs="+", choices=CONSTELLATIONS, metavar="C", help="ring and/or string")
    sats, rates, orbits = (env_field(f) for f in ("n_satellites", "target_rate_per_hour", "episode_orbits"))
    g.add_argument("--sats", nargs="+", type=sats, metavar="S", help=f"satellite counts, {sats}")
    g.add_argument("--rates", nargs="+", type=rates, metavar="R", help=f"target rates, {rates}")
    g.add_argument("--comms", nargs="+", choices=COMM_MODES, metavar="M",
                   help=f"communication modes, of {', '.join(COMM_MODES)} (the paper's: free and none; range "
                   "needs --env-option comm_range_km=...)")
    g.add_argument("--seeds", type=_positive_int, metavar="N", help=f"seeds 0 .. N-1, N {_positive_int}")
    g.add_argument("--orbits", type=orbits, metavar="X", help=f"episode length, {orbits}")
    g.add_argument("--no-focus", action="store_true",
                   help="without the 15-orbit Ring-6 @ 1000/h episodes added for Figures 8 and 9")
    g.add_argument("--list", action="store_true", help="print the grid and how much of it is done, run nothing")
    add_env_arguments(g)
    r = p.add_argument_group("running")
    r.add_argument("--out", metavar="DIR", help="results directory (default out/bench-quick or out/bench-paper; out/ is git-ignored)")
    r.add_argument("--jobs", type=_positive_int, default=None,
                   help=f"worker processes, {_positive_int} (default: CPU count)")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    o = p.add_argument_group("report")
    o.add_argument("--reference", default="greedy", help="Table 2's reference policy (default greedy)")
    o.add_argument("--also-reference", action="append", default=[], metavar="POLICY",
                   help="Table 2 again relative to this policy (repeatable; the paper's is its RL policy, "
                        "the project's greedy)")
    o.add_argument("--focus", default="greedy",
                   help="the policy of Figures 4-9 (and of the quick grid's 15-orbit episode; default greedy)")
    o.add_argument("--figures", metavar="DIR", help="where the figures go (default OUT/figures)")
    o.add_argument("--docs", metavar="PATH", help="also write a results page (Markdown) there, e.g. docs/results.md")
    o.add_argument("--no-report", action="store_true", help="run the grid only")
    o.add_argument("--report-only", action="store_true", help="make the report from OUT without running anything")


def grid_from_args(args) -> Grid:
    base = quick_grid() if args.quick else paper_grid()
    over = {}
    if args.policies:
        over["policies"] = tuple(args.policies)
    if args.constellations:
        over["constellations"] = tuple(args.constellations)
    if args.sats:
        over["sats"] = tuple(args.sats)
    if args.rates:
        over["rates"] = tuple(args.rates)
    if args.comms:
        over["comms"] = tuple(args.comms)
    if args.seeds:
        over["seeds"] = tuple(range(args.seeds))
    if args.orbits is not None:
        over["episode_orbits"] = args.orbits
    env_options = env_overrides(args)
    if env_options:
        over["env_options"] = env_options
    focus = ()
    if not args.no_focus and base.focus:  # the Figure 8/9 episodes, of the report's focus policy
        seeds = over.get("seeds", (0,))
        focus = tuple(dataclasses.replace(f, policies=(args.focus,), seeds=seeds, env_options=env_options)
                      for f in base.focus)
    if over or focus != base.focus:
        return dataclasses.replace(base, focus=focus, name=base.name + ("" if not over else " (modified)"), **over)
    return base


def run(args) -> int:
    from .runner import ResultsTable, run_grid

    grid = grid_from_args(args)
    out = Path(args.out) if args.out else Path("out") / ("bench-quick" if args.quick else "bench-paper")
    if args.list:
        done = ResultsTable(out).finished()
        cells = grid.cells()
        print(grid.describe())
        print(f"{sum(c.cell_id in done for c in cells)}/{len(cells)} done in {out}")
        return 0
    t0 = time.perf_counter()
    summary = None
    if not args.report_only:
        print(grid.describe())
        summary = run_grid(grid, out, jobs=args.jobs, progress=not args.no_progress)
        print(summary)
    if args.no_report:
        return 0
    from .report import build_report, results_text, write_markdown

    report = build_report(out, figures_dir=args.figures, focus=args.focus, reference=args.reference,
                          also_references=args.also_reference)
    elapsed = time.perf_counter() - t0
    print(f"\nTable 2 analogue (total reward relative to {args.reference} [%], with comm):")
    print(report.tables.get("table2", "n/a"))
    print("\nClaims:")
    print(report.claims_text)
    print(f"\nfigures: {', '.join(str(p) for p in report.figures.values())}")
    if args.docs:
        cmd = "tipcue bench " + " ".join(shlex.quote(a) for a in sys.argv[2:]) if sys.argv[1:2] == ["bench"] else \
            "tipcue bench ..."
        ran = summary.ran if summary else 0
        runtime = elapsed if (summary and summary.skipped == 0) else None
        provenance = "" if runtime is not None else (
            f"(Made from results partly or wholly computed earlier: {ran} of {len(report.rows)} episodes ran in "
            f"the invocation that wrote this page, which took {elapsed:.0f} s.)")
        grid_text = grid.describe() if not args.report_only else results_text(report.rows)
        path = write_markdown(report, args.docs, cmd, runtime, grid_text, provenance)
        print(f"wrote {path}")
    print(f"bench: {elapsed:.1f} s")
    return 0
