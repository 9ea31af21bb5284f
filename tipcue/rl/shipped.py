"""Trained policies shipped inside the package: export from a training checkpoint, load by name.

A shipped policy is two files in ``tipcue/policies/trained/``: ``NAME.pt`` (the policy network's
weights only, loadable with ``torch.load(weights_only=True)``, a few hundred kB for 2 x 256) and
``NAME.json`` (its card: what it needs from the env, what it was trained on, how it was evaluated);
a Markdown model card ``NAME.md`` sits beside them. :mod:`tipcue.policies.registry` registers every
``NAME.json`` it finds, so ``make_policy("NAME")``, ``tipcue rollout --policy NAME`` and
``tipcue bench --policies NAME`` work from an installed wheel.

The policy acts with the argmax of the masked categorical (deterministic), one forward pass for
the satellites deciding together (:class:`tipcue.rl.models.ArgmaxActor`: a numpy copy of the network
for a few satellites, where torch's per-op dispatch was most of the cost; torch for many). It refuses an env whose observation does not match the one it
was trained on, with an error that names the EnvConfig settings it needs.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from . import checkpoint as ckpt
from ..env.observation import ObsLayout
from .models import ArgmaxActor, make_policy_net
from .process import policy_threads

__all__ = ["SHIPPED_FORMAT", "export_policy", "load_shipped", "ShippedPolicy"]

SHIPPED_FORMAT = "tipcue-policy-v1"


class ShippedPolicy:
    """Batched policy ``policy(obs [M, D], {"action_mask": [M, A]}) -> actions [M]`` (argmax)."""

    def __init__(self, name: str, net: nn.Module, obs_dim: int, n_actions: int, requires: dict):
        self.name = name
        #: the torch network; acting runs it through :class:`tipcue.rl.models.ArgmaxActor` (its numpy
        #: copy for a few deciding satellites, torch on policy_threads() threads for many)
        self.net = net.eval()
        self.actor = ArgmaxActor(self.net, policy_threads())
        self.obs_dim = obs_dim
        self.n_actions = n_actions
        #: EnvConfig settings the policy needs (checked, never applied behind the user's back)
        self.requires = dict(requires)

    def _needs(self) -> str:
        return ", ".join(f"{k}={v!r}" for k, v in self.requires.items())

    def __call__(self, obs, info) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        mask = np.asarray(info["action_mask"]).astype(bool)
        if obs.ndim != 2 or obs.shape[1] != self.obs_dim or mask.shape != (obs.shape[0], self.n_actions):
            raise ValueError(
                f"policy {self.name!r} was trained on observations of {self.obs_dim} floats and {self.n_actions} "
                f"actions; got observations {obs.shape} and masks {mask.shape}: use an env with EnvConfig({self._needs()})"
            )
        return self.actor(obs, mask)


def export_policy(checkpoint_path: str | os.PathLike, out_dir: str | os.PathLike, name: str,
                  card: dict[str, Any]) -> tuple[Path, Path]:
    """Write ``NAME.pt`` (policy weights) and ``NAME.json`` (``card`` plus the network's shape and the
    env settings it requires, e.g. ``{"n_obs_targets": 32}``) from a training checkpoint."""
    state = ckpt.load_checkpoint(checkpoint_path)
    ckpt.require_keys(state, checkpoint_path, "model_meta", "model")
    meta = state["model_meta"]
    cfg = state.get("config", {})
    policy_state = {k[len("policy."):]: v for k, v in state["model"].items() if k.startswith("policy.")}
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    pt = out_dir / f"{name}.pt"
    torch.save({"format": SHIPPED_FORMAT, "model_meta": dict(meta), "policy": policy_state}, pt)
    n_obs = int(cfg.get("n_obs_targets", int(meta["n_actions"]) - 1))  # N image actions and the scan
    observation = dict(cfg.get("env_options") or {}).get("observation", "paper")
    if ObsLayout(n_obs, observation).size != int(meta["obs_dim"]):
        raise ValueError(f"{checkpoint_path}: observations of {meta['obs_dim']} floats do not match "
                         f"n_obs_targets={n_obs}, observation={observation!r} of its training config")
    doc = {
        "name": name,
        "format": SHIPPED_FORMAT,
        "weights": pt.name,
        "network": {"obs_dim": meta["obs_dim"], "n_actions": meta["n_actions"], "hidden": list(meta["hidden"]),
                    "activation": meta["activation"], "policy_arch": meta.get("policy_arch", "mlp")},
        "requires": {"n_obs_targets": n_obs, "observation": observation},
        "training_config": cfg,
        **card,
    }
    js = out_dir / f"{name}.json"
    js.write_text(json.dumps(doc, indent=1, default=str))
    return pt, js


def load_shipped(card_path: str | os.PathLike, n_obs_targets: int | None = None, seed: int | None = None,
                 **options) -> ShippedPolicy:
    """The policy described by ``NAME.json``; ``n_obs_targets`` (the env's N) must match its own."""
    if options:
        raise ValueError(f"shipped policies take no options, got {sorted(options)}")
    card_path = Path(card_path)
    expected = f"a {SHIPPED_FORMAT} policy card (JSON, written by train/export_policy.py)"
    try:
        card = json.loads(card_path.read_text())
    except (OSError, ValueError) as exc:
        raise ckpt.LoadError(f"{card_path}: not readable ({ckpt.load_error_reason(exc)}); expected {expected}") from None
    if not isinstance(card, dict) or card.get("format") != SHIPPED_FORMAT or "weights" not in card:
        raise ckpt.LoadError(f"{card_path}: not a {SHIPPED_FORMAT} policy card; expected {expected}")
    weights = card_path.parent / card["weights"]
    state = ckpt.read_torch_file(weights, f"the weights of policy {card.get('name')!r} (written by train/export_policy.py)")
    if not isinstance(state, dict) or state.get("format") != SHIPPED_FORMAT or "policy" not in state:
        raise ckpt.LoadError(f"{weights}: not the weights of a {SHIPPED_FORMAT} policy")
    meta = state["model_meta"]
    needs = dict(card.get("requires", {}))
    if n_obs_targets is not None and "n_obs_targets" in needs and int(n_obs_targets) != int(needs["n_obs_targets"]):
        raise ValueError(
            f"policy {card['name']!r} needs EnvConfig(n_obs_targets={needs['n_obs_targets']}) (its observation is "
            f"{meta['obs_dim']} floats); the env has n_obs_targets={n_obs_targets}"
        )
    net = make_policy_net(int(meta["obs_dim"]), int(meta["n_actions"]), tuple(meta["hidden"]), meta["activation"],
                          meta.get("policy_arch", "mlp"))
    net.load_state_dict(state["policy"])
    return ShippedPolicy(card["name"], net, int(meta["obs_dim"]), int(meta["n_actions"]), needs)
