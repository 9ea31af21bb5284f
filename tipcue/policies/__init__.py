"""Policies, batched over satellites: ``policy(obs, info) -> actions``.

``obs`` is an array [M, 12 + 7N] of observations (the env's ``"observation"`` entries) of the M
satellites deciding together, ``info`` a dict with ``"action_mask"`` [M, N + 1]; the result is an
int array [M] of actions. Every baseline only picks unmasked actions.

Baselines (:mod:`.heuristics`): ``random``, ``scan``, ``greedy``, ``greedy-priority``,
``scan-when-few`` and the clairvoyant ``oracle`` (which needs ``EnvConfig(knowledge="oracle")``:
see :func:`config_for`). Names resolve through one registry (:mod:`.registry`), which also takes
loaders for ``PREFIX:ARG`` names such as ``checkpoint:PATH`` (trained policies).
"""

from .heuristics import GreedyPolicy, OraclePolicy, RandomPolicy, ScanPolicy, ScanWhenFewPolicy
from .registry import (
    BatchActAdapter,
    PolicySpec,
    available_policies,
    config_for,
    make_policy,
    policy_env_overrides,
    policy_spec,
    register_loader,
    register_policy,
    unregister,
)

__all__ = [
    "BatchActAdapter",
    "GreedyPolicy",
    "OraclePolicy",
    "PolicySpec",
    "RandomPolicy",
    "ScanPolicy",
    "ScanWhenFewPolicy",
    "available_policies",
    "config_for",
    "make_policy",
    "policy_env_overrides",
    "policy_spec",
    "register_loader",
    "register_policy",
    "unregister",
]
