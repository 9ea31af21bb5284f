"""Semi-MDP (time-discounted) generalized advantage estimation on decision sequences.

On one agent's decision sequence (decision ``k`` at time ``t_k``, the next at ``t_{k+1}``,
``dt_k = t_{k+1} - t_k``, ``R_k`` = every reward received in ``(t_k, t_{k+1}]``), with a
discount *rate* ``gamma`` per second:

* default (``reward_at_end=True``: the paper's eqs. 5-7 with a Dirac reward at the end of the
  step, ``r^(gamma) = integral_0^dt gamma^t rho(t) dt = gamma**dt * R``)::

      delta_k = gamma**dt_k * R_k + gamma**dt_k * (1 - term_k) * V_{k+1} - V_k
      A_k     = delta_k + lambda * gamma**dt_k * (1 - done_k) * A_{k+1}

  This is the exact discounted return from ``t_k`` when the reward arrives at ``t_{k+1}``.
  BSK-RL's time-discounted learner (``bsk_rl/utils/rllib/discounting.py``,
  ``compute_value_targets_time_discounted``: target ``= gamma**dt (r + (1 - lambda) V' +
  lambda G')``) discounts the reward the same way.

* ``reward_at_end=False``: ``R_k`` credited undiscounted to the decision that earned it::

      delta_k = R_k + gamma**dt_k * (1 - term_k) * V_{k+1} - V_k

  The agent is then not penalised for the time inside its own action, only the *next*
  decision's value is discounted. With ``gamma = 0.995 /s`` a 100 s action's reward is worth
  ``R`` instead of ``0.61 R``, so a target hours away pays as much as one imaged now (on the
  real env the smoke preset stalls at 60 % of greedy this way: docs/training.md). The two give
  the same policy ordering only when all actions last equally long.

``term_k`` (termination: no bootstrap) and ``done_k`` (end of the lambda chain: episode end,
batch boundary or padding) are separate, so truncation bootstraps from ``V_{k+1}`` while still
cutting the chain. The recursion is TorchRL's functional
:func:`~torchrl.objectives.value.functional.generalized_advantage_estimate`, fed a per-step
tensor ``gamma**dt`` (it broadcasts any tensor gamma); the test suite checks it against a
plain-Python loop.
"""

from __future__ import annotations

import torch
from torchrl.objectives.value.functional import generalized_advantage_estimate

__all__ = ["semi_mdp_gae"]


def semi_mdp_gae(
    reward: torch.Tensor,
    value: torch.Tensor,
    next_value: torch.Tensor,
    dt: torch.Tensor,
    terminated: torch.Tensor,
    done: torch.Tensor,
    *,
    gamma: float,
    lmbda: float,
    reward_at_end: bool = True,
    valid: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Semi-MDP GAE over the last dimension (decision index) of ``[..., K]`` tensors.

    Args:
        reward: ``R_k``, rewards summed over ``(t_k, t_{k+1}]``.
        value: ``V(o_k)``.
        next_value: ``V(o_{k+1})`` (the observation at the end of the decision; used when not
            terminated).
        dt: decision durations in seconds (any non-negative real).
        terminated: no bootstrap after this decision.
        done: the lambda chain ends after this decision (terminated, truncated, batch end).
        gamma: discount rate per second.
        lmbda: GAE lambda.
        reward_at_end: discount ``R_k`` by ``gamma**dt_k`` too (see module doc).
        valid: optional mask; invalid (padding) entries get zero advantage and never leak into
            valid ones (they are treated as chain ends).

    Returns:
        ``(advantage, value_target)`` with the shape and dtype of ``value``; computed in float64.
    """
    out_dtype = value.dtype
    f64 = torch.float64
    terminated = terminated.bool()
    done = done.bool() | terminated
    reward = reward.to(f64)
    value = value.to(f64)
    next_value = next_value.to(f64)
    if valid is not None:
        valid = valid.bool()
        done = done | ~valid
        terminated = terminated | ~valid
        zero = torch.zeros((), dtype=f64, device=value.device)
        reward = torch.where(valid, reward, zero)
        value = torch.where(valid, value, zero)
        next_value = torch.where(valid, next_value, zero)
    discount = torch.pow(torch.as_tensor(gamma, dtype=f64, device=value.device), dt.to(f64))
    if reward_at_end:
        reward = discount * reward
    adv, target = generalized_advantage_estimate(
        discount.unsqueeze(-1),
        lmbda,
        value.unsqueeze(-1),
        next_value.unsqueeze(-1),
        reward.unsqueeze(-1),
        done.unsqueeze(-1),
        terminated.unsqueeze(-1),
        time_dim=-2,
    )
    adv, target = adv.squeeze(-1), target.squeeze(-1)
    if valid is not None:
        adv = torch.where(valid, adv, torch.zeros((), dtype=f64, device=adv.device))
        target = torch.where(valid, target, torch.zeros((), dtype=f64, device=adv.device))
    return adv.to(out_dtype), target.to(out_dtype)
