"""Write a shipped policy's Markdown model card from its run's files: the cloning report, the PPO
run folder (config, CSV counters) and the held-out evaluation (train/evaluate.py --out).

    python train/model_card.py --name string6 --bc runs/bc-greedy-string6/checkpoint.json \\
        --run runs/string6-bc-ppo --evaluation docs/eval/string6_heldout.json \\
        --notes notes.md --out tipcue/policies/trained/string6.md

Every number in the card comes from those files; ``--notes`` (Markdown) adds what the numbers mean
(where it wins and loses), written by hand after reading the evaluation.
``python train/model_card.py finetune --name ring6-land --condition land --run runs/ring6-land-ft --evaluation
Ring-6=docs/eval/ring6-land_heldout_ring6.json --evaluation String-6=... --out tipcue/policies/trained/ring6-land.md``
writes the card of a policy fine-tuned on a scenario condition (train/scenario_finetune.sh).
``python train/model_card.py table ring6 string6 ...`` prints the shipped policies' summary table
(README, docs/training.md) from ``docs/eval/NAME_heldout.json``.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout

from train.eval_curve import decisions_at  # noqa: E402

INTERACTIONS_GOAL = 3_500_000  # the paper's 3.3-3.7 M environment interactions per policy


def _last(path: Path) -> float:
    with open(path) as f:
        rows = [r for r in csv.reader(f) if r]
    return float(rows[-1][1])


def _at_checkpoint(run_dir: Path, checkpoint: str) -> tuple[int, float]:
    """Decisions and training-loop seconds of a kept checkpoint ``.../checkpoints/ckpt_K.pt`` (its
    weights are those after update K - 1: :func:`train.eval_curve.decisions_at`)."""
    decisions = decisions_at(run_dir, int(Path(checkpoint).stem.split("_")[1]))
    with open(run_dir / "csv" / "scalars" / "counters" / "wall_s.csv") as f:
        wall_s = {int(r[0]): float(r[1]) for r in csv.reader(f) if r}
    return decisions, wall_s[decisions]


def _label(policy: str, name: str, bc_path: str, run_dir: str) -> str:
    if policy.startswith("checkpoint:"):
        target = Path(policy.split(":", 1)[1])
        if target.parent.name == "checkpoints":  # a kept checkpoint of the run
            target = target.parent
        if target.parent.name == Path(run_dir).name:
            return f"**{name}** (BC + PPO, shipped)"
        if Path(target).parent.name == Path(bc_path).parent.name:
            return "behaviour clone of greedy (the start)"
    return policy


def _network(cfg: dict) -> str:
    sizes = " x ".join(str(h) for h in cfg["hidden"])
    if cfg.get("policy_arch", "mlp") == "slots":
        return (f"slot policy net (`policy_arch=\"slots\"`, `tipcue.rl.models.SlotPolicyNet`): one {sizes} "
                f"{cfg['activation']} scorer shared by the {cfg['n_obs_targets']} target slots, max-pooled context, "
                "a scan head")
    return f"policy MLP {sizes} {cfg['activation']}"


def card(name: str, bc: dict, run_dir: Path, evaluation: dict, notes: str = "", weights: Path | None = None,
         checkpoint: str | None = None) -> str:
    cfg = json.loads((run_dir / "config.json").read_text())
    scalars = run_dir / "csv" / "scalars"
    if checkpoint:  # a kept checkpoint (chosen on validation episodes), not the run's last
        decisions, wall_s = _at_checkpoint(run_dir, checkpoint)
    else:
        decisions = int(_last(scalars / "counters" / "decisions.csv"))
        wall_s = _last(scalars / "counters" / "wall_s.csv")
    rate = decisions / wall_s
    summary, rows = evaluation["summary"], evaluation["rows"]
    ref = summary["reference"]
    stats = summary["stats"]
    seeds = summary["seeds"]
    rates = sorted(r["rate"] for r in rows if r["policy"] == ref)
    n_obs = cfg["n_obs_targets"]
    observation = dict(cfg.get("env_options") or {}).get("observation", "paper")
    obs_size = 12 + 7 * n_obs + (4 + n_obs if observation == "plus" else 0)
    constellation, sats = cfg["constellation"], cfg["n_satellites"]
    shipped = next(p for p in stats if _label(p, name, cfg["init_from"], str(run_dir)).startswith("**"))
    s = stats[shipped]
    lines = [
        f"# Model card: `{name}`", "",
        f"A shared tasking policy for every satellite of a {constellation.capitalize()}-{sats} constellation, "
        "trained on the paper's configuration; loadable by name: "
        f"`tipcue.policies.make_policy(\"{name}\")`, `tipcue rollout --policy {name}`, "
        f"`tipcue bench --policies {name} greedy`.", "",
        "| | |", "|---|---|",
        f"| observation | {'the paper' + chr(39) + 's Table 1' if observation == 'paper' else 'Table 1 + the opt-in plus block'}: "
        f"{obs_size} floats, **N = {n_obs}** (needs `EnvConfig(n_obs_targets={n_obs}, observation=\"{observation}\")`; "
        "another N or variant is refused with an error naming them) |",
        f"| actions | Discrete({n_obs + 1}): image upcoming target i, or scan; argmax of the masked categorical |",
        f"| network | {_network(cfg)} (the value net is not "
        f"shipped){f'; weights `{weights.name}`, {weights.stat().st_size / 1e3:.0f} kB' if weights and weights.exists() else ''} |",
        f"| env trained on | {constellation}, S = {sats}, {cfg['comm']} communication, {cfg['episode_orbits']:g}-orbit "
        "episodes, target rate U[100, 1000]/h per episode, attitude profile `paper`, per-episode epoch and placement, "
        "drag (the defaults of `tipcue.EnvConfig`) |",
        f"| recipe | `train/paper_recipe.sh`: behaviour cloning of `{bc['teacher']}` ({bc['episodes']} teacher episodes, "
        f"{bc['decisions']:,} decisions; held-out accuracy {100 * bc['heldout_accuracy']:.1f} %, chance "
        f"{100 * bc['heldout_chance_accuracy']:.1f} %), then PPO from those weights: gamma {cfg['gamma']} /s with the "
        f"reward discounted to the step end, lambda {cfg['lmbda']}, clip {cfg['clip_eps']}, {cfg['epochs']} epochs x "
        f"minibatch {cfg['minibatch_size']} over {cfg['frames_per_batch']:,}-step batches, lr {cfg['lr']:g}, "
        f"{cfg['workers']} collector processes |",
        f"| decisions trained on | {decisions:,} by PPO (plus the {bc['decisions']:,} cloned) |",
        f"| wall time | {bc['collect_wall_s'] / 60:.1f} min teacher episodes + {bc['wall_s'] / 60:.1f} min cloning + "
        f"{wall_s / 60:.1f} min PPO, on 2 cores (what else ran on them: the notes) |",
        f"| throughput | {rate:.0f} decisions/s for the whole PPO loop as run (shared machine): "
        f"{INTERACTIONS_GOAL / 1e6:.1f} M decisions would take {INTERACTIONS_GOAL / rate / 3600:.1f} h at that rate |",
        "", f"## Evaluation ({len(seeds)} held-out {cfg['episode_orbits']:g}-orbit episodes, seeds "
        f"{seeds[0]}-{seeds[-1]}, rates {rates[0]:.0f}-{rates[-1]:.0f}/h)", "",
        f"| policy | total reward (mean ± std) | share of {ref} | paired difference vs {ref} (mean ± s.e.) | episodes better |",
        "|---|---|---|---|---|",
    ]
    for p, st in sorted(stats.items(), key=lambda kv: -kv[1]["mean"]):
        label = _label(p, name, cfg["init_from"], str(run_dir))
        diff = "" if p == ref else f"{st['paired_diff_mean']:+.1f} ± {st['paired_diff_se']:.1f}"
        better = "" if p == ref else f"{st['episodes_better']}/{st['n']}"
        lines.append(f"| {label}{' (the best heuristic)' if p == ref else ''} | {st['mean']:,.1f} ± {st['std']:,.1f} | "
                     f"{st['share_of_reference_pct']:.1f} % | {diff} | {better} |")
    lines += ["", f"Share of {ref}: **{s['share_of_reference_pct']:.1f} %** (the project's goal for the best Ring-6 "
              "policy is 110 %).", ""]
    return _with_notes_and_limits(lines, notes, (
        f"Trained on {constellation.capitalize()}-{sats}; it runs on any constellation and S (every satellite "
        "decides from its own observation). It is a research baseline for the paper's problem, not a flight policy."))


def _with_notes_and_limits(lines: list[str], notes: str, limits: str) -> str:
    """A card's text: ``lines``, the hand-written ``notes`` if any, then its intended use and limits."""
    if notes:
        lines += [notes.strip(), ""]
    return "\n".join(lines + ["## Intended use and limits", "", limits, ""])


def _paired(rows, a: str, b: str) -> dict:
    """``a``'s paired difference against ``b`` over the seeds both played: mean, s.e., better-in, n."""
    by = {}
    for r in rows:
        by.setdefault(r["policy"], {})[r["seed"]] = r["total_reward"]
    seeds = sorted(set(by[a]) & set(by[b]))
    diff = [by[a][k] - by[b][k] for k in seeds]
    n = len(diff)
    mean = sum(diff) / n
    se = (sum((d - mean) ** 2 for d in diff) / (n - 1)) ** 0.5 / n ** 0.5 if n > 1 else float("nan")
    return {"mean": mean, "se": se, "better": sum(d > 0 for d in diff), "n": n,
            "share_pct": 100.0 * sum(by[a][k] for k in seeds) / sum(by[b][k] for k in seeds)}


def finetune_card(name: str, condition: str, run_dir: Path, evaluations: dict, base: str = "ring6",
                  notes: str = "", weights: Path | None = None) -> str:
    """The card of ``base`` fine-tuned on a flight-like condition (train/scenario_finetune.sh): its run
    folder and its held-out evaluations, ``{"Ring-6": eval JSON, "String-6": ...}`` (the fine-tune,
    ``base`` and greedy on the same episodes)."""
    cfg = json.loads((run_dir / "config.json").read_text())
    scalars = run_dir / "csv" / "scalars"
    decisions = int(_last(scalars / "counters" / "decisions.csv"))
    wall_s = _last(scalars / "counters" / "wall_s.csv")
    options = dict(cfg.get("env_options") or {})
    fields = ", ".join(f"{k}={v!r}" for k, v in options.items())
    n_obs = cfg["n_obs_targets"]
    lines = [
        f"# Model card: `{name}`", "",
        f"`{base}` fine-tuned on the flight-like condition `{condition}` of docs/scenarios.md "
        f"(`EnvConfig({fields})`): a shared tasking policy for every satellite of a 6-satellite ring or string "
        "under that condition; loadable by name: "
        f"`tipcue.policies.make_policy(\"{name}\")`, `tipcue rollout --policy {name}`, "
        f"`tipcue bench --policies {name} greedy`.", "",
        "| | |", "|---|---|",
        f"| observation | the paper's Table 1: {12 + 7 * n_obs} floats, **N = {n_obs}** (needs "
        f"`EnvConfig(n_obs_targets={n_obs}, observation=\"paper\")`; another N or variant is refused with an error naming them) |",
        f"| actions | Discrete({n_obs + 1}): image upcoming target i, or scan; argmax of the masked categorical |",
        f"| network | {_network(cfg)} (the value net is not "
        f"shipped){f'; weights `{weights.name}`, {weights.stat().st_size / 1e3:.0f} kB' if weights and weights.exists() else ''} |",
        f"| env trained on | `{condition}` (`{fields}`), a mixture of Ring-6 and String-6 episodes "
        f"(`{cfg['env_mixture']}`, weighted by {cfg['mixture_weighting']}), {cfg['episode_orbits']:g}-orbit episodes, "
        "target rate U[100, 1000]/h per episode; otherwise the defaults of `tipcue.EnvConfig` |",
        f"| recipe | `train/scenario_finetune.sh {condition}`: `{base}`'s policy weights as the start (a new value net "
        f"trained alone for the first {cfg['value_warmup_updates']} updates), then PPO: gamma {cfg['gamma']} /s with the "
        f"reward discounted to the step end, lambda {cfg['lmbda']}, clip {cfg['clip_eps']}, {cfg['epochs']} epochs x "
        f"minibatch {cfg['minibatch_size']} over {cfg['frames_per_batch']:,}-frame batches, lr from {cfg['lr']:g} to "
        f"{cfg['lr_final']:g} on a line to {cfg['total_frames']:,} frames, {cfg['workers']} collector processes x "
        f"{cfg['envs_per_worker']} envs; the final checkpoint, fixed in advance |",
        f"| decisions trained on | {decisions:,} by PPO under `{condition}` (on top of `{base}`'s, under the paper's conditions) |",
        f"| wall time | {wall_s / 60:.1f} min of PPO loop on the 2-core machine ({decisions / wall_s:.0f} decisions/s) |",
        "",
    ]
    for constellation, evaluation in evaluations.items():
        summary, rows = evaluation["summary"], evaluation["rows"]
        ref, stats, seeds = summary["reference"], summary["stats"], summary["seeds"]
        mine = next(p for p in stats if p not in (base, ref))
        rates = sorted(r["rate"] for r in rows if r["policy"] == ref)
        lines += [f"## {constellation} under `{condition}` ({len(seeds)} held-out {cfg['episode_orbits']:g}-orbit "
                  f"episodes, seeds {seeds[0]}-{seeds[-1]}, rates {rates[0]:.0f}-{rates[-1]:.0f}/h)", "",
                  f"| policy | total reward (mean ± std) | share of {ref} | paired difference vs {ref} (mean ± s.e.) | "
                  "episodes better |", "|---|---|---|---|---|"]
        for p in (mine, base, ref):
            st = stats[p]
            label = f"**{name}**" if p == mine else f"`{p}`" + (" (trained on the paper's conditions)" if p == base else "")
            diff = "" if p == ref else f"{st['paired_diff_mean']:+.1f} ± {st['paired_diff_se']:.1f}"
            better = "" if p == ref else f"{st['episodes_better']}/{st['n']}"
            lines.append(f"| {label} | {st['mean']:,.1f} ± {st['std']:,.1f} | {st['share_of_reference_pct']:.1f} % | "
                         f"{diff} | {better} |")
        d = _paired(rows, mine, base)
        lines += ["", f"Against `{base}` on the same episodes: {d['mean']:+.1f} ± {d['se']:.1f} (s.e.), "
                  f"{d['share_pct']:.1f} % of its reward, better in {d['better']}/{d['n']}.", ""]
    return _with_notes_and_limits(lines, notes, (
        f"Fine-tuned for `{condition}` on 6-satellite rings and strings; it runs on any constellation, S and "
        "condition (every satellite decides from its own observation). The condition study, with the other "
        "policies: docs/scenarios.md. A research baseline, not a flight policy."))


def shipped_table(names: list[str], eval_dir: Path) -> str:
    """One row per shipped policy from its held-out evaluation (``EVAL_DIR/NAME_heldout.json``)."""
    lines = ["| policy | trained on | held-out episodes | reward (mean ± std) | greedy | share of greedy | "
             "paired difference (± s.e.) | episodes better | the clone's share |", "|---|---|---|---|---|---|---|---|---|"]
    for name in names:
        ev = json.loads((eval_dir / f"{name}_heldout.json").read_text())
        summary = ev["summary"]
        stats = summary["stats"]
        ppo = next(p for p in stats if "-bc-ppo" in p or p == name or p.startswith(f"{name} "))
        bc = next((p for p in stats if "bc-greedy" in p or p.startswith("behaviour clone")), None)
        env = summary["env"]
        s, g = stats[ppo], stats[summary["reference"]]
        lines.append(
            f"| `{name}` | {env['constellation']}-{env['n_satellites']} | {s['n']} | {s['mean']:,.1f} ± {s['std']:,.1f} | "
            f"{g['mean']:,.1f} ± {g['std']:,.1f} | **{s['share_of_reference_pct']:.1f} %** | "
            f"{s['paired_diff_mean']:+.1f} ± {s['paired_diff_se']:.1f} | {s['episodes_better']}/{s['n']} | "
            + (f"{stats[bc]['share_of_reference_pct']:.1f} % |" if bc else " |"))
    return "\n".join(lines)


def main(argv=None) -> int:
    if argv is None and len(sys.argv) > 1 and sys.argv[1] == "table":
        names = sys.argv[2:]
        print(shipped_table(names, Path("docs/eval")))
        return 0
    if argv is None and len(sys.argv) > 1 and sys.argv[1] == "finetune":
        f = argparse.ArgumentParser(prog="train/model_card.py finetune",
                                    description="the card of ring6 fine-tuned on a scenario condition")
        f.add_argument("--name", required=True)
        f.add_argument("--condition", required=True)
        f.add_argument("--run", required=True, help="the PPO run folder")
        f.add_argument("--evaluation", action="append", required=True, metavar="LABEL=JSON",
                       help="a held-out evaluation (train/evaluate.py --out), e.g. Ring-6=docs/eval/x.json; repeatable")
        f.add_argument("--notes", default=None)
        f.add_argument("--out", required=True)
        args = f.parse_args(sys.argv[2:])
        evaluations = {}
        for item in args.evaluation:
            label, _, path = item.partition("=")
            if not path:
                f.error(f"--evaluation must be LABEL=JSON, got {item!r}")
            evaluations[label] = json.loads(Path(path).read_text())
        notes = Path(args.notes).read_text() if args.notes else ""
        Path(args.out).write_text(finetune_card(args.name, args.condition, Path(args.run), evaluations, notes=notes,
                                                weights=Path(args.out).with_suffix(".pt")))
        print(f"wrote {args.out}")
        return 0
    p = argparse.ArgumentParser(prog="train/model_card.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--name", required=True)
    p.add_argument("--bc", required=True, help="the cloning report (train/bc.py writes it beside its checkpoint)")
    p.add_argument("--run", required=True, help="the PPO run folder")
    p.add_argument("--evaluation", required=True, help="train/evaluate.py --out JSON")
    p.add_argument("--notes", default=None, help="a Markdown file of hand-written notes to include")
    p.add_argument("--checkpoint", default=None,
                   help="the kept checkpoint shipped (RUN/checkpoints/ckpt_K.pt); default: the run's last")
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    notes = Path(args.notes).read_text() if args.notes else ""
    text = card(args.name, json.loads(Path(args.bc).read_text()), Path(args.run),
                json.loads(Path(args.evaluation).read_text()), notes, Path(args.out).with_suffix(".pt"),
                args.checkpoint)
    Path(args.out).write_text(text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
