"""Baseline policies: random, always-scan and greedy."""

from __future__ import annotations

import math

import numpy as np

from ..env.observation import ObsLayout


def _mask(info, n_actions: int) -> np.ndarray:
    mask = np.asarray(info["action_mask"]).astype(bool)
    if mask.ndim != 2 or mask.shape[1] != n_actions:
        raise ValueError(f"info['action_mask'] must have shape [M, {n_actions}], got {mask.shape}")
    return mask


class RandomPolicy:
    """Uniform over the unmasked actions (scan is always unmasked)."""

    def __init__(self, n_obs_targets: int = 32, seed: int | None = None):
        self.n_actions = n_obs_targets + 1
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs, info) -> np.ndarray:
        mask = _mask(info, self.n_actions)
        u = self.rng.random(mask.shape)
        return np.argmax(np.where(mask, u, -1.0), axis=1)


class ScanPolicy:
    """Always scan."""

    def __init__(self, n_obs_targets: int = 32):
        self.n_actions = n_obs_targets + 1

    def __call__(self, obs, info) -> np.ndarray:
        mask = _mask(info, self.n_actions)
        return np.full(mask.shape[0], self.n_actions - 1, dtype=np.int64)


class GreedyPolicy:
    """Image the highest-priority upcoming target that looks reachable; scan when none is.

    A target is reachable when the image could be taken before its window closes, with the slew
    time estimated from the pointing error as ``slew_base_s + slew_s_per_deg * error_deg``
    (defaults fitted to the measured 60 deg slews: 56 s from 0 rpm, 97 s with loaded wheels), and
    the imaging instant ``max(open, slew)`` lies within ``horizon_s``. Ties go to the sooner target.
    """

    def __init__(self, n_obs_targets: int = 32, slew_base_s: float = 15.0, slew_s_per_deg: float = 1.2,
                 horizon_s: float = 600.0):
        for name, value in (("slew_base_s", slew_base_s), ("slew_s_per_deg", slew_s_per_deg), ("horizon_s", horizon_s)):
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"GreedyPolicy.{name} must be finite and >= 0, got {value!r}")
        self.layout = ObsLayout(n_obs_targets)
        self.n_actions = n_obs_targets + 1
        self.slew_base_s = slew_base_s
        self.slew_s_per_deg = slew_s_per_deg
        self.horizon_s = horizon_s

    def __call__(self, obs, info) -> np.ndarray:
        mask = _mask(info, self.n_actions)
        q = self.layout.decode(obs)
        slew = self.slew_base_s + self.slew_s_per_deg * np.degrees(q["pointing_error_rad"])
        t_image = np.maximum(q["window_open_in_s"], slew)
        ok = mask[:, :-1] & (t_image < q["window_close_in_s"]) & (t_image <= self.horizon_s)
        # Priority first, sooner second (the time term is < 1e-3 of a priority step of 0.01).
        score = np.where(ok, q["priority"] - 1e-7 * t_image, -np.inf)
        best = np.argmax(score, axis=1)
        return np.where(np.any(ok, axis=1), best, self.n_actions - 1)


def make_policy(name: str, n_obs_targets: int = 32, seed: int | None = None):
    """A heuristic policy by name: ``random``, ``scan`` or ``greedy``."""
    if name == "random":
        return RandomPolicy(n_obs_targets, seed)
    if name == "scan":
        return ScanPolicy(n_obs_targets)
    if name == "greedy":
        return GreedyPolicy(n_obs_targets)
    raise ValueError(f"unknown policy {name!r}; choose one of 'random', 'scan', 'greedy'")
