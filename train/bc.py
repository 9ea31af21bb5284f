"""Behaviour cloning of a heuristic into the PPO networks (a kick-start for train/ppo.py).

Plays episodes with a teacher policy (``tipcue.policies``: greedy by default), fits the policy net
to its actions and the value net to the discounted returns that followed (semi-MDP, gamma per
simulated second, the reward at the end of each action), and writes a checkpoint that
``train/ppo.py --init-from OUT`` starts from. The env settings come from a train/ppo.py preset with
the same overrides (``--episode-orbits``, ``--target-rate-per-hour``, ``--env-option``...).

Examples::

    python train/bc.py --preset smoke --episode-orbits 15 --target-rate-per-hour none \\
        --teacher greedy --episodes 24 --out runs/bc-greedy/checkpoint.pt
    python train/ppo.py --preset smoke --episode-orbits 15 --target-rate-per-hour none \\
        --init-from runs/bc-greedy/checkpoint.pt --lr 1e-4 --run-dir runs/ring6-bc-ppo
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout

from tipcue.argtypes import Number, env_field, key_value, positive_float, positive_int  # noqa: E402
from tipcue.checks import Limits  # noqa: E402
from tipcue.rl.checkpoint import LoadError  # noqa: E402
from tipcue.rl.config import PRESETS, make_config  # noqa: E402


def _none_or(conv):
    def parse(text: str):
        return None if text.lower() in ("none", "null", "") else conv(text)

    return parse


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="train/bc.py", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--preset", choices=sorted(k for k, v in PRESETS.items() if v.get("env") == "tipcue"),
                   default="smoke", help="env settings and network sizes from this train/ppo.py preset")
    p.add_argument("--constellation", choices=["ring", "string"], default=None)
    sats, orbits, rate, seed = (env_field(f) for f in ("n_satellites", "episode_orbits", "target_rate_per_hour", "seed"))
    p.add_argument("--n-satellites", type=sats, default=None, help=f"{sats} (default: the preset's)")
    p.add_argument("--episode-orbits", type=orbits, default=None, help=f"{orbits} (default: the preset's)")
    p.add_argument("--target-rate-per-hour", type=_none_or(rate), default=argparse.SUPPRESS,
                   help=f"targets/hour, {rate}; none = U[100, 1000] per episode (default: the preset's)")
    p.add_argument("--env-option", dest="env_options", action="append", type=key_value, default=[],
                   metavar="KEY=VALUE", help="extra EnvConfig fields (repeatable)")
    p.add_argument("--hidden", default=None, help="network hidden sizes, e.g. 256,256 (default: the preset's)")
    p.add_argument("--teacher", default="greedy", help="a tipcue.policies name")
    p.add_argument("--episodes", type=positive_int, default=24,
                   help=f"teacher episodes, {positive_int} (the last 10%% are held out)")
    p.add_argument("--seed", type=seed, default=10_000, help=f"first episode seed, {seed} (keep apart from eval seeds)")
    p.add_argument("--jobs", type=positive_int, default=1,
                   help=f"processes playing teacher episodes, {positive_int} (same data for any)")
    p.add_argument("--epochs", type=positive_int, default=20, help=f"{positive_int}")
    p.add_argument("--lr", type=positive_float, default=1e-3, help=f"{positive_float}")
    p.add_argument("--minibatch-size", type=positive_int, default=1024, help=f"{positive_int}")
    value_coef = Number(Limits(0.0))
    p.add_argument("--value-coef", type=value_coef, default=1.0, help=f"{value_coef}")
    p.add_argument("--value-hidden", default=None, help="value net hidden sizes (default: the preset's, or --hidden)")
    p.add_argument("--policy-arch", choices=["mlp", "slots"], default=None,
                   help="policy network (default: the preset's; tipcue.rl.models)")
    p.add_argument("--teacher-data", metavar="NPZ", default=None,
                   help="the teacher's decisions: read from NPZ if it exists (same teacher, env and seeds), "
                        "else collected and written there")
    p.add_argument("--out", required=True, help="checkpoint file to write (a report JSON goes beside it)")
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return _main(args, parser)
    except LoadError as exc:  # a missing or damaged --teacher-data file: one line that names it
        parser.exit(2, f"{parser.prog}: error: {exc}\n")


def _main(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    import torch

    from tipcue.policies import make_policy
    from tipcue.rl.bc import TeacherData, clone, collect_teacher_data, save_cloned
    from tipcue.rl.ppo import env_options

    over = {}
    if args.constellation:
        over["constellation"] = args.constellation
    if args.n_satellites:
        over["n_satellites"] = args.n_satellites
    if args.episode_orbits:
        over["episode_orbits"] = args.episode_orbits
    if hasattr(args, "target_rate_per_hour"):
        over["target_rate_per_hour"] = args.target_rate_per_hour
    if args.env_options:
        over["env_options"] = dict(args.env_options)
    if args.hidden:
        over["hidden"] = tuple(int(x) for x in args.hidden.split(","))
    if args.value_hidden:
        over["value_hidden"] = tuple(int(x) for x in args.value_hidden.split(","))
    if args.policy_arch:
        over["policy_arch"] = args.policy_arch
    try:
        cfg = make_config(args.preset, **over)
        make_policy(args.teacher, cfg.n_obs_targets, seed=args.seed)  # an unknown name fails here, before any episode
    except LoadError:
        raise
    except ValueError as exc:
        parser.error(str(exc))
    torch.set_num_threads(cfg.threads)
    opts = env_options(cfg)
    t0 = time.perf_counter()

    def progress(ep, n, decisions, reward):
        print(f"teacher episode {ep}/{n}: {decisions} decisions, reward {reward:.1f} "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)

    about = dict(teacher=args.teacher, episodes=args.episodes, seed=args.seed, gamma=cfg.gamma, env_options=opts)
    if args.teacher_data and Path(args.teacher_data).exists():
        data = TeacherData.load(args.teacher_data, about)
        print(f"{data.n} decisions from {args.episodes} episodes read from {args.teacher_data}", flush=True)
    else:
        data = collect_teacher_data(opts, args.teacher, args.episodes, seed=args.seed, gamma=cfg.gamma,
                                    progress=progress, jobs=args.jobs)
        print(f"{data.n} decisions from {args.episodes} episodes in {data.wall_s:.0f} s", flush=True)
        if args.teacher_data:
            data.save(args.teacher_data, about)

    def log(epoch, n, loss):
        print(f"epoch {epoch}/{n}: cross-entropy {loss:.4f}", flush=True)

    model, report = clone(data, hidden=cfg.hidden, activation=cfg.activation, epochs=args.epochs, lr=args.lr,
                          minibatch_size=args.minibatch_size, value_coef=args.value_coef, seed=args.seed, log=log,
                          policy_arch=cfg.policy_arch, value_hidden=cfg.value_hidden)
    info = dict(teacher=args.teacher, episodes=args.episodes, first_seed=args.seed, decisions=data.n,
                teacher_reward_mean=float(sum(data.episode_rewards) / len(data.episode_rewards)),
                collect_wall_s=data.wall_s, env_options=opts, **report.as_dict())
    out = save_cloned(args.out, model, cfg, info)
    Path(out).with_suffix(".json").write_text(json.dumps(info, indent=2, default=str))
    print(json.dumps({k: v for k, v in info.items() if k != "env_options"}, default=str))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
