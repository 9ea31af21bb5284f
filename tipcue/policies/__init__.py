"""Heuristic policies, batched over satellites: ``policy(obs, info) -> actions``.

``obs`` is an array [M, 12 + 7N] of observations (the env's ``"observation"`` entries) of the M
satellites deciding together, ``info`` a dict with ``"action_mask"`` [M, N + 1]; the result is an
int array [M] of actions. Every policy only picks unmasked actions.
"""

from .heuristics import GreedyPolicy, RandomPolicy, ScanPolicy, make_policy

__all__ = ["GreedyPolicy", "RandomPolicy", "ScanPolicy", "make_policy"]
