"""Atomic checkpoints and loading a trained policy.

A checkpoint is one ``torch.save`` file holding only tensors, numbers, strings, lists and dicts
(it loads with ``torch.load(weights_only=True)``). It is written to a temporary file in the same
folder, flushed and fsync'ed, then ``os.replace``'d over the target: a reader (or a resumed run)
sees either the previous checkpoint or the new one, never a half-written file.

What the trainer stores (see :mod:`tipcue.rl.ppo`): format version, config, counters, model and
optimizer state, RNG states (torch global, the trainer's shuffling generator, Python, numpy),
the decision sequencer's carried-over decisions, the episode tracker, for a checkpoint taken
between collecting and training on a batch, that batch's decision table, and (``save_env_state``)
every collector env's state as a uint8 tensor (a pickle made by
:meth:`~tipcue.rl.adapter.AsyncMultiAgentEnv.collection_state`, which a resume loads through an
allow-list, :mod:`tipcue.rl.safe_pickle`: a checkpoint from someone else cannot run code).

A missing or damaged file raises :class:`LoadError`, a ``ValueError`` whose one-line message names
the file and says what was expected (the command lines print it as their error).

:func:`load_policy` gives a callable for PettingZoo loops (``actions = policy(obs, infos)``),
which is what ``tipcue rollout --policy checkpoint:PATH`` needs.
"""

from __future__ import annotations

import os
import random
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch

from .process import inference_threads, policy_threads

__all__ = [
    "FORMAT_VERSION",
    "LoadError",
    "read_torch_file",
    "require_keys",
    "save_checkpoint",
    "load_checkpoint",
    "rng_state",
    "set_rng_state",
    "load_policy",
    "policy_loader",
    "CheckpointPolicy",
]

FORMAT_VERSION = 1

#: What :func:`load_checkpoint` expects, for its error messages.
CHECKPOINT_EXPECTED = "a checkpoint of train/ppo.py or train/bc.py (a .pt file, or a run folder holding checkpoint.pt)"


class LoadError(ValueError):
    """A file that is missing or not what it should be; the message names it and says what was expected."""


def load_error_reason(exc: BaseException) -> str:
    """The gist of a loader's exception in one line: torch's ``weights_only`` errors without their
    advice to retry unsafely, an empty message given a name."""
    noise = ("Weights only load failed", "Please file an issue", "Check the documentation")
    lines = [ln.strip().removeprefix("WeightsUnpickler error:").strip() for ln in str(exc).splitlines()
             if ln.strip() and not ln.strip().startswith(noise)]
    lines = [ln for ln in lines if ln]
    if not lines:
        return f"{type(exc).__name__}: the file is empty or cut short" if isinstance(exc, EOFError) else type(exc).__name__
    return f"{type(exc).__name__}: {lines[0].split('. ')[0].rstrip('.')}"


def read_torch_file(path: str | os.PathLike, expected: str) -> Any:
    """``torch.load(path, weights_only=True)`` on the CPU, or a :class:`LoadError` naming ``path``
    and ``expected`` (what the file should be) when it is missing or unreadable."""
    path = Path(path)
    if not path.exists():
        raise LoadError(f"{path}: no such file; expected {expected}")
    if path.is_dir():
        raise LoadError(f"{path}: a folder, not a file; expected {expected}")
    try:
        with warnings.catch_warnings():  # (torch warns about the pickle protocol of foreign files)
            warnings.simplefilter("ignore")
            return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - torch raises many kinds for a damaged file
        raise LoadError(f"{path}: not readable ({load_error_reason(exc)}); expected {expected}") from None


def save_checkpoint(path: str | os.PathLike, state: dict[str, Any]) -> Path:
    """Write ``state`` to ``path`` atomically (temp file in the same folder + ``os.replace``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    umask = os.umask(0)
    os.umask(umask)
    try:
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it 0600; give it normal file permissions
        with os.fdopen(fd, "wb") as f:
            torch.save(state, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    try:  # make the rename itself durable
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:  # pragma: no cover - some filesystems refuse fsync on directories
        pass
    return path


def checkpoint_file(path: str | os.PathLike) -> Path:
    """``path``, or ``checkpoint.pt`` inside it when it is a run folder."""
    path = Path(path)
    return path / "checkpoint.pt" if path.is_dir() else path


def load_checkpoint(path: str | os.PathLike) -> dict[str, Any]:
    """Load a checkpoint file, or ``checkpoint.pt`` inside a run folder."""
    path = checkpoint_file(path)
    state = read_torch_file(path, CHECKPOINT_EXPECTED)
    if not isinstance(state, dict) or "format_version" not in state:
        raise LoadError(f"{path}: a torch file, but not a tipcue checkpoint (no format_version); "
                        f"expected {CHECKPOINT_EXPECTED}")
    version = state.get("format_version")
    if version != FORMAT_VERSION:
        raise LoadError(f"{path}: checkpoint format {version!r}, expected {FORMAT_VERSION}")
    return state


def require_keys(state: dict[str, Any], path, *keys: str, why: str = f"expected {CHECKPOINT_EXPECTED}") -> None:
    """A :class:`LoadError` naming checkpoint file ``path`` when ``state`` lacks one of ``keys``."""
    missing = [k for k in keys if k not in state]
    if missing:
        raise LoadError(f"{checkpoint_file(path)}: a checkpoint without {', '.join(missing)}; {why}")


def rng_state(generator: torch.Generator | None = None) -> dict[str, Any]:
    """Torch (global and ``generator``), Python and numpy global RNG states, weights_only-safe."""
    kind, keys, pos, has_gauss, cached = np.random.get_state()
    py_version, py_state, py_gauss = random.getstate()
    return {
        "torch": torch.get_rng_state(),
        "generator": None if generator is None else generator.get_state(),
        "python": [py_version, list(py_state), py_gauss],
        "numpy": {
            "kind": kind,
            "keys": torch.from_numpy(keys.astype(np.int64)),
            "pos": int(pos),
            "has_gauss": int(has_gauss),
            "cached": float(cached),
        },
    }


def set_rng_state(state: dict[str, Any], generator: torch.Generator | None = None) -> None:
    torch.set_rng_state(state["torch"])
    if generator is not None and state.get("generator") is not None:
        generator.set_state(state["generator"])
    v, s, g = state["python"]
    random.setstate((v, tuple(s), g))
    n = state["numpy"]
    np.random.set_state(
        (n["kind"], n["keys"].numpy().astype(np.uint32), n["pos"], n["has_gauss"], n["cached"])
    )


def build_model(state: dict[str, Any]):
    """The :class:`~tipcue.rl.models.ActorCritic` stored in a checkpoint, weights loaded."""
    from .models import ActorCritic

    model = ActorCritic.from_meta(state["model_meta"])
    model.load_state_dict(state["model"])
    model.eval()
    return model


class CheckpointPolicy:
    """A trained policy for PettingZoo loops: ``actions = policy(observations, infos)``.

    Only the agents whose ``infos[agent]["needs_action"]`` is true (all of them when ``infos``
    is None) get an action; their observations are batched into one forward pass. Deterministic
    (the argmax, the default) it acts as the shipped policies do (:class:`tipcue.rl.models.ArgmaxActor`:
    the same actions for a checkpoint and its export); sampling runs the torch net; torch passes use
    :attr:`torch_threads` torch threads (:func:`tipcue.rl.process.inference_threads`).
    """

    def __init__(self, model, deterministic: bool = True, env_overrides: dict | None = None) -> None:
        from .models import ArgmaxActor

        self.model = model
        self.deterministic = deterministic
        self.env_overrides = dict(env_overrides or {})
        #: torch threads of a torch forward pass (tipcue.rl.process.policy_threads: 1; None: the process's)
        self.torch_threads = policy_threads()
        self._argmax = ArgmaxActor(model.policy, self.torch_threads) if deterministic else None

    def act_batch(self, observation: np.ndarray, action_mask: np.ndarray) -> np.ndarray:
        if self._argmax is not None:
            return self._argmax(observation, action_mask)
        obs = torch.as_tensor(np.asarray(observation, np.float32))
        mask = torch.as_tensor(np.asarray(action_mask)).bool()
        with inference_threads(self.torch_threads):
            return self.model.act(obs, mask, self.deterministic).numpy()

    def __call__(self, observations, infos=None):
        """PettingZoo dicts -> dict of actions; or, tipcue.policies' batched interface,
        ``policy(obs [M, D], {"action_mask": [M, A]}) -> actions [M]``."""
        if not isinstance(observations, dict):
            return self.act_batch(observations, infos["action_mask"])
        agents = [
            a for a in observations if infos is None or infos.get(a, {}).get("needs_action", True)
        ]
        if not agents:
            return {}
        obs = np.stack([observations[a]["observation"] for a in agents])
        mask = np.stack([observations[a]["action_mask"] for a in agents])
        acts = self.act_batch(obs, mask)
        return {a: int(x) for a, x in zip(agents, acts)}


def load_policy(path: str | os.PathLike, deterministic: bool = True) -> CheckpointPolicy:
    """Load the policy of a checkpoint (file or run folder) for evaluation or rollouts."""
    state = load_checkpoint(path)
    require_keys(state, path, "model_meta", "model")
    cfg = state.get("config", {})
    overrides = {}
    if cfg.get("env") == "tipcue":  # the env settings the network's input needs
        overrides = {"n_obs_targets": cfg["n_obs_targets"]}
        observation = dict(cfg.get("env_options") or {}).get("observation")
        if observation is not None:
            overrides["observation"] = observation
    return CheckpointPolicy(build_model(state), deterministic=deterministic, env_overrides=overrides)


def policy_loader(path: str, n_obs_targets: int, seed: int | None = None) -> CheckpointPolicy:
    """``tipcue.policies`` loader for ``checkpoint:PATH`` (``tipcue rollout --policy checkpoint:PATH``):
    the argmax policy of the checkpoint, checked against the env's observation size."""
    from ..env.observation import ObsLayout

    policy = load_policy(path, deterministic=True)
    observation = policy.env_overrides.get("observation", "paper")
    expected = ObsLayout(int(n_obs_targets), observation).size
    if policy.model.obs_dim != expected:
        raise ValueError(
            f"checkpoint {path!r} was trained on {policy.model.obs_dim} observations, the env gives "
            f"{expected} (n_obs_targets={n_obs_targets}, observation={observation!r}); a toy-env checkpoint "
            "cannot drive tipcue"
        )
    return policy
