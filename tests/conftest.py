"""Session-scoped fixtures: a costly run that several test files need is made once per session.

Each fixture returns a ``get(...)`` that runs on the first call with given arguments and hands the
same result to every later call with equal ones (the results are only read by the tests)."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def greedy_teacher_data():
    """``get(env_options)``: the greedy teacher's decisions on 6 episodes (seeds 3-8, gamma 0.995) of
    the tipcue env with ``env_options`` (``tipcue.rl.bc.collect_teacher_data``)."""
    from tipcue.policies import make_policy
    from tipcue.rl.bc import collect_teacher_data

    made = {}

    def get(env_options: dict):
        key = tuple(sorted(env_options.items()))
        if key not in made:
            teacher = make_policy("greedy", env_options["n_obs_targets"])
            made[key] = collect_teacher_data(env_options, teacher, n_episodes=6, seed=3, gamma=0.995)
        return made[key]

    return get


@pytest.fixture(scope="session")
def behaviour_clone():
    """``get(data, **options)``: ``tipcue.rl.bc.clone(data, **options)`` (the model and its report)."""
    from tipcue.rl.bc import clone

    made = {}

    def get(data, **options):
        key = (id(data), tuple(sorted(options.items())))
        if key not in made:
            made[key] = (data, clone(data, **options))  # data kept alive: its id stays its own
        return made[key][1]

    return get
