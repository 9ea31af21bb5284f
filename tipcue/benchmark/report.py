"""Tables, figures and the paper's claims from a benchmark results table (matplotlib, no pyplot state).

Analogues of the paper's results (section 4 and 5), from ``out_dir/results.csv``:

* Table 2: total reward of each policy relative to a reference policy, mean ± std over the matched
  cells (same constellation, S, rate, seed, episode length), per constellation, with communication
  (and, as Table 2b, without).
* Figure 3: the policies compared on two cross-sections (ring at the rate nearest 500/h, string at the
  rate nearest 1000/h), each metric versus S.
* Figures 4a/4b/5a/5b: each metric versus S per rate for the focus policy: ring with / without
  communication, string with / without.
* Figure 6: unique and total images, communication over none, versus S per rate.
* Figure 7: scan-time fraction per satellite position in string constellations.
* Figure 8: orbit-by-orbit scan fraction per satellite, ring S = 6, 1000 targets/h.
* Figure 9: histogram of scan-to-image delays, ring S = 6, 1000 targets/h, by follower offset
  ``(imager - scanner) mod S`` (0: the scanner itself).
* The claims, checked per policy: I/K > 75 % for S >= 6; total reward grows faster than S with
  communication (R(S) > S R(1)); no communication is worse everywhere (S >= 2); and communication
  gives at least as many unique images everywhere (Figure 6's statement).
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
from collections import Counter, defaultdict
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .grid import BASELINES
from .runner import ResultsTable, follower_offsets

METRICS = (
    ("known_pct", "K %"),
    ("imaged_pct", "I %"),
    ("imaged_per_known_pct", "I/K %"),
    ("scan_fraction", "scan fraction"),
    ("total_reward", "ΣR (sum of rewards)"),
    ("reward_per_sat_rate", "ΣR / (S · rate)"),
)
SUMMARY_METRICS = ("known_pct", "imaged_pct", "imaged_per_known_pct", "scan_fraction", "total_reward",
                   "reward_per_sat_rate", "unique_images", "total_images", "decisions", "decision_latency_us",
                   "wall_s")
NOTES_BEGIN = "<!-- notes: kept when this page is regenerated -->"
NOTES_END = "<!-- end of notes -->"
FOLLOWER_LABELS = {0: "the scanner itself", 1: "1st follower", 2: "2nd follower", 3: "3rd follower"}


# ----------------------------------------------------------------------------- helpers
def _fmt(x, nd=1) -> str:
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{nd}f}"


def _group(rows, keys):
    out = defaultdict(list)
    for r in rows:
        out[tuple(r[k] for k in keys)].append(r)
    return out


def _mean_std(values):
    v = np.asarray([x for x in values if not (isinstance(x, float) and math.isnan(x))], dtype=float)
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=0))


def _nearest(values, target):
    values = sorted(set(values))
    return min(values, key=lambda v: (abs(v - target), -v)) if values else None


def _new_figure(nrows, ncols, w=4.2, h=3.2):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w * ncols, h * nrows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def _s_axis(ax, sats):
    ax.set_xscale("log")
    ax.set_xticks(sats)
    ax.set_xticklabels([str(s) for s in sats])
    ax.minorticks_off()
    ax.set_xlabel("satellites S")
    ax.grid(True, alpha=0.3)


@dataclasses.dataclass
class Claim:
    key: str
    statement: str
    policy: str
    holds: bool | None  # None: not testable on these results
    detail: str

    def line(self) -> str:
        tag = {True: "HOLDS", False: "FAILS", None: "N/A  "}[self.holds]
        return f"[{tag}] {self.policy:>15}: {self.statement} -- {self.detail}"


@dataclasses.dataclass
class Report:
    rows: list
    main_orbits: float
    figures: dict  # name -> Path
    tables: dict  # name -> markdown text
    claims: list
    focus: str
    reference: str
    #: further Table 2 references (their tables: ``table2_NAME``, ``table2b_NAME``)
    also_references: tuple = ()

    @property
    def claims_text(self) -> str:
        return "\n".join(c.line() for c in self.claims)


# ----------------------------------------------------------------------------- matching cells
#: The fields that make two results rows the same episode setting (rows differ in policy and comm).
MATCH_FIELDS = ("constellation", "n_satellites", "rate", "seed", "episode_orbits")


def match_key(row: dict, without: tuple = ()) -> tuple:
    """``row``'s values of :data:`MATCH_FIELDS`, less ``without``: the one key of matched cells."""
    return tuple(row[f] for f in MATCH_FIELDS if f not in without)


#: The paper's focus cell (Figures 8 and 9): ring S = 6 at 1000 targets/h with communication.
FOCUS_CELL = {"constellation": "ring", "n_satellites": 6, "rate": 1000.0, "comm": "free"}
FOCUS_TEXT = "ring S = 6, 1000/h, comm"


# ----------------------------------------------------------------------------- tables
def relative_reward_table(rows, reference: str, comm: str = "free"):
    """``{policy: {"ring"|"string"|"all": (mean, std, n)}}``: 100 x R_policy / R_reference over the
    matched cells with ``comm`` (cells whose reference reward is 0 are left out)."""
    ref = {match_key(r): r["total_reward"] for r in rows if r["policy"] == reference and r["comm"] == comm}
    ratios = defaultdict(lambda: defaultdict(list))
    for r in rows:
        if r["comm"] != comm:
            continue
        base = ref.get(match_key(r))
        if not base:
            continue
        x = 100.0 * r["total_reward"] / base
        ratios[r["policy"]][r["constellation"]].append(x)
        ratios[r["policy"]]["all"].append(x)
    out = {}
    for p, by in ratios.items():
        out[p] = {c: (*_mean_std(v), len(v)) for c, v in by.items()}
    return out


def _table2_markdown(table, reference, policies, comm) -> str:
    cols = [c for c in ("ring", "string", "all") if any(c in table.get(p, {}) for p in policies)]
    head = "| policy | " + " | ".join(c.capitalize() if c != "all" else "All" for c in cols) + " |"
    lines = [head, "|---" * (len(cols) + 1) + "|"]
    for p in policies:
        if p not in table:
            continue
        cells = []
        for c in cols:
            m, s, n = table[p].get(c, (math.nan, math.nan, 0))
            cells.append(f"{m:.1f} ± {s:.1f} (n={n})" if n else "n/a")
        name = f"**{p}**" if p == reference else p
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def summary_rows(rows):
    """Mean (and std) over seeds of the main metrics per (policy, constellation, comm, S, rate, orbits)."""
    keys = ("policy", "constellation", "comm", "n_satellites", "rate", "episode_orbits")
    out = []
    for k, rs in sorted(_group(rows, keys).items()):
        d = dict(zip(keys, k))
        d["seeds"] = len(rs)
        for m in SUMMARY_METRICS:
            d[m], d[m + "_std"] = _mean_std([r[m] for r in rs])
        out.append(d)
    return out


def _write_csv(path: Path, rows: list[dict]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    if not rows:
        path.write_text("")
        return path
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    return path


# ----------------------------------------------------------------------------- claims
def _comm_pairs(rows):
    """Matched (free, none) rows with S >= 2."""
    none = {match_key(r): r for r in rows if r["comm"] == "none"}
    return [(r, none[match_key(r)]) for r in rows
            if r["comm"] == "free" and r["n_satellites"] >= 2 and match_key(r) in none]


def _claim_ik75(rows):
    big = [r for r in rows if r["comm"] == "free" and r["n_satellites"] >= 6]
    if not big:
        return None, "no cell with S >= 6"
    ok = [r for r in big if r["imaged_per_known_pct"] > 75.0]
    worst = min(big, key=lambda r: r["imaged_per_known_pct"])
    by_s = {s: _mean_std([r["imaged_per_known_pct"] for r in big if r["n_satellites"] == s])[0]
            for s in sorted({r["n_satellites"] for r in big})}
    return len(ok) == len(big), (
        f"{len(ok)}/{len(big)} cells; lowest {worst['imaged_per_known_pct']:.1f} % "
        f"({worst['constellation']}-{worst['n_satellites']}, {worst['rate']:g}/h); mean by S: "
        + ", ".join(f"S={s}: {v:.1f} %" for s, v in by_s.items()))


def _claim_superlinear(rows):
    free = [r for r in rows if r["comm"] == "free"]
    base = {match_key(r, ("n_satellites",)): r["total_reward"] for r in free if r["n_satellites"] == 1}
    ratios = []
    for r in free:
        b = base.get(match_key(r, ("n_satellites",)))
        if r["n_satellites"] > 1 and b:
            ratios.append((r["total_reward"] / (r["n_satellites"] * b), r))
    if not ratios:
        return None, "needs S = 1 and S > 1 cells with comm"
    ok = [x for x, _ in ratios if x > 1.0]
    by_rs = defaultdict(list)
    for x, r in ratios:
        by_rs[(r["rate"], r["n_satellites"])].append(x)
    rates = sorted({k[0] for k in by_rs})
    per_rate = "; ".join(f"{rate:g}/h: " + ", ".join(
        f"S={s}: {np.mean(v):.2f}" for (rr, s), v in sorted(by_rs.items()) if rr == rate) for rate in rates)
    return len(ok) == len(ratios), (
        f"{len(ok)}/{len(ratios)} cells; R(S) / (S R(1)), mean over constellations and seeds, {per_rate}")


def _claim_nocomm(rows):
    pairs = _comm_pairs(rows)
    if not pairs:
        return None, "needs matched free / none cells with S >= 2"
    rew = [a["total_reward"] > b["total_reward"] for a, b in pairs]
    ipct = [a["imaged_pct"] > b["imaged_pct"] for a, b in pairs]
    a, b = min(pairs, key=lambda ab: ab[0]["total_reward"] / max(ab[1]["total_reward"], 1e-12))
    return all(rew) and all(ipct), (
        f"reward lower without comm in {sum(rew)}/{len(pairs)} cells, I % lower in {sum(ipct)}/{len(pairs)}; "
        f"smallest comm/none reward ratio {a['total_reward'] / max(b['total_reward'], 1e-12):.2f} "
        f"({a['constellation']}-{a['n_satellites']}, {a['rate']:g}/h)")


def _claim_unique(rows):
    pairs = _comm_pairs(rows)
    if not pairs:
        return None, "needs matched free / none cells with S >= 2"
    uniq = [a["unique_images"] >= b["unique_images"] for a, b in pairs]
    tot = [a["total_images"] >= b["total_images"] for a, b in pairs]
    return all(uniq), (f"{sum(uniq)}/{len(pairs)} cells; total images (with duplicates) also at least as many "
                       f"in {sum(tot)}/{len(pairs)}")


@dataclasses.dataclass(frozen=True)
class ClaimSpec:
    """One of the paper's claims: its key, its statement and its check on one policy's rows
    (``rows -> (holds or None when not testable, detail)``)."""

    key: str
    statement: str
    check: Callable[[list], tuple]


#: The paper's claims checked by the report, in its order.
CLAIMS = (
    ClaimSpec("ik75", "I/K > 75 % for S >= 6 (with comm)", _claim_ik75),
    ClaimSpec("superlinear", "reward grows faster than S with comm: R(S) > S x R(1)", _claim_superlinear),
    ClaimSpec("nocomm", "no comm is worse everywhere (S >= 2): lower reward and I %", _claim_nocomm),
    ClaimSpec("unique", "comm gives at least as many unique images (Fig. 6, S >= 2)", _claim_unique),
)


def check_claims(rows, policies=None, main_orbits=None) -> list[Claim]:
    """:data:`CLAIMS`, checked per policy on the cells with ``main_orbits``-orbit episodes."""
    if main_orbits is not None:
        rows = [r for r in rows if r["episode_orbits"] == main_orbits]
    policies = policies or sorted({r["policy"] for r in rows})
    claims = []
    for p in policies:
        pr = [r for r in rows if r["policy"] == p]
        for spec in CLAIMS:
            holds, detail = spec.check(pr)
            claims.append(Claim(spec.key, spec.statement, p, holds, detail))
    return claims


# ----------------------------------------------------------------------------- figures
def _lines_vs_s(ax, rows, metric, by, label_fmt, colors=None):
    groups = _group(rows, (by,))
    for i, (key, rs) in enumerate(sorted(groups.items())):
        per_s = _group(rs, ("n_satellites",))
        sats = sorted(s for (s,) in per_s)
        ms = [_mean_std([r[metric] for r in per_s[(s,)]]) for s in sats]
        mean = np.array([m for m, _ in ms])
        std = np.array([s for _, s in ms])
        kw = {"color": colors[key[0]]} if colors else {}
        ax.errorbar(sats, mean, yerr=std if np.any(std > 0) else None, marker="o", ms=3.5, capsize=2,
                    label=label_fmt(key[0]), **kw)


def fig_metrics_vs_s(rows, title, by, label_fmt, path, colors=None) -> Path | None:
    if not rows:
        return None
    sats = sorted({r["n_satellites"] for r in rows})
    fig, axes = _new_figure(2, 3)
    for ax, (metric, label) in zip(axes.flat, METRICS):
        _lines_vs_s(ax, rows, metric, by, label_fmt, colors)
        ax.set_ylabel(label)
        _s_axis(ax, sats)
        if metric == "total_reward" and all(r[metric] > 0 for r in rows):
            ax.set_yscale("log")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(title)
    return _save(fig, path)


def fig_images_ratio(rows, policy, path) -> Path | None:
    rows = [r for r in rows if r["policy"] == policy]
    none = {(r["constellation"], r["n_satellites"], r["rate"], r["seed"]): r for r in rows if r["comm"] == "none"}
    pairs = [(r, none[k]) for r in rows if r["comm"] == "free"
             and (k := (r["constellation"], r["n_satellites"], r["rate"], r["seed"])) in none]
    if not pairs:
        return None
    consts = sorted({a["constellation"] for a, _ in pairs})
    fig, axes = _new_figure(2, len(consts))
    for j, c in enumerate(consts):
        for i, (metric, label) in enumerate((("unique_images", "unique images"), ("total_images", "total images"))):
            ax = axes[i, j]
            cp = [(a, b) for a, b in pairs if a["constellation"] == c]
            for rate in sorted({a["rate"] for a, _ in cp}):
                by_s = defaultdict(list)
                for a, b in cp:
                    if a["rate"] == rate and b[metric] > 0:
                        by_s[a["n_satellites"]].append(a[metric] / b[metric])
                sats = sorted(by_s)
                ax.plot(sats, [np.mean(by_s[s]) for s in sats], marker="o", ms=3.5, label=f"{rate:g}/h")
            ax.axhline(1.0, color="k", lw=0.8, ls="--")
            _s_axis(ax, sorted({a["n_satellites"] for a, _ in cp}))
            ax.set_ylabel(f"{label}: comm / no comm")
            ax.set_title(f"{c}, {label}")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"Figure 6 analogue ({policy}): images with communication over without")
    return _save(fig, path)


def fig_string_positions(rows, policy, path) -> Path | None:
    rows = [r for r in rows if r["policy"] == policy and r["constellation"] == "string" and r["comm"] == "free"]
    if not rows:
        return None
    fig, axes = _new_figure(1, 1, w=6.0, h=4.0)
    ax = axes[0, 0]
    for s, rs in sorted(_group(rows, ("n_satellites",)).items()):
        per = np.array([r["scan_fraction_per_satellite"] for r in rs], dtype=float)  # [cells, S]
        pos = np.arange(1, s[0] + 1)
        mean, lo, hi = per.mean(0), per.min(0), per.max(0)
        line = ax.plot(pos, 100 * mean, marker="o", ms=3.5, label=f"S = {s[0]}")[0]
        if per.shape[0] > 1:
            ax.fill_between(pos, 100 * lo, 100 * hi, color=line.get_color(), alpha=0.15)
    ax.set_xlabel("position in the string (1 = leader)")
    ax.set_ylabel("scan-time fraction [%]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    rates = ", ".join(f"{x:g}" for x in sorted({r["rate"] for r in rows}))
    ax.set_title(f"Figure 7 analogue ({policy}): string, with communication;\nmean (band: min-max) over rates "
                 f"{rates}/h and seeds", fontsize=9)
    return _save(fig, path)


def _focus_cells(rows, policy):
    """``policy``'s rows of :data:`FOCUS_CELL`, those of its longest episodes."""
    rs = [r for r in rows if r["policy"] == policy and all(r[k] == v for k, v in FOCUS_CELL.items())]
    if not rs:
        return []
    longest = max(r["episode_orbits"] for r in rs)
    return [r for r in rs if r["episode_orbits"] == longest]


def fig_orbit_scan(rows, policy, path) -> Path | None:
    rs = _focus_cells(rows, policy)
    if not rs:
        return None
    per = np.array([r["scan_fraction_per_orbit"] for r in rs], dtype=float).mean(0)  # [orbits, S]
    fig, axes = _new_figure(1, 1, w=6.5, h=4.0)
    ax = axes[0, 0]
    orbits = np.arange(1, per.shape[0] + 1)
    for s in range(per.shape[1]):
        ax.plot(orbits, 100 * per[:, s], marker="o", ms=3, label=f"sat {s}")
    ax.set_xlabel("orbit")
    ax.set_ylabel("scan-time fraction [%]")
    ax.set_xticks(orbits)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, ncol=3)
    ax.set_title(f"Figure 8 analogue ({policy}): {FOCUS_TEXT}, {rs[0]['episode_orbits']:g} orbits, "
                 f"{len(rs)} seed(s)", fontsize=9)
    return _save(fig, path)


def delay_shares(table: ResultsTable, rows, policy):
    """Delays [s] and follower offsets of the imaged targets of ``policy``'s :data:`FOCUS_CELL` rows."""
    delays, offs = [], []
    for r in _focus_cells(rows, policy):
        d = table.details(r["cell_id"])
        if d is None:
            continue
        o = follower_offsets(d["imager"], d["scanner"], FOCUS_CELL["n_satellites"])
        keep = o >= 0
        delays.append(np.asarray(d["scan_to_image_delay_s"], dtype=float)[keep])
        offs.append(o[keep])
    if not delays:
        return np.zeros(0), np.zeros(0, dtype=np.int64)
    return np.concatenate(delays), np.concatenate(offs)


def fig_delay_histogram(table, rows, policy, path):
    delays, offs = delay_shares(table, rows, policy)
    if delays.size == 0:
        return None, {}
    shares = {k: float(np.mean(offs == k)) for k in range(4)}
    shares["1-3"] = float(np.mean((offs >= 1) & (offs <= 3)))
    shares["n"] = int(delays.size)
    fig, axes = _new_figure(1, 1, w=7.0, h=4.0)
    ax = axes[0, 0]
    lo = max(1.0, float(delays[delays > 0].min()) if np.any(delays > 0) else 1.0)
    bins = np.geomspace(lo * 0.9, max(delays.max(), lo) * 1.1, 50)
    groups = [(delays[offs == k], f"{FOLLOWER_LABELS[k]} ({100 * shares[k]:.1f} %)") for k in range(4)]
    rest = delays[offs >= 4]
    groups.append((rest, f"later followers ({100 * rest.size / delays.size:.1f} %)"))
    ax.hist([g for g, _ in groups], bins=bins, stacked=True, label=[lbl for _, lbl in groups])
    ax.set_xscale("log")
    ax.set_xlabel("scan-to-image delay [s]")
    ax.set_ylabel("imaged targets")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, title="imaged by")
    ax.set_title(f"Figure 9 analogue ({policy}): {FOCUS_TEXT}; {delays.size} imaged targets:\n"
                 f"{100 * shares[0]:.1f} % imaged by the scanner itself, {100 * shares['1-3']:.1f} % by the next "
                 f"three followers", fontsize=9)
    return _save(fig, path), shares


# ----------------------------------------------------------------------------- the report
def _main_orbits(rows):
    counts = Counter(r["episode_orbits"] for r in rows)
    return counts.most_common(1)[0][0] if counts else None


def build_report(out_dir, figures_dir=None, focus: str = "greedy", reference: str = "greedy",
                 main_orbits: float | None = None, also_references=()) -> Report:
    """Read ``out_dir/results.csv`` (or its committed ``results.csv.gz``); write figures (PNG) to
    ``figures_dir`` (default ``out_dir/figures``) and tables (Markdown + CSV) to ``out_dir``; return them
    with the claims checks. Table 2 is relative to ``reference``, and again to each of
    ``also_references`` (``table2_NAME`` / ``table2b_NAME``)."""
    out_dir = Path(out_dir)
    table = ResultsTable(out_dir)
    all_rows = table.rows()
    if not all_rows:
        raise ValueError(f"no results in {table.path}: run the benchmark first")
    figures_dir = Path(figures_dir) if figures_dir is not None else out_dir / "figures"
    main_orbits = main_orbits if main_orbits is not None else _main_orbits(all_rows)
    rows = [r for r in all_rows if r["episode_orbits"] == main_orbits]
    order = {p: i for i, p in enumerate(BASELINES)}
    policies = sorted({r["policy"] for r in rows}, key=lambda p: (p != reference, order.get(p, len(order)), p))
    if focus not in policies:
        focus = reference if reference in policies else policies[0]
    colors = {}
    figs, tables = {}, {}

    also_references = tuple(r for r in dict.fromkeys(also_references) if r != reference)
    missing = [r for r in also_references if r not in policies]
    if missing:
        raise ValueError(f"Table 2 references {missing} have no {main_orbits:g}-orbit rows in {table.path}; "
                         f"the policies there: {policies}")

    # Tables.
    table2s = [(reference, comm, name) for comm, name in (("free", "table2"), ("none", "table2b"))]
    table2s += [(ref, comm, f"{name}_{ref}") for ref in also_references for comm, name in (("free", "table2"), ("none", "table2b"))]
    for ref, comm, name in table2s:
        t2 = relative_reward_table(rows, ref, comm)
        if t2:
            tables[name] = _table2_markdown(t2, ref, policies, comm)
            (out_dir / f"{name}.md").write_text(tables[name] + "\n")
            _write_csv(out_dir / f"{name}.csv", [
                {"policy": p, "constellation": c, "mean_pct": v[0], "std_pct": v[1], "n": v[2]}
                for p in policies if p in t2 for c, v in t2[p].items()])
    summ = summary_rows(all_rows)
    _write_csv(out_dir / "summary.csv", summ)
    tables["latency"] = _latency_markdown(all_rows, policies)
    tables["reward_by_s"] = _reward_by_s_markdown(rows, policies)

    # Figures.
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    for i, p in enumerate(policies):
        colors[p] = cmap(i % 10)
    free = [r for r in rows if r["comm"] == "free"]
    rates = sorted({r["rate"] for r in rows})
    parts = []
    for const, target in (("ring", 500.0), ("string", 1000.0)):
        rate = _nearest([r["rate"] for r in free if r["constellation"] == const], target)
        if rate is not None:
            parts.append((const, rate))
    for idx, (const, rate) in zip("ab", parts):
        sel = [r for r in free if r["constellation"] == const and r["rate"] == rate]
        p = fig_metrics_vs_s(sel, f"Figure 3{idx} analogue: policies on {const}, {rate:g} targets/h, comm",
                             "policy", str, figures_dir / f"fig3{idx}_{const}_{rate:g}.png", colors)
        if p:
            figs[f"fig3{idx}"] = p
    rate_colors = {r: cmap(i % 10) for i, r in enumerate(rates)}
    for name, const, comm in (("fig4a", "ring", "free"), ("fig4b", "ring", "none"),
                              ("fig5a", "string", "free"), ("fig5b", "string", "none")):
        sel = [r for r in rows if r["policy"] == focus and r["constellation"] == const and r["comm"] == comm]
        comm_txt = "with communication" if comm == "free" else "without communication"
        p = fig_metrics_vs_s(sel, f"Figure {name[3:]} analogue ({focus}): {const} {comm_txt}",
                             "rate", lambda r: f"{r:g} targets/h", figures_dir / f"{name}_{const}_{comm}_{focus}.png",
                             rate_colors)
        if p:
            figs[name] = p
    for name, fn in (("fig6", fig_images_ratio), ("fig7", fig_string_positions)):
        p = fn(rows, focus, figures_dir / f"{name}_{focus}.png")
        if p:
            figs[name] = p
    p = fig_orbit_scan(all_rows, focus, figures_dir / f"fig8_{focus}.png")
    if p:
        figs["fig8"] = p
    p, shares = fig_delay_histogram(table, all_rows, focus, figures_dir / f"fig9_{focus}.png")
    if p:
        figs["fig9"] = p
        tables["fig9_shares"] = shares
    claims = check_claims(rows, policies, None)
    (out_dir / "claims.txt").write_text("\n".join(c.line() for c in claims) + "\n")
    return Report(all_rows, main_orbits, figs, tables, claims, focus, reference, also_references)


def _latency_markdown(rows, policies) -> str:
    lines = ["| policy | decision latency, mean [µs] | median [µs] | max [µs] | per call, mean [µs] | episodes |",
             "|---|---|---|---|---|---|"]
    for p in policies:
        lat = np.array([r["decision_latency_us"] for r in rows if r["policy"] == p], dtype=float)
        call = np.array([r["policy_call_latency_us"] for r in rows if r["policy"] == p], dtype=float)
        lat, call = lat[np.isfinite(lat)], call[np.isfinite(call)]
        if lat.size:
            lines.append(f"| {p} | {lat.mean():.1f} | {np.median(lat):.1f} | {lat.max():.1f} | {call.mean():.1f} | "
                         f"{lat.size} |")
    return "\n".join(lines)


def _reward_by_s_markdown(rows, policies) -> str:
    """Mean total reward per policy, constellation and S at the highest rate, with communication."""
    free = [r for r in rows if r["comm"] == "free"]
    if not free:
        return ""
    rate = max(r["rate"] for r in free)
    sats = sorted({r["n_satellites"] for r in free})
    consts = sorted({r["constellation"] for r in free})
    head = "| policy | constellation | " + " | ".join(f"S={s}" for s in sats) + " |"
    lines = [head, "|---" * (len(sats) + 2) + "|"]
    for p in policies:
        for c in consts:
            vals = []
            for s in sats:
                m, _ = _mean_std([r["total_reward"] for r in free if r["policy"] == p and r["constellation"] == c
                                  and r["n_satellites"] == s and r["rate"] == rate])
                vals.append(_fmt(m))
            lines.append(f"| {p} | {c} | " + " | ".join(vals) + " |")
    return f"Total reward ΣR at {rate:g} targets/h with communication (mean over seeds):\n\n" + "\n".join(lines)


def results_text(rows) -> str:
    """What a results table holds, axis by axis (for a page made from results without a grid)."""
    def values(key):
        return sorted({r[key] for r in rows}, key=lambda v: (isinstance(v, str), v))

    by_policy = Counter(r["policy"] for r in rows)
    head = f"{len(rows)} episodes in the results: " + ", ".join(f"{p} {n}" for p, n in sorted(by_policy.items()))
    axes = [f"{k}: {', '.join(f'{v:g}' if isinstance(v, float) else str(v) for v in values(k))}"
            for k in ("constellation", "n_satellites", "rate", "comm", "seed", "episode_orbits")]
    return "\n".join([head, *axes])


def write_markdown(report: Report, path, command: str, runtime_s: float | None = None, grid_text: str = "",
                   provenance: str = "") -> Path:
    """A results page (docs/results.md) with the tables, the figures and the claims checks.

    Hand-written notes between the page's notes markers are kept when it is regenerated."""
    path = Path(path)
    notes = ""
    if path.exists():
        old = path.read_text()
        if NOTES_BEGIN in old and NOTES_END in old:
            notes = old[old.index(NOTES_BEGIN) + len(NOTES_BEGIN):old.index(NOTES_END)].strip("\n")
    rel = {k: os.path.relpath(v, path.parent) for k, v in report.figures.items()}
    from tipcue.policies.registry import shipped_policies

    trained = sorted({r["policy"] for r in report.rows} & set(shipped_policies())
                     | {r["policy"] for r in report.rows if str(r["policy"]).startswith("checkpoint:")})
    title = "trained policies and baselines" if trained else "baseline policies"
    out = [f"# Benchmark results ({title})", "",
           "Generated by `tipcue bench`; regenerate this page, its figures and tables with:", "",
           "```bash", command, "```", ""]
    if grid_text:
        out += ["## The grid", "", "```text", grid_text, "```", ""]
    if runtime_s is not None:
        out += [f"Run time of the command above on this machine: **{runtime_s:.0f} s** "
                f"({runtime_s / 60:.1f} min), {len(report.rows)} episodes.", ""]
    if provenance:
        out += [provenance, ""]
    out += [NOTES_BEGIN, notes or "(notes written here are kept when the page is regenerated)", NOTES_END, ""]
    out += ["## Claims of the paper, checked on these results", "", "```text", report.claims_text, "```", ""]
    t2 = report.tables.get("table2")
    out += ["## Table 2 analogue: total reward relative to `%s` [%%]" % report.reference, "",
            f"Mean ± std over the matched cells ({report.main_orbits:g}-orbit episodes, every S, rate and seed), "
            "with communication:", "", t2 or "n/a", ""]
    if report.tables.get("table2b"):
        out += ["Without communication:", "", report.tables["table2b"], ""]
    for ref in report.also_references:
        out += [f"### Relative to `{ref}` [%]", "", "With communication:", "",
                report.tables.get(f"table2_{ref}", "n/a"), ""]
        if report.tables.get(f"table2b_{ref}"):
            out += ["Without communication:", "", report.tables[f"table2b_{ref}"], ""]
    if report.tables.get("reward_by_s"):
        out += [report.tables["reward_by_s"], ""]
    out += ["## Decision latency (wall-clock time in the policy per decision)", "", report.tables["latency"], ""]
    captions = {
        "fig3a": "Figure 3a analogue: the policies compared, ring, with communication.",
        "fig3b": "Figure 3b analogue: the policies compared, string, with communication.",
        "fig4a": f"Figure 4a analogue: `{report.focus}` on the ring, with communication.",
        "fig4b": f"Figure 4b analogue: `{report.focus}` on the ring, without communication.",
        "fig5a": f"Figure 5 analogue: `{report.focus}` on the string, with communication.",
        "fig5b": f"Figure 5 analogue: `{report.focus}` on the string, without communication.",
        "fig6": "Figure 6 analogue: unique and total images, communication over none (> 1: more with comm).",
        "fig7": "Figure 7 analogue: scan-time fraction per position in the string.",
        "fig8": "Figure 8 analogue: orbit-by-orbit scan fraction of each satellite, ring S = 6, 1000 targets/h.",
        "fig9": "Figure 9 analogue: scan-to-image delays, ring S = 6, 1000 targets/h, by follower offset "
                "(imager - scanner) mod S.",
    }
    out += ["## Figures", ""]
    for k, cap in captions.items():
        if k in rel:
            out += [f"**{cap}**", "", f"![{k}]({rel[k]})", ""]
    sh = report.tables.get("fig9_shares")
    if sh:
        out += [f"Figure 9 shares ({sh['n']} imaged targets): imaged by the scanner itself {100 * sh[0]:.1f} %, by "
                f"the next three followers {100 * sh['1-3']:.1f} % (1st {100 * sh[1]:.1f} %, 2nd {100 * sh[2]:.1f} %, "
                f"3rd {100 * sh[3]:.1f} %); the paper's RL policy: 6.7 % and 59.4 %.", ""]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(out))
    return path
