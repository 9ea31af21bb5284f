"""Baseline policies: random, always-scan, greedy, scan-when-few and the clairvoyant oracle.

Every policy is called as ``policy(obs [M, 12 + 7N], {"action_mask": [M, N + 1]}) -> actions [M]``
for the M satellites deciding together, and only picks unmasked actions (scan, action N, is never
masked). They read the observation through :class:`tipcue.env.ObsLayout`, so they see exactly what a
learned policy sees.
"""

from __future__ import annotations

import numpy as np

from ..checks import check_int, check_real
from ..env.observation import ObsLayout


def _mask(info, n_actions: int) -> np.ndarray:
    mask = np.asarray(info["action_mask"]).astype(bool)
    if mask.ndim != 2 or mask.shape[1] != n_actions:
        raise ValueError(f"info['action_mask'] must have shape [M, {n_actions}], got {mask.shape}")
    return mask


def _check_n_obs(n_obs_targets) -> int:
    return check_int(n_obs_targets, "n_obs_targets", 1)


class RandomPolicy:
    """Uniform over the unmasked actions (scan is always unmasked)."""

    def __init__(self, n_obs_targets: int = 32, seed: int | None = None):
        self.n_actions = _check_n_obs(n_obs_targets) + 1
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs, info) -> np.ndarray:
        mask = _mask(info, self.n_actions)
        u = self.rng.random(mask.shape)
        return np.argmax(np.where(mask, u, -1.0), axis=1)


class ScanPolicy:
    """Always scan."""

    def __init__(self, n_obs_targets: int = 32):
        self.n_actions = _check_n_obs(n_obs_targets) + 1

    def __call__(self, obs, info) -> np.ndarray:
        mask = _mask(info, self.n_actions)
        return np.full(mask.shape[0], self.n_actions - 1, dtype=np.int64)


class GreedyPolicy:
    """Image the best upcoming target that looks reachable soon; scan when none is.

    For each upcoming target the imaging instant is estimated as ``t_image = max(open, slew)``, the
    slew time from the pointing error as ``slew_base_s + slew_s_per_deg * error_deg`` (fitted to the
    measured 60 deg slews: 56 s from 0 rpm, 97 s with loaded wheels). A target is *reachable* when
    ``t_image`` is before its window closes and within ``horizon_s``. Among reachable targets:

    * ``score="rate"`` (default): the highest priority per second of commitment,
      ``priority / (t_image + tau_s)``: a slightly lower priority that is ready now beats a higher one
      that needs a long slew or wait;
    * ``score="priority"``: the highest priority, the sooner one on ties (the first version of this
      policy; with ``horizon_s=600`` it is registered as ``greedy-priority``).

    With nothing reachable it scans. The defaults (``rate``, ``tau_s = 30``, ``horizon_s = 120``) were
    picked on 4-orbit Ring/String episodes (S = 1 to 12, 250 to 1000 targets/h; tau 30-300 s, horizon
    60-1200 s tried). On the quick benchmark grid they collect 0.93 to 1.97 times (median 1.17) the
    reward of the first version (``priority``, 600 s), mostly because a short horizon scans instead of
    committing to targets minutes away (docs/results.md).
    """

    SCORES = ("rate", "priority")

    def __init__(self, n_obs_targets: int = 32, slew_base_s: float = 15.0, slew_s_per_deg: float = 1.2,
                 horizon_s: float = 120.0, score: str = "rate", tau_s: float = 30.0):
        for name, value in (("slew_base_s", slew_base_s), ("slew_s_per_deg", slew_s_per_deg),
                            ("horizon_s", horizon_s), ("tau_s", tau_s)):
            check_real(value, f"{type(self).__name__}.{name}", 0.0)
        if score not in self.SCORES:
            raise ValueError(f"{type(self).__name__}.score must be one of {self.SCORES}, got {score!r}")
        if score == "rate" and tau_s <= 0:
            raise ValueError(f"{type(self).__name__}.tau_s must be > 0 with score='rate', got {tau_s!r}")
        self.layout = ObsLayout(_check_n_obs(n_obs_targets))
        self.n_actions = n_obs_targets + 1
        self.slew_base_s = float(slew_base_s)
        self.slew_s_per_deg = float(slew_s_per_deg)
        self.horizon_s = float(horizon_s)
        self.score = score
        self.tau_s = float(tau_s)

    def reachable(self, q: dict, mask: np.ndarray):
        """``(ok [M, N], t_image [M, N])``: which image slots look reachable, and when."""
        slew = self.slew_base_s + self.slew_s_per_deg * np.degrees(q["pointing_error_rad"])
        t_image = np.maximum(q["window_open_in_s"], slew)
        ok = mask[:, :-1] & (t_image < q["window_close_in_s"]) & (t_image <= self.horizon_s)
        return ok, t_image

    def __call__(self, obs, info) -> np.ndarray:
        mask = _mask(info, self.n_actions)
        q = self.layout.decode(np.asarray(obs))
        ok, t_image = self.reachable(q, mask)
        if self.score == "rate":
            value = q["priority"] / (t_image + self.tau_s)
        else:  # priority first, sooner second (the time term is < 1e-3 of a priority step of 0.01)
            value = q["priority"] - 1e-7 * t_image
        best = np.argmax(np.where(ok, value, -np.inf), axis=1)
        return np.where(np.any(ok, axis=1), best, self.n_actions - 1)


class ScanWhenFewPolicy(GreedyPolicy):
    """Scan while the satellite knows fewer than ``k`` upcoming targets (unmasked image slots),
    else act greedily (:class:`GreedyPolicy`, which also scans when none of them is reachable).

    ``k`` is in [1, N]; ``k = 1`` is exactly the greedy policy. Default 4.
    """

    def __init__(self, n_obs_targets: int = 32, k: int = 4, **greedy_options):
        super().__init__(n_obs_targets, **greedy_options)
        self.k = check_int(k, "ScanWhenFewPolicy.k", 1, n_obs_targets)

    def __call__(self, obs, info) -> np.ndarray:
        mask = _mask(info, self.n_actions)
        actions = super().__call__(obs, info)
        few = mask[:, :-1].sum(axis=1) < self.k
        return np.where(few, self.n_actions - 1, actions)


class OraclePolicy(GreedyPolicy):
    """The clairvoyant upper reference: the greedy rule, run in an environment with
    ``knowledge="oracle"`` (every target is known to every satellite from its appearance, so no scan
    is needed). ``env_overrides`` says so; :func:`tipcue.policies.config_for` and the benchmark
    apply it. Scanning reveals nothing there; the rule's scan fallback is a 180 s nadir idle, which
    measured better than committing to targets further ahead (``horizon_s`` 300 or 600 s).

    It is an upper reference for what knowledge is worth, not a policy for the real problem (and
    not an optimal scheduler: it is still greedy).
    """

    env_overrides = {"knowledge": "oracle"}


def make_policy(name: str, n_obs_targets: int = 32, seed: int | None = None, **options):
    """A policy by registered name (see :func:`tipcue.policies.make_policy`)."""
    from .registry import make_policy as _make

    return _make(name, n_obs_targets, seed, **options)
