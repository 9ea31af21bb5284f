"""Process-wide torch settings, in one place (they affect everything in the process that calls them).

* ``threads``: torch's intra-op threads. Where an env steps in the same process, 1: with 2,
  OpenMP's spinning threads take the CPU from the env (the real env ran 4-5x slower) and the tiny
  per-step tensors gain nothing; the learner's updates use the configured number.
* Subnormal floats (Adam's second moments, saturated tanh gradients) made whole PPO updates 40x
  slower at random on this CPU: they are flushed to zero in every process that runs networks.
"""

from __future__ import annotations

import contextlib

import torch


def configure_torch(threads: int | None = None) -> None:
    """Flush subnormals to zero in this process and, when given, set its torch threads (``None``
    keeps the number the process has, e.g. what a TorchRL collector worker was started with)."""
    if threads is not None:
        torch.set_num_threads(int(threads))
    torch.set_flush_denormal(True)


@contextlib.contextmanager
def torch_threads(threads: int, after: int):
    """Run the block with ``threads`` torch threads, then set ``after`` (not the number found before:
    a TorchRL collector may change it when it is built)."""
    torch.set_num_threads(int(threads))
    try:
        yield
    finally:
        torch.set_num_threads(int(after))
