"""Why targets go unimaged: one episode of a policy, its imageable targets sorted by what happened.

Of the targets with an imaging opportunity, each is imaged, never known to any satellite, or known
and missed. A known-and-missed target either had no window left once it was first revealed (no
policy could have imaged it after learning of it), or had windows left: for those, the windows'
length and how much of them the satellite spent in the scan action (a scan, once started, runs its
course: a window that opens and closes inside it is lost to that satellite).

    python bench/missed_targets.py --constellation string --sats 6 --rate 250 --seed 800004
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout


def scan_overlap_s(scans: np.ndarray, sat: np.ndarray, t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
    """Seconds of each interval ``[t0, t1]`` that satellite ``sat`` spent in the scan action ([K] each)."""
    out = np.zeros(t0.shape)
    for s in np.unique(sat):
        sc = scans[scans["sat"] == s]
        k = np.flatnonzero(sat == s)
        lo = np.maximum(sc["t_start_s"][None, :], t0[k, None])
        hi = np.minimum(sc["t_end_s"][None, :], t1[k, None])
        out[k] = np.clip(hi - lo, 0.0, None).sum(axis=1)
    return out


def missed_causes(sim) -> dict:
    """The episode's imageable targets by outcome, and the known-and-missed ones' remaining windows."""
    o = sim.target_outcomes()
    w = sim.windows
    scans = sim.log.table("scans")
    opportunity = o.has_opportunity
    imaged = opportunity & o.imaged
    unknown = opportunity & ~o.known_by_any
    missed = opportunity & o.known_by_any & ~o.imaged
    # the windows of missed targets still open (or to come) once the target was first revealed
    rows = np.flatnonzero(missed[w.target] & (w.t_close_s > o.first_reveal_s[w.target]))
    t0 = np.maximum(w.t_open_s[rows], o.first_reveal_s[w.target[rows]])
    t1 = w.t_close_s[rows]
    scanning = scan_overlap_s(scans, w.sat[rows], t0, t1) / np.maximum(t1 - t0, 1e-9)
    with_window = np.zeros(missed.shape, bool)
    with_window[w.target[rows]] = True
    imaged_rows = np.flatnonzero(imaged[w.target] & (w.t_close_s > o.first_reveal_s[w.target]))
    imaged_len = w.t_close_s[imaged_rows] - np.maximum(w.t_open_s[imaged_rows], o.first_reveal_s[w.target[imaged_rows]])
    total_scan = float(np.clip(scans["t_end_s"] - scans["t_start_s"], 0, None).sum()) / (sim.n_satellites * sim.t_s)
    return {
        "targets_with_opportunity": int(opportunity.sum()), "imaged": int(imaged.sum()), "never_known": int(unknown.sum()),
        "known_missed": int(missed.sum()), "known_missed_no_window_after_reveal": int((missed & ~with_window).sum()),
        "known_missed_with_windows": int((missed & with_window).sum()),
        "their_window_s_median": float(np.median(t1 - t0)) if rows.size else float("nan"),
        "imaged_targets_window_s_median": float(np.median(imaged_len)) if imaged_rows.size else float("nan"),
        "their_windows_mostly_scanning_share": float(np.mean(scanning > 0.9)) if rows.size else float("nan"),
        "scan_fraction": total_scan,
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--constellation", choices=["ring", "string"], default="string")
    p.add_argument("--sats", type=int, default=6)
    p.add_argument("--rate", type=float, default=250.0)
    p.add_argument("--seed", type=int, default=800_004)
    p.add_argument("--orbits", type=float, default=15.0)
    p.add_argument("--policy", default="greedy")
    p.add_argument("--json", help="append the result as one JSON line here")
    args = p.parse_args(argv)
    import tipcue
    from tipcue.env.loop import play_episode
    from tipcue.policies import config_for, make_policy

    cfg = tipcue.EnvConfig(constellation=args.constellation, n_satellites=args.sats, target_rate_per_hour=args.rate,
                           episode_orbits=args.orbits)
    policy = make_policy(args.policy, cfg.n_obs_targets, seed=args.seed)
    env = tipcue.parallel_env(config_for(args.policy, cfg, policy))
    play_episode(env, policy, seed=args.seed)
    result = {"policy": args.policy, "constellation": args.constellation, "sats": args.sats, "rate": args.rate,
              "seed": args.seed, **missed_causes(env.sim)}
    env.close()
    print(json.dumps(result, indent=1))
    if args.json:
        with open(args.json, "a") as f:
            f.write(json.dumps(result) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
