"""Would announcing each satellite's next image help? Greedy with and without its neighbours' claims.

The question behind issue 29's strings: in String-6, greedy ends 6.8 % of its decisions on a target a
neighbour imaged first (docs/training.md, "How much there is to gain above greedy"), and nothing in
the paper's observation says what a neighbour is about to image. This script adds that news through
the env's observation seam (``EnvConfig(observation=ClaimsObservation)``, tipcue.env.observing) and
plays greedy with and without it on the same episodes:

* ``ClaimsObservation``: N floats after Table 1, slot n = 1 when another satellite's action at the
  last broadcast was an image of slot n's target (each satellite announces its current target with its
  broadcast news: ``comm="free"``, every ``comm_period_s``), else 0. Without communication (``"none"``)
  nothing is heard: all 0. Other comm modes are refused (their links are not modelled here).
* ``greedy-claims``: greedy (tipcue.policies.GreedyPolicy) over the unclaimed slots only.

    python bench/claims_experiment.py --constellation string --sats 6 --episodes 10 --first-seed 800000 \\
        --out docs/data/claims_string6.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout

from tipcue.policies.heuristics import GreedyPolicy  # noqa: E402


class ClaimsObservation:
    """The claims block: ``[M, N]`` of 0/1 (see the module docstring). It follows the decisions table
    of the episode's event log with a cursor up to the last broadcast: ``claim[s]`` is satellite s's
    image target at that instant (-1: scanning or nothing)."""

    def __init__(self, n_satellites: int):
        self.claim = np.full(n_satellites, -1, dtype=np.int64)
        self.cursor = 0

    @classmethod
    def size(cls, n_obs: int) -> int:
        return n_obs

    @classmethod
    def bounds(cls, n_obs: int, episode_s: float):
        return np.zeros(n_obs, np.float32), np.ones(n_obs, np.float32)

    def on_scan(self, sim, sat, t_end_s, r_ecef_m, t_seen_s) -> None:
        pass

    def features(self, sim, sats: np.ndarray, rows: np.ndarray, counts: np.ndarray) -> np.ndarray:
        comm = sim.config.comm
        out = np.zeros(rows.shape, dtype=np.float32)
        if comm == "none":
            return out
        if comm != "free" or sim.config.comm_loss_probability or sim.config.comm_links is not None:
            raise ValueError(f"ClaimsObservation models comm 'free' (lossless, no custom links) or 'none', got {comm!r}")
        k_comm = sim.comm_period_k
        t_broadcast_s = (sim.k // k_comm) * k_comm * sim.control_period_s
        decisions = sim.log.rows["decisions"]
        t, ints = decisions.floats[: decisions.n, 0], decisions.ints[: decisions.n]
        n_actions = sim.n_obs + 1
        while self.cursor < t.size and t[self.cursor] <= t_broadcast_s:
            sat, action, target = ints[self.cursor]
            self.claim[sat] = target if action != n_actions - 1 else -1
            self.cursor += 1
        w = sim.windows
        valid = rows >= 0
        if not w.n_windows or not valid.any():
            return out
        target = w.target[np.where(valid, rows, 0)]                           # [M, N]
        others = np.where(np.arange(self.claim.size)[None, :] != sats[:, None], self.claim[None, :], -1)
        claimed = (target[:, :, None] == others[:, None, :]).any(axis=2) & valid
        out[claimed] = 1.0
        return out


class GreedyClaimsPolicy(GreedyPolicy):
    """Greedy over the slots no other satellite has claimed (the claims block after Table 1)."""

    def __call__(self, obs, info):
        obs = np.asarray(obs)
        n = self.layout.n_targets
        claimed = obs[:, self.layout.paper_size : self.layout.paper_size + n] > 0.5
        mask = np.asarray(info["action_mask"]).astype(bool).copy()
        mask[:, :n] &= ~claimed
        return super().__call__(obs[:, : self.layout.paper_size], {"action_mask": mask})


def play(policy_name: str, fields: dict, seed: int) -> dict:
    import tipcue
    from tipcue.rollout import run_episode

    if policy_name == "greedy-claims":
        cfg = tipcue.EnvConfig.from_options(**fields, observation=ClaimsObservation)
        policy = GreedyClaimsPolicy(cfg.n_obs_targets)
    else:
        cfg = tipcue.EnvConfig.from_options(**fields)
        policy = GreedyPolicy(cfg.n_obs_targets)
    m = run_episode(tipcue.parallel_env(cfg), policy, seed=seed)
    return dict(policy=policy_name, seed=seed, total_reward=float(m["total_reward"]),
                rate=float(m["target_rate_per_hour"]), imaged_pct=float(m["imaged_pct"]),
                decisions=int(m["decisions"]), failed_already_imaged=int(m["failed_actions"]["already_imaged"]),
                repeats=int(m["total_images"]) - int(m["unique_images"]), wall_s=float(m["wall_s"]))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--constellation", choices=["ring", "string"], default="string")
    p.add_argument("--sats", type=int, default=6)
    p.add_argument("--comm", choices=["free", "none"], default="free")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--first-seed", type=int, default=800_000)
    p.add_argument("--orbits", type=float, default=15.0)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--out")
    args = p.parse_args(argv)
    fields = dict(constellation=args.constellation, n_satellites=args.sats, comm=args.comm,
                  episode_orbits=args.orbits, target_rate_per_hour=None)
    jobs = [(pol, fields, args.first_seed + i) for i in range(args.episodes) for pol in ("greedy", "greedy-claims")]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        rows = list(pool.map(play, *zip(*jobs)))
    by = {(r["policy"], r["seed"]): r for r in rows}
    seeds = sorted({r["seed"] for r in rows})
    d = np.array([by[("greedy-claims", s)]["total_reward"] - by[("greedy", s)]["total_reward"] for s in seeds])
    g = sum(by[("greedy", s)]["total_reward"] for s in seeds)
    summary = {"share_of_greedy_pct": 100 * (g + d.sum()) / g, "paired_diff_mean": float(d.mean()),
               "paired_diff_se": float(d.std(ddof=1) / np.sqrt(d.size)) if d.size > 1 else 0.0,
               "episodes_better": int((d > 0).sum()), "n": int(d.size), "wall_s": time.perf_counter() - t0,
               "env": fields}
    for pol in ("greedy", "greedy-claims"):
        dec = sum(by[(pol, s)]["decisions"] for s in seeds)
        summary[f"{pol}_already_imaged_pct_of_decisions"] = 100 * sum(by[(pol, s)]["failed_already_imaged"] for s in seeds) / dec
    print(json.dumps(summary, indent=1))
    if args.out:
        Path(args.out).write_text(json.dumps({"summary": summary, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
