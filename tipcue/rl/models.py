"""Policy and value networks: one shared policy net with masked categorical actions, one value MLP.

Two policy architectures (``policy_arch``):

* ``"mlp"`` (:class:`PolicyNet`, the paper's): one MLP from the whole observation to the N + 1 logits;
* ``"slots"`` (:class:`SlotPolicyNet`): one small network shared by the N target slots scores each
  upcoming target from its own 7 (plus: 8) values and the satellite's own state, with a max-pooled
  summary of all the slots as context; a second head gives the scan logit. Its logits do not depend on
  the order of the slots, and a rule such as greedy's (a per-target score, argmax) is in reach of it.
  Same observation, same action space: only the function class differs.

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

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.envs.utils import ExplorationType, exploration_type

from ..env.observation import OBSERVATIONS, ObsLayout
from .adapter import GROUP

__all__ = ["mlp", "PolicyNet", "SlotPolicyNet", "POLICY_ARCHS", "make_policy_net", "NumpyPolicyLogits", "ArgmaxActor",
           "ValueNet",
           "ActorCritic",
           "DecidingActor", "MaskedCategorical"]

#: The policy architectures (see the module docstring).
POLICY_ARCHS = ("mlp", "slots")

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


def tipcue_layout(obs_dim: int, n_actions: int) -> ObsLayout:
    """The tipcue observation layout of ``obs_dim`` floats with ``n_actions`` = N + 1 actions
    (the paper's Table 1, the plus variant, or Table 1 and an observation builder's features, the
    floats past Table 1 that are not the plus block's); ``ValueError`` if it is shorter than Table 1."""
    n = int(n_actions) - 1
    for variant in OBSERVATIONS:
        if n >= 1 and ObsLayout(n, variant).size == int(obs_dim):
            return ObsLayout(n, variant)
    if n >= 1 and int(obs_dim) > ObsLayout(n).paper_size:
        return ObsLayout(n, "custom", int(obs_dim) - ObsLayout(n).paper_size)
    sizes = {v: ObsLayout(max(n, 1), v).size for v in OBSERVATIONS}
    raise ValueError(f"policy_arch='slots' needs a tipcue observation: with {n_actions} actions (N = {n}) that is "
                     f"{sizes} floats, got {obs_dim}")


class SlotPolicyNet(nn.Module):
    """Observation ``[..., D]`` -> logits ``[..., N + 1]``, scoring each target slot with shared weights.

    Per slot n: ``h_n = phi([own state, target n's values])`` (``phi`` an MLP of ``hidden``, activated
    output); context ``c = max_n h_n`` over the real slots (padded slots are all zeros: window close
    ``<= 0``; ``c = 0`` when there is none); target logit ``head([h_n, c])``, scan logit
    ``scan_head([own(own state), c])``. Own state: Table 1's 12 values (``ObsLayout.own``; plus: and
    its 4 global ones, ``plus_global``); a target's values: ``ObsLayout.slot_columns`` (priority, Hill
    position (3), pointing error, window open and close; plus: and the other satellites' next
    opening). Every column comes from :class:`~tipcue.env.observation.ObsLayout`, the layout the env
    writes. Initialised near uniform, like :class:`PolicyNet`.
    """

    def __init__(self, obs_dim: int, n_actions: int, hidden: Sequence[int], activation: str = "tanh"):
        super().__init__()
        lay = tipcue_layout(obs_dim, n_actions)
        own = np.r_[lay.own, lay.plus_global] if lay.plus else np.r_[lay.own]
        if lay.variant == "custom":  # an observation builder's features: the satellite's own state too
            own = np.r_[own, np.arange(lay.extra_block.start, lay.extra_block.stop)]
        slot_columns = lay.slot_columns                                 # [N, F]
        # the slot feature that tells a real slot from a padded one: its window close (> 0 if real)
        self._close_col = int(np.flatnonzero(slot_columns[0] == lay.window_close.start)[0])
        self.register_buffer("own_index", torch.as_tensor(own, dtype=torch.int64), persistent=False)
        self.register_buffer("slot_index", torch.as_tensor(slot_columns, dtype=torch.int64), persistent=False)
        n_own, n_slot, width = len(own), slot_columns.shape[1], int(hidden[-1])
        act = _ACTIVATIONS.get(activation)  # mlp() rejects an unknown one
        self.phi = nn.Sequential(mlp(n_own + n_slot, hidden[:-1], width, activation, out_gain=2**0.5), act())
        self.own = nn.Sequential(mlp(n_own, (), width, activation, out_gain=2**0.5), act())
        self.head = mlp(2 * width, (width,), 1, activation, out_gain=0.01)
        self.scan_head = mlp(2 * width, (width,), 1, activation, out_gain=0.01)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        own = obs[..., self.own_index]                                  # [..., G]
        slots = obs[..., self.slot_index]                               # [..., N, F]
        real = (slots[..., self._close_col] > 0).unsqueeze(-1)          # [..., N, 1]
        h = self.phi(torch.cat([own.unsqueeze(-2).expand(*slots.shape[:-1], own.shape[-1]), slots], -1))
        c = h.masked_fill(~real, float("-inf")).amax(-2)
        c = torch.where(real.any(-2), c, torch.zeros_like(c))           # [..., H]
        target = self.head(torch.cat([h, c.unsqueeze(-2).expand_as(h)], -1)).squeeze(-1)
        scan = self.scan_head(torch.cat([self.own(own), c], -1))
        return torch.cat([target, scan], -1)


def make_policy_net(obs_dim: int, n_actions: int, hidden: Sequence[int], activation: str = "tanh",
                    policy_arch: str = "mlp") -> nn.Module:
    """The policy network of architecture ``policy_arch`` (one of :data:`POLICY_ARCHS`)."""
    if policy_arch == "mlp":
        return PolicyNet(obs_dim, n_actions, hidden, activation)
    if policy_arch == "slots":
        return SlotPolicyNet(obs_dim, n_actions, hidden, activation)
    raise ValueError(f"policy_arch={policy_arch!r}: must be one of {POLICY_ARCHS}")


_NUMPY_ACTIVATIONS = {
    nn.Tanh: np.tanh,
    nn.ReLU: lambda x: np.maximum(x, 0.0, dtype=x.dtype),
    nn.ELU: lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, 0.0))).astype(x.dtype),
    nn.SiLU: lambda x: (x / (1.0 + np.exp(-x))).astype(x.dtype),
}


def _numpy_layers(seq: nn.Module) -> list:
    """A chain of ``nn.Linear`` and activations (nested ``nn.Sequential`` flattened) as numpy steps:
    ``("linear", W^T [in, out] float32, b [out] float32)`` or ``("act", fn)``."""
    steps = []
    for m in seq.modules() if isinstance(seq, nn.Sequential) else [seq]:
        if isinstance(m, nn.Sequential):
            continue
        if isinstance(m, nn.Linear):
            steps.append(("linear", m.weight.detach().numpy().T.astype(np.float32).copy(),
                          m.bias.detach().numpy().astype(np.float32).copy()))
        elif type(m) in _NUMPY_ACTIVATIONS:
            steps.append(("act", _NUMPY_ACTIVATIONS[type(m)]))
        else:
            raise TypeError(f"numpy inference has no step for {type(m).__name__}")
    return steps


def _run(steps, x: np.ndarray) -> np.ndarray:
    for kind, *args in steps:
        x = x @ args[0] + args[1] if kind == "linear" else args[0](x)
    return x


class NumpyPolicyLogits:
    """Inference-only copy of a :class:`PolicyNet` or :class:`SlotPolicyNet` in numpy (float32):
    ``logits(obs [M, D]) -> [M, A]``, the network's own forward written once more without torch.

    For acting with a trained policy outside training (:class:`ArgmaxActor`): a slot network's forward is
    some twenty small tensor ops, whose dispatch is most of torch's cost for one deciding satellite
    (``bench/policy_inference.py``: 1.9-2.8x faster here at 1 row). The weights are copied at
    construction; ``tests/test_rl_numpy_policy.py`` checks the logits against the torch forward.
    """

    def __init__(self, net: nn.Module):
        self.slots = isinstance(net, SlotPolicyNet)
        if self.slots:
            self.own_index = net.own_index.numpy().copy()
            self.slot_index = net.slot_index.numpy().copy()
            self.close_col = net._close_col
            self.phi, self.own, self.head, self.scan_head = (_numpy_layers(m) for m in (net.phi, net.own, net.head,
                                                                                       net.scan_head))
        elif isinstance(net, PolicyNet):
            self.layers = _numpy_layers(net.net)
        else:
            raise TypeError(f"numpy inference takes a PolicyNet or SlotPolicyNet, got {type(net).__name__}")

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        if not self.slots:
            return _run(self.layers, obs)
        own = obs[:, self.own_index]                                          # [M, G]
        slots = obs[:, self.slot_index]                                       # [M, N, F]
        m, n = slots.shape[:2]
        real = slots[..., self.close_col] > 0                                 # [M, N]
        x = np.concatenate([np.broadcast_to(own[:, None, :], (m, n, own.shape[1])), slots], axis=-1)
        h = _run(self.phi, x)                                                 # [M, N, H]
        c = np.where(real[..., None], h, -np.inf).max(axis=1)
        c = np.where(real.any(axis=1)[:, None], c, 0.0).astype(np.float32)   # [M, H]
        target = _run(self.head, np.concatenate([h, np.broadcast_to(c[:, None, :], h.shape)], axis=-1))[..., 0]
        scan = _run(self.scan_head, np.concatenate([_run(self.own, own), c], axis=-1))
        return np.concatenate([target, scan], axis=-1)

    def mode(self, obs: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """The most likely legal action of each row (the argmax of the masked logits; int64 [M])."""
        return np.argmax(np.where(mask, self(obs), -np.inf), axis=-1)


class ArgmaxActor:
    """A trained policy net acting deterministically: ``actor(obs [M, D], mask [M, A]) -> actions [M]``,
    the most likely legal action of each row.

    Up to :attr:`NUMPY_MAX_ROWS` rows (the asynchronous env's usual step: one satellite deciding) it
    runs the net's numpy copy (:class:`NumpyPolicyLogits`); more rows go through the torch forward on
    ``torch_threads`` threads, where torch's batched kernels win and numpy's BLAS threads would compete
    with the env (``bench/policy_inference.py``: the numpy copy is 1.9-3.0x faster at 1 row, torch
    faster for the 2 x 256 MLP at 36 rows on a loaded machine). Both give the same actions.
    """

    NUMPY_MAX_ROWS = 8

    def __init__(self, net: nn.Module, torch_threads: int | None = 1):
        self.net = net
        self.numpy = NumpyPolicyLogits(net)
        self.torch_threads = torch_threads

    def __call__(self, obs: np.ndarray, mask: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        mask = np.asarray(mask).astype(bool)
        if obs.shape[0] <= self.NUMPY_MAX_ROWS:
            return self.numpy.mode(obs, mask)
        from .process import inference_threads

        with torch.no_grad(), inference_threads(self.torch_threads):
            return masked_dist(self.net(torch.from_numpy(obs)), torch.from_numpy(mask)).mode.numpy()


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
        # The mask is applied again after the noise: an Exp(1) draw of exactly 0 (float32 draws are 0
        # about once in 7 million) makes -log(E) = +inf, and -inf + inf = nan on an illegal action,
        # which argmax would pick.
        lp = self.log_probs
        if exp_noise is None:
            exp_noise = torch.empty_like(lp).exponential_()
        return (lp - exp_noise.log()).masked_fill(~self.mask, float("-inf")).argmax(dim=-1)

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
        policy_arch: str = "mlp",
    ):
        super().__init__()
        self.obs_dim, self.n_actions = obs_dim, n_actions
        self.hidden = tuple(hidden)
        self.value_hidden = tuple(value_hidden) if value_hidden is not None else self.hidden
        self.activation = activation
        self.policy_arch = policy_arch
        self.policy = make_policy_net(obs_dim, n_actions, hidden, activation, policy_arch)
        self.value = ValueNet(obs_dim, self.value_hidden, activation)

    def meta(self) -> dict:
        """The shapes a checkpoint stores (``model_meta``) to rebuild these networks."""
        return dict(obs_dim=self.obs_dim, n_actions=self.n_actions, hidden=list(self.hidden),
                    activation=self.activation, value_hidden=list(self.value_hidden), policy_arch=self.policy_arch)

    @classmethod
    def from_meta(cls, meta: dict) -> "ActorCritic":
        """Networks of the shapes in ``meta`` (:meth:`meta`; checkpoints from before ``policy_arch``
        existed are MLPs)."""
        return cls(int(meta["obs_dim"]), int(meta["n_actions"]), tuple(meta["hidden"]), meta["activation"],
                   tuple(meta["value_hidden"]), meta.get("policy_arch", "mlp"))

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

    def __init__(self, policy: nn.Module, group: str = GROUP):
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
