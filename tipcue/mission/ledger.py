"""The reward ledger: who is paid for an image.

A satellite is paid a target's priority when it takes the first image of that target anywhere in
the constellation; first images taken at the same control step split the priority evenly. Later
images (duplicates) pay 0 but count in the total-images metric. The sum of all rewards therefore
equals the sum of priorities of the imaged targets in every communication mode.
"""

from __future__ import annotations

import math

import numpy as np


class RewardLedger:
    def __init__(self, priority: np.ndarray):
        self.priority = np.asarray(priority, dtype=float)
        n = self.priority.shape[0]
        self.first_image_time_s = np.full(n, np.inf)
        self.image_count = np.zeros(n, dtype=np.int64)
        self.total_reward = 0.0

    @property
    def imaged(self) -> np.ndarray:
        """Targets imaged by anyone so far (the global set I)."""
        return np.isfinite(self.first_image_time_s)

    def record(self, t_s: float, targets: np.ndarray):
        """Record images taken at one instant (one entry per imaging satellite).

        Returns ``(rewards, first)``: each image's reward and whether it is a first image of its target.
        """
        targets = np.asarray(targets, dtype=np.intp)
        if targets.shape[0] == 1:  # the usual instant: one image, nothing to split (no bincount over T)
            j = int(targets[0])
            is_first = not math.isfinite(self.first_image_time_s[j])
            reward = float(self.priority[j]) if is_first else 0.0
            if is_first:
                self.first_image_time_s[j] = t_s
            self.image_count[j] += 1
            self.total_reward += reward
            return np.array([reward]), np.array([is_first])
        first = ~np.isfinite(self.first_image_time_s[targets])
        rewards = np.zeros(targets.shape[0])
        if np.any(first):
            firsts = targets[first]
            n_takers = np.bincount(firsts, minlength=self.priority.shape[0])[firsts]
            rewards[first] = self.priority[firsts] / n_takers
            self.first_image_time_s[firsts] = t_s
        np.add.at(self.image_count, targets, 1)
        self.total_reward += float(rewards.sum())
        return rewards, first
