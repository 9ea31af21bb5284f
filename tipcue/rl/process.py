"""Process-wide torch settings, in one place (they affect everything in the process that calls them).

* ``threads``: torch's intra-op threads. Where an env steps in the same process, 1: with 2,
  OpenMP's spinning threads take the CPU from the env (the real env ran 4-5x slower) and the tiny
  per-step tensors gain nothing; the learner's updates use the configured number.
* ``policy threads``: a trained policy acting in an env loop (the shipped policies, ``checkpoint:PATH``:
  rollouts, bench, demo) runs one small forward pass per decision, in torch with 1 torch thread
  (:func:`inference_threads`), set for the pass and restored after it, so the process's own setting
  is left as it was (deterministic ones with up to 8 satellites deciding run a numpy copy of the net
  instead, :class:`tipcue.rl.models.ArgmaxActor`, and no torch threads). With torch's default (one thread per core) on a loaded 2-core machine, the
  threads wait for each other: a 1-orbit ``ring6`` rollout took 9.3 s instead of 1.1 s.
  ``TIPCUE_POLICY_THREADS=N`` sets another number; ``0`` keeps the process's setting.
* Subnormal floats (Adam's second moments, saturated tanh gradients) made whole PPO updates 40x
  slower at random on this CPU: they are flushed to zero in every process that runs networks.
"""

from __future__ import annotations

import contextlib
import os

import torch

#: The environment variable that sets the policies' forward-pass threads (see the module docstring).
POLICY_THREADS_VARIABLE = "TIPCUE_POLICY_THREADS"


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


def policy_threads() -> int | None:
    """The torch threads of a policy's forward pass: ``TIPCUE_POLICY_THREADS`` (default 1; ``0``:
    None, the process's own setting)."""
    text = os.environ.get(POLICY_THREADS_VARIABLE, "1").strip()
    try:
        threads = int(text)
    except ValueError:
        threads = -1
    if threads < 0:
        raise ValueError(f"{POLICY_THREADS_VARIABLE}={text!r}: must be an integer >= 0 (0: torch's own setting)")
    return threads or None


@contextlib.contextmanager
def inference_threads(threads: int | None):
    """Run the block with ``threads`` torch threads (None: as they are), then restore the number found
    before (a fraction of a microsecond each way)."""
    before = torch.get_num_threads()
    if threads is None or threads == before:
        yield
        return
    torch.set_num_threads(int(threads))
    try:
        yield
    finally:
        torch.set_num_threads(before)
