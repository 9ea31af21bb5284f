"""Policy and value networks: one shared policy MLP with masked categorical actions, one value MLP.

Decentralized execution: both networks act row-wise on a single satellite's own observation
(``[..., D] -> [..., A]`` / ``[..., 1]``); no layer mixes agents, so a satellite's action depends on
its own observation only, and the same weights run on every satellite. Training is shared too:
every satellite's decisions train the same two networks (the paper's set-up).

:class:`DecidingActor` is the policy used for collection: it evaluates the network only on the
rows whose agent must decide now (``mask``), which is what costs time with 2 x 2048 layers and
many satellites, and writes an action and its log-probability for those rows (the other rows get
the always-legal last action and log-prob 0; the adapter ignores them).
"""

from __future__ import annotations

from typing import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.envs.utils import ExplorationType, exploration_type

from .adapter import GROUP

__all__ = ["mlp", "PolicyNet", "ValueNet", "ActorCritic", "DecidingActor", "MaskedCategorical"]

_ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "silu": nn.SiLU}


def mlp(
    in_dim: int, hidden: Sequence[int], out_dim: int, activation: str = "tanh", out_gain: float = 1.0
) -> nn.Sequential:
    """Plain MLP with orthogonal initialisation (gain sqrt(2) hidden, ``out_gain`` last)."""
    if activation not in _ACTIVATIONS:
        raise ValueError(f"activation={activation!r}: must be one of {sorted(_ACTIVATIONS)}")
    layers: list[nn.Module] = []
    d = in_dim
    for h in hidden:
        lin = nn.Linear(d, h)
        nn.init.orthogonal_(lin.weight, gain=2**0.5)
        nn.init.zeros_(lin.bias)
        layers += [lin, _ACTIVATIONS[activation]()]
        d = h
    last = nn.Linear(d, out_dim)
    nn.init.orthogonal_(last.weight, gain=out_gain)
    nn.init.zeros_(last.bias)
    layers.append(last)
    return nn.Sequential(*layers)


class PolicyNet(nn.Module):
    """Observation ``[..., D]`` -> action logits ``[..., A]`` (initialised near uniform)."""

    def __init__(self, obs_dim: int, n_actions: int, hidden: Sequence[int], activation: str = "tanh"):
        super().__init__()
        self.net = mlp(obs_dim, hidden, n_actions, activation, out_gain=0.01)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs)


class ValueNet(nn.Module):
    """Observation ``[..., D]`` -> state value ``[...]``."""

    def __init__(self, obs_dim: int, hidden: Sequence[int], activation: str = "tanh"):
        super().__init__()
        self.net = mlp(obs_dim, hidden, 1, activation, out_gain=1.0)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs).squeeze(-1)


class MaskedCategorical:
    """Categorical distribution over the legal actions only (illegal ones get probability 0).

    A lean equivalent of ``torchrl.modules.MaskedCategorical`` (same math: logits of illegal
    actions set to -inf, then log-softmax) used both to act and to train, so that the behaviour
    log-probabilities stored at collection and the ones PPO recomputes come from the same code;
    it is also about 3x cheaper per call, which matters once per env step.
    """

    __slots__ = ("mask", "log_probs")

    def __init__(self, logits: torch.Tensor, mask: torch.Tensor) -> None:
        self.mask = mask.bool()
        self.log_probs = torch.log_softmax(logits.masked_fill(~self.mask, float("-inf")), dim=-1)

    def sample(self, exp_noise: torch.Tensor | None = None) -> torch.Tensor:
        """One action per row. ``exp_noise``: Exp(1) draws of the logits' shape to use (from the
        env, see :class:`DecidingActor`); none = drawn from torch's RNG."""
        # Gumbel-max: argmax(log p + G), G ~ Gumbel(0, 1) = -log(Exp(1)); exact, and cheaper
        # than torch.multinomial for a few rows. Illegal actions stay at -inf.
        lp = self.log_probs
        if exp_noise is None:
            exp_noise = torch.empty_like(lp).exponential_()
        return (lp - exp_noise.log()).argmax(dim=-1)

    @property
    def mode(self) -> torch.Tensor:
        return self.log_probs.argmax(dim=-1)

    def log_prob(self, action: torch.Tensor) -> torch.Tensor:
        return self.log_probs.gather(-1, action.long().unsqueeze(-1)).squeeze(-1)

    def entropy(self) -> torch.Tensor:
        # fill -inf log-probs with 0 *before* the product: torch.where over p * log p would
        # back-propagate 0 * inf = nan through the masked entries
        lp = self.log_probs.masked_fill(~self.mask, 0.0)
        return -(lp.exp() * lp).masked_fill(~self.mask, 0.0).sum(-1)


def masked_dist(logits: torch.Tensor, action_mask: torch.Tensor) -> MaskedCategorical:
    """Categorical over the legal actions only (masked logits get probability 0)."""
    return MaskedCategorical(logits, action_mask)


class ActorCritic(nn.Module):
    """The pair of networks that PPO trains and a checkpoint stores."""

    def __init__(
        self,
        obs_dim: int,
        n_actions: int,
        hidden: Sequence[int] = (256, 256),
        activation: str = "tanh",
        value_hidden: Sequence[int] | None = None,
    ):
        super().__init__()
        self.obs_dim, self.n_actions = obs_dim, n_actions
        self.hidden = tuple(hidden)
        self.activation = activation
        self.policy = PolicyNet(obs_dim, n_actions, hidden, activation)
        self.value = ValueNet(obs_dim, value_hidden if value_hidden is not None else hidden, activation)

    def dist(self, obs: torch.Tensor, action_mask: torch.Tensor) -> MaskedCategorical:
        return masked_dist(self.policy(obs), action_mask)

    @torch.no_grad()
    def act(
        self, obs: torch.Tensor, action_mask: torch.Tensor, deterministic: bool = False
    ) -> torch.Tensor:
        """Actions for a batch of (deciding) agents: ``[n, D], [n, A] -> [n]``."""
        d = self.dist(obs, action_mask)
        return d.mode if deterministic else d.sample()


class DecidingActor(TensorDictModuleBase):
    """Collection policy: samples actions for the agents that decide now, from the shared net.

    Reads ``(group, "observation")``, ``(group, "action_mask")``, ``(group, "mask")`` and, where the
    env provides it, ``(group, "sample_noise")`` (Exp(1) draws, one per action: tipcue's adapter
    draws them from its own RNG, so the samples are part of the env's state and a restored env
    continues them exactly); writes ``(group, "action")`` and ``(group, "action_log_prob")``. Under
    ``set_exploration_type(ExplorationType.DETERMINISTIC / MODE)`` it takes the most likely legal
    action instead of sampling.
    """

    def __init__(self, policy: PolicyNet, group: str = GROUP):
        super().__init__()
        self.policy = policy
        self.group = group
        self.in_keys = [(group, "observation"), (group, "action_mask"), (group, "mask")]
        self.out_keys = [(group, "action"), (group, "action_log_prob")]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        g = self.group
        obs = tensordict.get((g, "observation"))
        amask = tensordict.get((g, "action_mask"))
        deciding = tensordict.get((g, "mask"))
        shape = deciding.shape
        A = amask.shape[-1]
        flat_obs = obs.reshape(-1, obs.shape[-1])
        idx = deciding.reshape(-1).nonzero().squeeze(-1)
        action = torch.full((flat_obs.shape[0],), A - 1, dtype=torch.int64, device=obs.device)
        logp = torch.zeros(flat_obs.shape[0], dtype=torch.float32, device=obs.device)
        if idx.numel():
            with torch.no_grad():
                logits = self.policy(flat_obs.index_select(0, idx))
                d = MaskedCategorical(logits, amask.reshape(-1, A).index_select(0, idx))
                if exploration_type() in (ExplorationType.DETERMINISTIC, ExplorationType.MODE):
                    a = d.mode
                else:
                    noise = tensordict.get((g, "sample_noise"), None)
                    if noise is not None:
                        noise = noise.reshape(-1, A).index_select(0, idx)
                    a = d.sample(noise)
                action.index_copy_(0, idx, a)
                logp.index_copy_(0, idx, d.log_prob(a).to(torch.float32))
        tensordict.set((g, "action"), action.reshape(shape))
        tensordict.set((g, "action_log_prob"), logp.reshape(shape))
        return tensordict
