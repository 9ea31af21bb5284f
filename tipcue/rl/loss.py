"""The PPO objective as a pure function of one minibatch's tensors.

``L = L_clip + vf_coef * L_value - ent_coef * H + kl_coef * KL`` with, per decision ``i``,
``rho_i = exp(log_prob_i - old_log_prob_i)`` and the advantage ``A_i`` (standardised over the
minibatch when ``normalize_advantage``: ``(A - mean) / (std + 1e-8)``, ``std`` unbiased)::

    L_clip  = mean_i -min(rho_i A_i, clip(rho_i, 1 - eps, 1 + eps) A_i)      (Schulman et al. 2017, eq. 7)
    L_value = mean_i 1/2 min((V_i - V_target_i)^2, vf_loss_clip)              (no cap when vf_loss_clip is None)
    H       = mean_i entropy_i
    KL      = mean_i (rho_i - 1) - log rho_i                                  (the k3 estimator of KL(old || new))

and the diagnostic ``clip_frac = mean_i [|rho_i - 1| > eps]``. TorchRL's ``ClipPPOLoss`` computes
the same clipped objective but takes a TensorDict through its actor and critic modules; the
trainer's masked categorical policy and value network are plain modules, so the loss is this
function, unit-tested on a hand-computed case (``tests/test_rl_loss.py``).
"""

from __future__ import annotations

import dataclasses

import torch


@dataclasses.dataclass(frozen=True)
class PPOLossTerms:
    """The loss to minimise (``total``, with its graph) and its terms."""

    total: torch.Tensor
    policy: torch.Tensor
    value: torch.Tensor
    entropy: torch.Tensor
    approx_kl: torch.Tensor
    clip_frac: torch.Tensor


def ppo_loss(
    log_prob: torch.Tensor,
    old_log_prob: torch.Tensor,
    advantage: torch.Tensor,
    value: torch.Tensor,
    value_target: torch.Tensor,
    entropy: torch.Tensor,
    *,
    clip_eps: float,
    vf_coef: float,
    ent_coef: float = 0.0,
    kl_coef: float = 0.0,
    normalize_advantage: bool = True,
    vf_loss_clip: float | None = None,
) -> PPOLossTerms:
    """The PPO objective of one minibatch (all tensors ``[B]``); see the module docstring."""
    log_ratio = log_prob - old_log_prob
    ratio = log_ratio.exp()
    adv = advantage
    if normalize_advantage and adv.numel() > 1:
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    policy = (-torch.min(ratio * adv, ratio.clamp(1 - clip_eps, 1 + clip_eps) * adv)).mean()
    verr = (value - value_target).pow(2)
    if vf_loss_clip is not None:
        verr = verr.clamp(max=vf_loss_clip)
    value_loss = 0.5 * verr.mean()
    entropy_mean = entropy.mean()
    approx_kl = ((ratio - 1) - log_ratio).mean()
    total = policy + vf_coef * value_loss
    if ent_coef != 0:
        total = total - ent_coef * entropy_mean
    if kl_coef > 0:
        total = total + kl_coef * approx_kl
    with torch.no_grad():
        clip_frac = ((ratio - 1).abs() > clip_eps).float().mean()
    return PPOLossTerms(total=total, policy=policy, value=value_loss, entropy=entropy_mean,
                        approx_kl=approx_kl, clip_frac=clip_frac)
