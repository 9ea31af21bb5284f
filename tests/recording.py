"""A PPOTrainer that keeps a copy of every batch it collects (for the resume tests)."""

from __future__ import annotations

from tipcue.rl.ppo import PPOTrainer


class RecordingTrainer(PPOTrainer):
    """Keeps every collected batch (a copy), in order, in ``batches``."""

    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        self.batches = []

    def _next_batch(self, it):
        batch = super()._next_batch(it)
        self.batches.append(batch.clone())
        return batch


def comparable(batch):
    """The batch without TorchRL's trajectory ids (its own bookkeeping: a new collector numbers afresh)."""
    return batch.exclude("collector", ("next", "collector"))
