"""The PPO update: semi-MDP advantages of a decision table, then clipped-ratio epochs on it.

One update (:meth:`PPOLearner.update`)::

    V, V'  = value(obs), value(next_obs)   # no grad
    A, G   = semi_mdp_gae(...)             # gamma ** dt per decision
    PPO epochs over the flat valid decisions (clipped ratio, value loss, entropy, KL penalty)
    adapt the KL coefficient (RLlib's rule)

The minibatches are shuffled by the learner's own ``generator``, which a checkpoint stores, so that a
resumed update is the one the killed run was doing, bit for bit.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase

from .adapter import GROUP
from .config import PPOConfig
from .gae import semi_mdp_gae
from .loss import ppo_loss
from .models import ActorCritic

__all__ = ["PPOLearner", "learning_rate", "share_rewards", "standardize_per_configuration"]


def share_rewards(batch: TensorDictBase, sharing: float) -> TensorDictBase:
    """The batch with each agent's per-step reward mixed with the agents' mean, ``(1 - sharing) r_i
    + sharing * mean_j r_j`` (``PPOConfig.reward_sharing``); the team's total per step is kept. In a
    mixture's batch the mean is over the episode's agents (``(group, "present")``) and the absent rows
    keep their reward (0)."""
    if sharing == 0.0:
        return batch
    key = ("next", GROUP, "reward")
    r = batch.get(key)  # [..., S, 1]
    present = batch.get((GROUP, "present"), None)
    if present is None:
        mixed = (1.0 - sharing) * r + sharing * r.mean(dim=-2, keepdim=True)
    else:
        here = present.unsqueeze(-1)
        mean = torch.where(here, r, 0.0).sum(dim=-2, keepdim=True) / here.sum(dim=-2, keepdim=True)
        mixed = torch.where(here, (1.0 - sharing) * r + sharing * mean, r)
    out = batch.clone(recurse=False)
    out.set(key, mixed)
    return out


def standardize_per_configuration(advantage: torch.Tensor, configuration: torch.Tensor) -> torch.Tensor:
    """``advantage [N]`` standardized within each configuration (rows of ``configuration [N, 3]``):
    ``(A - mean_c) / (std_c + 1e-8)`` (``std`` unbiased; a configuration of one decision: ``A - mean_c``,
    i.e. 0). Each configuration's decisions then weigh alike in the policy gradient, whatever the scale
    of its rewards (``PPOConfig.mixture_advantage_norm``)."""
    if advantage.numel() == 0:
        return advantage
    _, group = torch.unique(configuration, dim=0, return_inverse=True)
    out = torch.empty_like(advantage)
    for g in range(int(group.max()) + 1):
        rows = group == g
        a = advantage[rows]
        a = a - a.mean()
        out[rows] = a / (a.std() + 1e-8) if a.numel() > 1 else a
    return out


def learning_rate(cfg: PPOConfig, frames: int) -> float:
    """The Adam learning rate of the update on the batch that brought the run to ``frames`` env steps:
    ``cfg.lr`` throughout, or with ``cfg.lr_final`` the straight line from ``cfg.lr`` (no steps) to
    ``cfg.lr_final`` (``cfg.total_frames`` steps), ``lr + (lr_final - lr) * frames / total_frames``. A
    run continued past ``total_frames`` stays at ``lr_final``; a run resumed with another
    ``--total-frames`` follows the new line from where it stands (a step in the rate where the lines
    differ). It depends on the counters alone, so a resumed update uses the rate the killed run would."""
    if frames < 0:
        raise ValueError(f"frames must be >= 0, got {frames}")
    if cfg.lr_final is None:
        return float(cfg.lr)
    progress = min(1.0, frames / cfg.total_frames)
    return float(cfg.lr + (cfg.lr_final - cfg.lr) * progress)


class PPOLearner:
    """PPO on ``model``: its Adam optimizer (``cfg.lr``, ``cfg.adam_eps``), the minibatch shuffling
    ``generator`` (seeded ``cfg.seed + 1``) and the adaptive KL coefficient ``kl_coef``."""

    def __init__(self, cfg: PPOConfig, model: ActorCritic) -> None:
        self.cfg = cfg
        self.model = model
        self.optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr, eps=cfg.adam_eps)
        self.generator = torch.Generator().manual_seed(cfg.seed + 1)
        self.kl_coef = cfg.kl_coef

    @torch.no_grad()
    def values(self, obs: torch.Tensor, chunk: int = 8192) -> torch.Tensor:
        """The value net on ``obs [n, D]``, ``chunk`` rows at a time: ``[n]``."""
        if obs.shape[0] == 0:
            return torch.zeros(0)
        return torch.cat([self.model.value(obs[i : i + chunk]) for i in range(0, len(obs), chunk)])

    def advantages(self, table: TensorDict) -> TensorDict:
        """Flat ``[N]`` training samples (valid decisions) with advantage and value target."""
        cfg = self.cfg
        valid = table["valid"]
        v = self.values(table["observation"][valid])
        nv = self.values(table["next_observation"][valid])
        V = torch.zeros(valid.shape, dtype=v.dtype)
        NV = torch.zeros(valid.shape, dtype=v.dtype)
        V[valid] = v
        NV[valid] = nv
        adv, target = semi_mdp_gae(
            table["reward"],
            V,
            NV,
            table["dt"],
            table["terminated"],
            table["done"],
            gamma=cfg.gamma,
            lmbda=cfg.lmbda,
            reward_at_end=cfg.reward_at_end,
            valid=valid,
        )
        adv = adv[valid]
        if cfg.mixture_advantage_norm and "configuration" in table.keys():
            adv = standardize_per_configuration(adv, table["configuration"][valid])
        return TensorDict(
            {
                "observation": table["observation"][valid],
                "action_mask": table["action_mask"][valid],
                "action": table["action"][valid],
                "old_log_prob": table["action_log_prob"][valid].to(torch.float32),
                "advantage": adv.to(torch.float32),
                "value_target": target[valid].to(torch.float32),
                "old_value": v.to(torch.float32),
                "reward": table["reward"][valid],
                "dt": table["dt"][valid],
            },
            batch_size=(int(valid.sum()),),
        )

    def set_learning_rate(self, lr: float) -> None:
        """Every parameter group's Adam learning rate (:func:`learning_rate`)."""
        for group in self.optimizer.param_groups:
            group["lr"] = lr

    def update(self, table: TensorDict, value_only: bool = False) -> dict[str, float]:
        """PPO epochs on one decision table; returns metrics, ``{}`` when the table holds no valid
        decision (nothing was trained). ``value_only``: the epochs train the value net alone (the
        policy and the KL coefficient stay as they are: ``PPOConfig.value_warmup_updates``)."""
        cfg = self.cfg
        data = self.advantages(table)
        N = data.shape[0]
        if N == 0:
            return {}
        n_mb = max(1, N // cfg.minibatch_size)
        sums: dict[str, float] = {}
        count = 0
        kls = []
        for _epoch in range(cfg.epochs):
            perm = torch.randperm(N, generator=self.generator)
            epoch_kl = []
            for idx in torch.tensor_split(perm, n_mb):
                terms, grad_norm = self._step(data[idx], value_only)
                for k, val in (
                    ("loss/policy", terms.policy),
                    ("loss/value", terms.value),
                    ("loss/entropy", terms.entropy),
                    ("ppo/approx_kl", terms.approx_kl),
                    ("ppo/clip_frac", terms.clip_frac),
                    ("ppo/grad_norm", grad_norm),
                ):
                    sums[k] = sums.get(k, 0.0) + float(val.detach())
                count += 1
                epoch_kl.append(float(terms.approx_kl.detach()))
            kls.append(float(np.mean(epoch_kl)))
            if cfg.target_kl_stop is not None and kls[-1] > 1.5 * cfg.target_kl_stop:
                break
        metrics = {k: v / count for k, v in sums.items()}
        mean_kl = float(np.mean(kls))
        if self.kl_coef > 0 and not value_only:  # RLlib's adaptive KL coefficient
            if mean_kl > 2.0 * cfg.kl_target:
                self.kl_coef *= 1.5
            elif mean_kl < 0.5 * cfg.kl_target:
                self.kl_coef *= 0.5
        tgt, old_v = data["value_target"], data["old_value"]
        var = tgt.var()
        metrics["ppo/explained_var"] = float(1 - (tgt - old_v).var() / var) if var > 0 else 0.0
        metrics["ppo/kl_coef"] = float(self.kl_coef)
        metrics["ppo/lr"] = float(self.optimizer.param_groups[0]["lr"])
        metrics["ppo/epochs_done"] = float(len(kls))
        if value_only:
            metrics["ppo/value_only"] = 1.0
        metrics["decision/advantage_mean"] = float(data["advantage"].mean())
        metrics["decision/value_target_mean"] = float(tgt.mean())
        return metrics

    def _step(self, mb: TensorDict, value_only: bool = False):
        """One gradient step on minibatch ``mb`` (of the value loss alone with ``value_only``): the loss
        terms and the gradient norm (before a clip)."""
        cfg = self.cfg
        dist = self.model.dist(mb["observation"], mb["action_mask"])
        terms = ppo_loss(
            dist.log_prob(mb["action"]), mb["old_log_prob"], mb["advantage"],
            self.model.value(mb["observation"]), mb["value_target"], dist.entropy(),
            clip_eps=cfg.clip_eps, vf_coef=cfg.vf_coef, ent_coef=cfg.ent_coef, kl_coef=self.kl_coef,
            normalize_advantage=cfg.normalize_advantage, vf_loss_clip=cfg.vf_loss_clip,
        )  # fmt: skip
        loss = cfg.vf_coef * terms.value if value_only else terms.total
        if not torch.isfinite(loss):
            raise FloatingPointError(
                f"non-finite PPO loss (policy {float(terms.policy)}, value {float(terms.value)}); "
                "check the observations and rewards for inf/nan"
            )
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        max_norm = cfg.max_grad_norm if cfg.max_grad_norm is not None else float("inf")
        grad_norm = torch.nn.utils.clip_grad_norm_(self.model.parameters(), max_norm)
        self.optimizer.step()
        return terms, grad_norm
