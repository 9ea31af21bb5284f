"""Fixed-seed episodes whose event logs are recorded in ``tests/data/`` and must be reproduced exactly.

``golden_eventlogs_bsk_rl_defaults.json`` was recorded on 2026-12-15 with the code as it stood
before the "paper" attitude profile became the default (BSK-RL 1.3.8's satellite defaults, no drag,
the fixed epoch and placement). ``EnvConfig(attitude_profile="bsk-rl-defaults", drag=None,
randomize_geometry=False)`` must replay those episodes bit for bit.

``golden_eventlogs_paper.json`` holds :data:`PAPER_CASES` with the env's defaults (the paper's
configuration: paper attitude profile, drag, random epoch and placement), recorded on 2026-12-15
(third session) before the house redesign and the decision-path work: every refactor and speed-up
must reproduce them exactly. It includes an episode of the shipped ``ring6-mlp`` policy (shipped as
``ring6`` when recorded), so the observation path is held too.

Record again (only when a behaviour change is intended and explained in the commit) with
``python tests/eventlog_cases.py OUT.json [paper] [KEY=VALUE ...]`` (extra EnvConfig fields).
"""

from __future__ import annotations

import ast
import json
import sys

#: (name, EnvConfig fields, policy name, seed)
CASES = (
    ("ring6-free-greedy", dict(constellation="ring", n_satellites=6, comm="free", target_rate_per_hour=1000.0,
                               episode_orbits=1.0), "greedy", 0),
    ("ring6-none-greedy", dict(constellation="ring", n_satellites=6, comm="none", target_rate_per_hour=500.0,
                               episode_orbits=1.0), "greedy", 1),
    ("string3-free-random", dict(constellation="string", n_satellites=3, comm="free", target_rate_per_hour=800.0,
                                 episode_orbits=1.0), "random", 2),
    ("ring1-free-scanfew", dict(constellation="ring", n_satellites=1, comm="free", target_rate_per_hour=1000.0,
                                episode_orbits=3.0), "scan-when-few", 3),
    ("ring36-free-greedy", dict(constellation="ring", n_satellites=36, comm="free", target_rate_per_hour=1000.0,
                                episode_orbits=0.5), "greedy", 4),
)

#: The same and more (no comm on a string, a trained policy) with the env's defaults.
PAPER_CASES = CASES + (
    ("string6-none-greedy", dict(constellation="string", n_satellites=6, comm="none", target_rate_per_hour=700.0,
                                 episode_orbits=1.0), "greedy", 5),
    ("ring6-free-ring6", dict(constellation="ring", n_satellites=6, comm="free", target_rate_per_hour=600.0,
                              episode_orbits=1.0), "ring6-mlp", 6),
)


def play(fields: dict, policy_name: str, seed: int, **extra) -> dict:
    """Play one episode; its event log as plain lists (floats kept exact)."""
    import tipcue
    from tipcue.policies import make_policy
    from tipcue.rollout import run_episode

    env = tipcue.parallel_env(**fields, **extra)
    run_episode(env, make_policy(policy_name, seed=seed), seed=seed)
    tables = env.event_log.tables()
    return {name: [list(row.tolist()) for row in table] for name, table in tables.items()}


def record(path: str, cases=CASES, **extra) -> None:
    doc = {name: play(fields, pol, seed, **extra) for name, fields, pol, seed in cases}
    with open(path, "w") as fh:
        json.dump(doc, fh)


if __name__ == "__main__":
    args = sys.argv[2:]
    cases = CASES
    if args and args[0] == "paper":
        cases, args = PAPER_CASES, args[1:]
    kv = dict(arg.split("=", 1) for arg in args)
    record(sys.argv[1], cases, **{k: ast.literal_eval(v) for k, v in kv.items()})
