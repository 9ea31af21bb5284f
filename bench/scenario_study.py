"""The flight-like scenarios study (issue 28): each new condition at its typical setting against the
paper's conditions, on 15-orbit Ring-6 and String-6 episodes at three rates, for greedy,
scan-when-few and the shipped policies; one command runs what is missing (resumable: each condition
is a ``tipcue bench`` grid in its own folder) and writes the page with its figure.

    python bench/scenario_study.py --out runs/scenarios --docs docs/scenarios.md --jobs 2
    python bench/scenario_study.py --out runs/scenarios --docs docs/scenarios.md --report-only

Each condition is a set of ``EnvConfig`` fields (the ``--env-option`` of ``tipcue bench``): the
episodes of one seed are the same targets and start in every condition that leaves the targets
alone, so a policy's loss against the paper's conditions is paired.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

#: (name, what it is, EnvConfig fields) of each condition, at its typical setting.
CONDITIONS = (
    ("paper", "the paper's conditions: free communication, uniform targets, no daylight constraint", ()),
    ("los", "line-of-sight links only (100 km above the Earth), no relaying", (("comm", "los"),)),
    ("los-relay", "line of sight, news relayed over the connected component", (("comm", "los"), ("comm_relay_hops", None))),
    ("los-relay-latency", "line of sight, relayed, 60 s latency per hop",
     (("comm", "los"), ("comm_relay_hops", None), ("comm_hop_latency_s", 60.0))),
    ("ground", "through the ten default ground stations (10 deg mask), 300 s on the ground",
     (("comm", "ground"), ("ground_delay_s", 300.0))),
    ("lossy", "free communication, each link of each broadcast lost with probability 0.3",
     (("comm_loss_probability", 0.3),)),
    ("cities", "targets near cities of >= 100,000 people (GeoNames), weighted by population, within 50 km",
     (("targets", "cities"),)),
    ("land", "targets uniform over land", (("targets", "land"),)),
    ("hotspots", "targets in bursts around Poisson events (1/h, 100 km, 3 h)", (("targets", "hotspots"),)),
    ("daylight", "optical images only with the Sun >= 10 deg above the target's horizon",
     (("daylight_min_sun_elevation_deg", 10.0),)),
)
POLICIES = ("greedy", "scan-when-few", "ring6", "string6")
#: The page's label of the policy fine-tuned on each condition, and the policy it was fine-tuned from
#: (train/scenario_finetune.sh): its reward under the paper's conditions is that policy's.
FINETUNED = "fine-tuned"
FINETUNE_BASE = "ring6"
#: Conditions that play the very episodes of another on Ring-6 and String-6, so share its fine-tune:
#: `los-relay` relays nothing more than `los` does there (every satellite's reward is the same, episode
#: for episode, in the study's rows).
FINETUNE_SHARED = {"los-relay": "los"}
RATES = (250.0, 500.0, 1000.0)
METRICS = (("known_pct", "K %"), ("imaged_pct", "I %"), ("imaged_per_known_pct", "I/K %"),
           ("total_reward", "reward"), ("scan_fraction", "scan fraction"))


def env_option_words(name: str) -> list[str]:
    """Condition ``name``'s EnvConfig fields as ``KEY=VALUE`` words (``--env-option`` values: each value as
    the Python literal :func:`tipcue.argtypes.key_value` reads back), or a ``ValueError`` naming the conditions."""
    for condition, _, options in CONDITIONS:
        if condition == name:
            return [f"{key}={value!r}" if not isinstance(value, str) else f"{key}={value}" for key, value in options]
    raise ValueError(f"unknown condition {name!r}; the conditions are {[c[0] for c in CONDITIONS]}")


def finetuned_name(condition: str) -> str:
    """The shipped name of ``FINETUNE_BASE`` fine-tuned on ``condition`` (``ring6-daylight``)."""
    return f"{FINETUNE_BASE}-{FINETUNE_SHARED.get(condition, condition)}"


def condition_policies(condition: str, policies, with_finetuned: bool = True) -> list[str]:
    """The policies a condition's grid plays: ``policies``, plus the fine-tune on it where one ships."""
    from tipcue.policies import available_policies

    out = list(policies)
    if with_finetuned and condition != "paper" and finetuned_name(condition) in available_policies():
        out.append(finetuned_name(condition))
    return out


def heldout_file(condition: str, constellation: str, eval_dir: Path = Path("docs/eval")) -> Path:
    """train/scenario_finetune.sh's held-out evaluation of the fine-tune on ``condition``."""
    return eval_dir / f"{finetuned_name(condition)}_heldout_{constellation}6.json"


def grid_of(condition, policies, seeds, orbits):
    from tipcue.benchmark.grid import Grid, normalize_env_options

    name, _, options = condition
    options = dict(options)
    comm = options.pop("comm", "free")
    return Grid(policies=tuple(policies), constellations=("ring", "string"), sats=(6,), rates=RATES, comms=(comm,),
                seeds=tuple(range(seeds)), episode_orbits=orbits, name=f"scenario-{name}",
                env_options=normalize_env_options(options))  # fmt: skip


def load(out: Path, conditions) -> dict:
    """Each condition's result rows; the fine-tune on a condition's rows carry the policy ``FINETUNED``
    (its name: ``finetuned_name``)."""
    from tipcue.benchmark.runner import ResultsTable

    rows = {c[0]: ResultsTable(out / c[0]).rows() for c in conditions if (out / c[0] / "results.csv").exists()}
    for name, table in rows.items():
        ft = finetuned_name(name)
        rows[name] = [dict(r, policy=FINETUNED) if r["policy"] == ft else r for r in table]
    return rows


def _mean(xs):
    xs = [x for x in xs if not (isinstance(x, float) and math.isnan(x))]
    return statistics.fmean(xs) if xs else math.nan


def episode_rewards(rows, policy: str, constellation: str) -> dict:
    """``{(constellation, rate, seed): total reward}`` of ``policy``'s episodes on ``constellation``."""
    return {(r["constellation"], r["rate"], r["seed"]): r["total_reward"] for r in rows
            if r["policy"] == policy and r["constellation"] == constellation}  # fmt: skip


def paper_rewards(paper_rows, policy: str, constellation: str) -> dict:
    """A policy's rewards under the paper's conditions: the fine-tunes' are their start's."""
    return episode_rewards(paper_rows, FINETUNE_BASE if policy == FINETUNED else policy, constellation)


def _share(pairs) -> float:
    """100 x the sum of the first over the sum of the second (the same episodes, paired)."""
    total = sum(b for _, b in pairs)
    return 100.0 * sum(a for a, _ in pairs) / total if pairs and total > 0 else math.nan


def findings(rows_by_condition: dict, policies) -> list[str]:
    """Bullets computed from the rows: each condition's dearest and cheapest for greedy, and where the
    trained policies stand against greedy."""
    out = []
    paper = rows_by_condition.get("paper", [])
    for constellation in ("ring", "string"):
        base = episode_rewards(paper, "greedy", constellation)
        loss = {}
        for name, rows in rows_by_condition.items():
            if name == "paper":
                continue
            got = episode_rewards(rows, "greedy", constellation)
            loss[name] = _share([(g, base[k]) for k, g in got.items() if k in base])
        if loss:
            worst, best = min(loss, key=loss.get), max(loss, key=loss.get)
            out.append(f"- {constellation.capitalize()}-6, greedy: the dearest condition is `{worst}` ({loss[worst]:.1f} % "
                       f"of its reward under the paper's conditions), the cheapest `{best}` ({loss[best]:.1f} %).")
        for policy in policies:
            if policy in ("greedy", "scan-when-few", FINETUNED):
                continue
            shares = {}
            for name, rows in rows_by_condition.items():
                mine, greedy = episode_rewards(rows, policy, constellation), episode_rewards(rows, "greedy", constellation)
                shares[name] = _share([(g, greedy[k]) for k, g in mine.items() if k in greedy])
            if shares:
                lo = min(shares, key=shares.get)
                out.append(f"- {constellation.capitalize()}-6, `{policy}` (trained on the paper's conditions) against "
                           f"greedy: {shares.get('paper', math.nan):.1f} % under the paper's conditions, "
                           f"{min(shares.values()):.1f} % at the least (`{lo}`), {max(shares.values()):.1f} % at the most.")
        gains = {}
        for name, rows in rows_by_condition.items():
            ft = episode_rewards(rows, FINETUNED, constellation)
            base = episode_rewards(rows, FINETUNE_BASE, constellation)
            greedy = episode_rewards(rows, "greedy", constellation)
            if ft and base and greedy:
                gains[name] = (_share([(g, greedy[k]) for k, g in ft.items() if k in greedy])
                               - _share([(g, greedy[k]) for k, g in base.items() if k in greedy]))
        if gains:
            up = [n for n, g in gains.items() if g > 0]
            hi, lo = max(gains, key=gains.get), min(gains, key=gains.get)
            out.append(f"- {constellation.capitalize()}-6, `{FINETUNE_BASE}` fine-tuned on each condition against "
                       f"`{FINETUNE_BASE}` (points of greedy's reward, these episodes): above it in {len(up)} of "
                       f"{len(gains)} conditions; the most `{hi}` ({gains[hi]:+.1f}), the least `{lo}` ({gains[lo]:+.1f}).")
    if not any(r["policy"] == FINETUNED for rows in rows_by_condition.values() for r in rows):
        out.append("- Policies fine-tuned on each condition (does fine-tuning recover what the paper's policy "
                   "loses?) are not in this study yet.")
    return out


def heldout_summary(path: Path) -> dict | None:
    """From train/scenario_finetune.sh's held-out evaluation ``path``: the fine-tune's and the base's
    share of greedy's reward, and the fine-tune's paired difference against the base (mean, s.e., the
    episodes it is better in, of n); ``None`` when there is no such file."""
    if not path.exists():
        return None
    rows = json.loads(path.read_text())["rows"]
    by = {}
    for r in rows:
        by.setdefault(r["policy"], {})[r["seed"]] = r["total_reward"]
    ft = [p for p in by if p not in (FINETUNE_BASE, "greedy")]
    if len(ft) != 1 or FINETUNE_BASE not in by or "greedy" not in by:
        raise ValueError(f"{path}: expected the fine-tune, {FINETUNE_BASE} and greedy, got policies {sorted(by)}")
    ft, base, greedy = by[ft[0]], by[FINETUNE_BASE], by["greedy"]
    seeds = sorted(set(ft) & set(base) & set(greedy))
    diff = [ft[k] - base[k] for k in seeds]
    n = len(diff)
    se = statistics.stdev(diff) / math.sqrt(n) if n > 1 else math.nan
    g = sum(greedy[k] for k in seeds)
    return {"n": n, "ft_pct": 100.0 * sum(ft[k] for k in seeds) / g, "base_pct": 100.0 * sum(base[k] for k in seeds) / g,
            "diff_mean": statistics.fmean(diff), "diff_se": se, "better": sum(d > 0 for d in diff)}


def heldout_lines(eval_dir: Path) -> list[str]:
    """The page's table of the fine-tunes on their held-out episodes (empty without any)."""
    from tipcue.policies import available_policies

    shipped = set(available_policies())
    table = []
    for name, _, _ in CONDITIONS:
        if name == "paper" or name in FINETUNE_SHARED:
            continue
        ft = finetuned_name(name)
        cells = [f"`{name}` (`{ft}`{'' if ft in shipped else ', not shipped: no better than ' + FINETUNE_BASE})"]
        found = False
        for constellation in ("ring", "string"):
            h = heldout_summary(heldout_file(name, constellation, eval_dir))
            if h is None:
                cells += ["–"] * 3
                continue
            found = True
            cells += [f"{h['ft_pct']:.1f} %", f"{h['base_pct']:.1f} %",
                      f"{h['diff_mean']:+.1f} ± {h['diff_se']:.1f}, better {h['better']}/{h['n']}"]
        if found:
            table.append("| " + " | ".join(cells) + " |")
    if not table:
        return []
    header = ["condition (fine-tune)", "Ring-6: fine-tune, % of greedy", f"Ring-6: `{FINETUNE_BASE}`",
              f"Ring-6: fine-tune - `{FINETUNE_BASE}` (mean ± s.e.)", "String-6: fine-tune", f"String-6: `{FINETUNE_BASE}`",
              f"String-6: fine-tune - `{FINETUNE_BASE}`"]
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + table


def write_page(out: Path, docs: Path, rows_by_condition: dict, policies, seeds: int, orbits: float,
               cost_s: dict, command: str, eval_dir: Path = Path("docs/eval")) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figures = docs.parent / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    paper = rows_by_condition.get("paper", [])
    reward = episode_rewards
    played = list(policies)
    if any(r["policy"] == FINETUNED for rows in rows_by_condition.values() for r in rows):
        policies = played + [FINETUNED]
    trained = ", ".join(f"`{p}`" for p in played)
    if FINETUNED in policies:
        trained += (f" and, in each condition, `{FINETUNE_BASE}` fine-tuned on it (`{FINETUNED}`: "
                    f"`{finetuned_name('CONDITION')}`, train/scenario_finetune.sh; its reward under the paper's conditions "
                    f"is `{FINETUNE_BASE}`'s)")

    lines = [
        "# Flight-like scenarios: communication, request distributions, daylight",
        "",
        "The paper ends by naming its future work: the system \"under more flight-like communication conditions",
        "and request distributions\". Each condition below is one setting of `EnvConfig` (its `--env-option`s),",
        f"played on {orbits:g}-orbit Ring-6 and String-6 episodes at {', '.join(f'{r:g}' for r in RATES)} targets/h,",
        f"seed{'s 0-' + str(seeds - 1) if seeds > 1 else ' 0'} (the same episodes in every condition that keeps the "
        "targets: paired), by " + trained + (" (the other" if FINETUNED in policies else " (the") + " trained ones trained on the paper's",
        "conditions). Regenerate (resumable: only the missing episodes are played):",
        "",
        "```bash",
        command,
        "```",
        "",
        "| condition | what | EnvConfig |",
        "|---|---|---|",
    ]
    for name, what, options in CONDITIONS:
        if name in rows_by_condition:
            opts = ", ".join(f"`{k}={v!r}`" for k, v in options) or "(the defaults)"
            lines.append(f"| `{name}` | {what} | {opts} |")
    lines += ["", "## Reward against the paper's conditions", "",
              "Each policy's total reward in the condition as a share of its own total under the paper's conditions on",
              "the same seeds and rates (sums over the episodes), and as a share of greedy's in that condition.", ""]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), sharey=True)
    for ax, constellation in zip(axes, ("ring", "string")):
        names = [c[0] for c in CONDITIONS if c[0] in rows_by_condition and c[0] != "paper"]
        width = 0.8 / max(len(policies), 1)
        header = ["condition"] + [f"{p}: of its paper reward / of greedy's" for p in policies]
        table = [f"### {constellation.capitalize()}-6", "", "| " + " | ".join(header) + " |",
                 "|" + "---|" * len(header)]
        for pi, policy in enumerate(policies):
            base = paper_rewards(paper, policy, constellation)
            shares = []
            for name in names:
                rows = rows_by_condition[name]
                got = reward(rows, policy, constellation)
                pairs = [(got[k], base[k]) for k in got if k in base]
                total = sum(b for _, b in pairs)
                shares.append(100.0 * sum(g for g, _ in pairs) / total if pairs and total > 0 else math.nan)
            ax.bar([i + pi * width for i in range(len(names))], shares, width, label=policy)
        for name in names:
            cells = [f"`{name}`"]
            for policy in policies:
                base = paper_rewards(paper, policy, constellation)
                got = reward(rows_by_condition[name], policy, constellation)
                greedy = reward(rows_by_condition[name], "greedy", constellation)
                own = _share([(g, base[k]) for k, g in got.items() if k in base])
                vs = _share([(g, greedy[k]) for k, g in got.items() if k in greedy])
                cells.append("–" if math.isnan(vs) else f"{own:.1f} % / {vs:.1f} %")
            table.append("| " + " | ".join(cells) + " |")
        lines += table + [""]
        ax.axhline(100.0, color="black", lw=0.8)
        ax.set_xticks([i + width * (len(policies) - 1) / 2 for i in range(len(names))], names, rotation=35,
                      ha="right", fontsize=8)  # fmt: skip
        ax.set_title(f"{constellation.capitalize()}-6: reward as % of the same policy's under the paper's conditions",
                     fontsize=9)  # fmt: skip
    axes[0].set_ylabel("% of the paper-conditions reward")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(figures / "scenarios_reward.png", dpi=110)
    plt.close(fig)
    lines += ["![reward per condition](figures/scenarios_reward.png)", "", "## What it shows", ""]
    lines += findings(rows_by_condition, policies)
    held = heldout_lines(eval_dir)
    if held:
        lines += ["", f"## Fine-tuned on each condition: held-out episodes", "",
                  f"`{FINETUNE_BASE}` fine-tuned on each condition (`train/scenario_finetune.sh CONDITION`: from "
                  f"`{FINETUNE_BASE}`'s weights, Ring-6 and String-6 episodes of the condition, 15 orbits, rate",
                  "U[100, 1000]/h, the final checkpoint fixed in advance), against the policy it started from and greedy on",
                  "held-out episodes of the condition (seeds 900000..., rate U[100, 1000]/h; "
                  f"`{eval_dir}/{finetuned_name('CONDITION')}_heldout_{{ring,string}}6.json`). "
                  f"`los-relay` plays `los`'s episodes here, so `{finetuned_name('los')}` serves both. A fine-tune ships "
                  f"by name when it beats greedy on both constellations and `{FINETUNE_BASE}` summed over them.", ""] + held
    lines += ["", "## Every metric", "",
              "Means over the rates and seeds: K % (of the targets with an opportunity, known), I % (imaged), I/K,",
              "the total reward and the scan fraction.", ""]
    header = ["condition", "constellation", "policy"] + [label for _, label in METRICS]
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name, _, _ in CONDITIONS:
        rows = rows_by_condition.get(name)
        if not rows:
            continue
        for constellation in ("ring", "string"):
            for policy in policies:
                sel = [r for r in rows if r["constellation"] == constellation and r["policy"] == policy]
                if sel:
                    vals = [_mean([r[m] for r in sel]) for m, _ in METRICS]
                    label = f"{FINETUNED} (`{finetuned_name(name)}`)" if policy == FINETUNED else policy
                    lines.append(f"| `{name}` | {constellation}-6 | {label} | "
                                 + " | ".join(f"{v:.3f}" if m == "scan_fraction" else f"{v:.1f}"
                                              for v, (m, _) in zip(vals, METRICS)) + " |")  # fmt: skip
    lines += ["", "## Cost", ""]
    total = sum(cost_s.values())
    if cost_s:
        lines.append(f"Wall time of the episodes played, 2 processes on the 2-core VM beside other work "
                     f"(`{out / 'cost.json'}`): {total / 60:.1f} min in all; "
                     + ", ".join(f"{k} {v / 60:.1f} min" for k, v in cost_s.items()) + ".")  # fmt: skip
        untimed = [name for name in rows_by_condition if name not in cost_s]
        if untimed:
            lines.append(f"Not timed: {', '.join(untimed)} (played over interrupted runs).")
    lines.append("")
    docs.write_text("\n".join(lines))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="runs/scenarios")
    p.add_argument("--docs", default="docs/scenarios.md")
    p.add_argument("--policies", nargs="+", default=list(POLICIES))
    p.add_argument("--conditions", nargs="+", default=[c[0] for c in CONDITIONS])
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--orbits", type=float, default=15.0)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--report-only", action="store_true")
    p.add_argument("--no-finetuned", action="store_true",
                   help=f"leave out the shipped fine-tunes ({finetuned_name('CONDITION')}) from the conditions' grids")
    p.add_argument("--print-env-options", metavar="CONDITION",
                   help="print the condition's EnvConfig fields as KEY=VALUE words (the --env-option values of "
                        "train/ppo.py, train/evaluate.py and tipcue bench) and exit")
    args = p.parse_args(argv)
    from tipcue.benchmark.runner import run_grid

    if args.print_env_options is not None:
        try:
            print(" ".join(env_option_words(args.print_env_options)))
        except ValueError as exc:
            p.error(str(exc))
        return 0
    unknown = sorted(set(args.conditions) - {c[0] for c in CONDITIONS})
    if unknown:
        p.error(f"unknown conditions {unknown}; the conditions are {[c[0] for c in CONDITIONS]}")
    conditions = [c for c in CONDITIONS if c[0] in args.conditions]
    out = Path(args.out)
    cost_file = out / "cost.json"  # each condition's wall seconds of episodes played, summed over runs
    cost = json.loads(cost_file.read_text()) if cost_file.exists() else {}
    if not args.report_only:
        for condition in conditions:
            t0 = time.perf_counter()
            played = condition_policies(condition[0], args.policies, not args.no_finetuned)
            summary = run_grid(grid_of(condition, played, args.seeds, args.orbits), out / condition[0],
                               jobs=args.jobs, progress=False)  # fmt: skip
            if summary.ran:
                cost[condition[0]] = cost.get(condition[0], 0.0) + time.perf_counter() - t0
                cost_file.write_text(json.dumps(cost, indent=1))
            print(f"{condition[0]}: {summary}", flush=True)
    policies = "" if list(args.policies) == list(POLICIES) else " --policies " + " ".join(args.policies)
    command = (f"python bench/scenario_study.py --out {args.out} --docs {args.docs} --seeds {args.seeds} "
               f"--orbits {args.orbits:g} --jobs {args.jobs}{policies}")  # fmt: skip
    write_page(out, Path(args.docs), load(out, CONDITIONS), args.policies, args.seeds, args.orbits, cost, command)
    print(f"wrote {args.docs}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
