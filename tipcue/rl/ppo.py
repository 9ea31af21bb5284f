"""Multi-agent PPO with semi-MDP GAE over asynchronous decisions (the training loop).

One iteration::

    batch  = collector.next()              # [W*E, T] env steps (W collectors of E envs each)
    table  = sequencer(batch)              # [W*E*S, K] per-agent decisions, carry-over kept
    (checkpoint here, holding `table`, every `checkpoint_every` batches)
    V, V'  = value(obs), value(next_obs)   # no grad
    A, G   = semi_mdp_gae(...)             # gamma ** dt per decision
    PPO epochs over the flat valid decisions (clipped ratio, value loss, entropy, KL penalty)
    collector.update_policy_weights_()

Collection: in the main process (``workers=0``, TorchRL ``Collector``), in ``workers``
processes (``MultiSyncCollector``, picklable :class:`~tipcue.rl.envs.EnvFactory`), or on a Ray
cluster (``backend="ray"``, TorchRL ``RayCollector``). Each collector steps ``envs_per_worker``
envs together (:class:`~tipcue.rl.adapter.VectorAsyncMultiAgentEnv`: one policy forward per step
for all of them); the batch is one row per env, ``[W*E, T]`` (``W`` = 1 in the main process).

Resume. A checkpoint is taken *after* collecting batch ``k`` and *before* training on it, and
holds that batch's decision table with the model, optimizer, RNG states and counters; the end of
a run writes a final (post-update) checkpoint. ``--resume`` reloads it and first performs update
``k``, bit-for-bit the update the killed run was doing (test_rl_checkpoint). With
``save_env_state`` (the default) the checkpoint also holds every collector env's whole state
between two batches (:meth:`~tipcue.rl.adapter.AsyncMultiAgentEnv.collection_state`: the env
mid-episode, the collector's next input, the RNG of the policy's sampling noise), fetched from the worker
processes or Ray actors while they wait for the next batch; the resumed run builds its collector
around envs that restore those states, so it continues the same episodes and collects the same
batches as a run that was never stopped (test_rl_exact_resume), and the decisions carried over at
the checkpoint complete. Without it (or when the collector layout changed: another ``workers``,
``envs_per_worker``, ``backend`` or ``ray_collectors``), collection restarts with fresh episodes seeded from ``seed``
and the resume count, and the carried decisions are dropped (``seq/dropped_on_resume``; at most
one per agent and env). Logs are cut back to the checkpoint's step so curves do not double up.
"""

from __future__ import annotations

import dataclasses
import math
import os
import shutil
import time
import warnings
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase

from . import checkpoint as ckpt
from .adapter import GROUP, check_collection_state
from .config import PPOConfig, config_to_dict
from .loss import ppo_loss
from .process import configure_torch, torch_threads
from .envs import EnvFactory, make_parallel_env
from .gae import semi_mdp_gae
from .models import ActorCritic, DecidingActor
from .sequences import DecisionSequencer

__all__ = ["PPOTrainer", "env_factory", "env_options"]


def env_options(cfg: PPOConfig) -> dict[str, Any]:
    """Keyword arguments of the env constructor for ``cfg``."""
    if cfg.env == "toy":
        return {"n_agents": cfg.n_satellites, **cfg.env_options}
    orbits = cfg.episode_orbits
    if isinstance(orbits, float) and orbits.is_integer():
        orbits = int(orbits)  # EnvConfig's field is an int (15) unless fractions are allowed
    return {
        "constellation": cfg.constellation,
        "n_satellites": cfg.n_satellites,
        "target_rate_per_hour": cfg.target_rate_per_hour,
        "comm": cfg.comm,
        "episode_orbits": orbits,
        "n_obs_targets": cfg.n_obs_targets,
        **cfg.env_options,
    }


def env_factory(cfg: PPOConfig, seed: int | None = None) -> EnvFactory:
    """One collector's env: ``cfg.envs_per_worker`` envs stepped together when above 1."""
    return EnvFactory(cfg.env, env_options(cfg), seed, n_envs=cfg.envs_per_worker)


def share_rewards(batch: TensorDictBase, sharing: float) -> TensorDictBase:
    """The batch with each agent's per-step reward mixed with the agents' mean, ``(1 - sharing) r_i
    + sharing * mean_j r_j`` (``PPOConfig.reward_sharing``); the team's total per step is kept."""
    if sharing == 0.0:
        return batch
    key = ("next", GROUP, "reward")
    r = batch.get(key)  # [..., S, 1]
    mixed = (1.0 - sharing) * r + sharing * r.mean(dim=-2, keepdim=True)
    out = batch.clone(recurse=False)
    out.set(key, mixed)
    return out


def ray_node_id(actor) -> str:
    """The id of the Ray node a remote collector (actor) runs on."""
    import ray

    return ray.get(actor.__ray_call__.remote(lambda _self: ray.get_runtime_context().get_node_id()))


class EpisodeTracker:
    """Per-env running sums of team reward and decisions; finished-episode summaries."""

    def __init__(self) -> None:
        self.running_reward: torch.Tensor | None = None
        self.running_decisions: torch.Tensor | None = None
        self.recent: deque = deque(maxlen=100)
        self.episodes = 0

    def reset(self) -> None:
        self.running_reward = None
        self.running_decisions = None

    def state_dict(self) -> dict:
        return {
            "running_reward": self.running_reward,
            "running_decisions": self.running_decisions,
            "recent": [list(x) for x in self.recent],
            "episodes": self.episodes,
        }

    def load_state_dict(self, s: dict) -> None:
        self.running_reward = s["running_reward"]
        self.running_decisions = s["running_decisions"]
        self.recent = deque((tuple(x) for x in s["recent"]), maxlen=100)
        self.episodes = s["episodes"]

    def __call__(self, batch: TensorDictBase) -> list[tuple[float, float, float]]:
        """Update with a ``[W, T]`` batch; return (reward, decisions, sim_time) of finished ones."""
        r = batch.get(("next", GROUP, "reward")).sum((-2, -1)).to(torch.float64)  # [W, T]
        n = batch.get((GROUP, "mask")).sum(-1).to(torch.float64)
        done = batch.get(("next", "done")).reshape(r.shape)
        t_end = batch.get(("next", GROUP, "t"))[..., 0, 0]
        W = r.shape[0]
        if self.running_reward is None or self.running_reward.shape[0] != W:
            self.running_reward = torch.zeros(W, dtype=torch.float64)
            self.running_decisions = torch.zeros(W, dtype=torch.float64)
        finished = []
        for w in range(W):
            prev = 0
            for j in done[w].nonzero().flatten().tolist():
                ep_r = float(self.running_reward[w] + r[w, prev : j + 1].sum())
                ep_n = float(self.running_decisions[w] + n[w, prev : j + 1].sum())
                finished.append((ep_r, ep_n, float(t_end[w, j])))
                self.running_reward[w] = 0.0
                self.running_decisions[w] = 0.0
                prev = j + 1
            self.running_reward[w] += r[w, prev:].sum()
            self.running_decisions[w] += n[w, prev:].sum()
        self.recent.extend(finished)
        self.episodes += len(finished)
        return finished


def _csv_row_step(line: str) -> float | None:
    """The step of a ``step,value`` log row, or None for anything else (a row cut by a kill)."""
    parts = line.split(",")
    if len(parts) != 2:
        return None
    try:
        step = float(parts[0])
        float(parts[1])
    except ValueError:
        return None
    return step


def _remove_unfinished_writes(run_dir: Path) -> None:
    """Temp files of writes a kill interrupted (checkpoints, kept copies, config, CSV trims): the
    files they were to replace are intact, so the temps are dropped."""
    for pattern in (".checkpoint.pt.*.tmp", "checkpoints/*.tmp", ".config.json.tmp", "csv/**/.*.csv.tmp"):
        for f in run_dir.glob(pattern):
            f.unlink(missing_ok=True)


def _trim_csv_logs(csv_root: Path, step: int) -> None:
    """Drop CSV log rows after ``step`` (a resumed run logs them again) and any row a kill cut short;
    each file is replaced atomically, so a kill during the trim leaves the old or the new file."""
    if not csv_root.is_dir():
        return
    for f in csv_root.rglob("*.csv"):
        text = f.read_text()
        lines = text.splitlines()
        keep = [ln for ln in lines if (s := _csv_row_step(ln)) is not None and s <= step]
        if keep != lines or (text and not text.endswith("\n")):
            tmp = f.with_name(f".{f.name}.tmp")
            tmp.write_text("".join(ln + "\n" for ln in keep))
            os.replace(tmp, f)


class PPOTrainer:
    """The training loop; see the module docstring. ``PPOTrainer(cfg).run()``."""

    def __init__(self, cfg: PPOConfig, resume: str | os.PathLike | None = None) -> None:
        if cfg.run_dir is None:  # the caller's config is not changed
            cfg = dataclasses.replace(cfg, run_dir=str(Path("runs") / f"{cfg.preset}-{time.strftime('%Y%m%d-%H%M%S')}"))
        self.cfg = cfg
        configure_torch(cfg.threads)
        self.state_in: dict | None = None
        self.resume_path = None if resume is None else ckpt.checkpoint_file(resume)
        if resume is not None:
            self.state_in = ckpt.load_checkpoint(resume)
            ckpt.require_keys(self.state_in, resume, "model", "optimizer", "counters", "rng", "sequencer", "tracker",
                              why="a checkpoint to resume holds the training state (train/bc.py's do not: start "
                              "from its weights with --init-from)")
        self.run_dir = Path(cfg.run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        _remove_unfinished_writes(self.run_dir)
        torch.manual_seed(cfg.seed)
        np.random.seed(cfg.seed % 2**32)
        self.generator = torch.Generator().manual_seed(cfg.seed + 1)

        # spaces from one env instance (closed again)
        probe = make_parallel_env(cfg.env, env_options(cfg), cfg.seed)
        agent0 = probe.possible_agents[0]
        space = probe.observation_space(agent0)
        self.obs_dim = int(space["observation"].shape[0])
        self.n_actions = int(space["action_mask"].shape[0])
        self.n_agents = len(probe.possible_agents)
        probe.close()

        self.model = ActorCritic(
            self.obs_dim, self.n_actions, cfg.hidden, cfg.activation, cfg.value_hidden, cfg.policy_arch
        )
        if cfg.init_from is not None and resume is None:
            self._init_weights(cfg.init_from)
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=cfg.lr, eps=cfg.adam_eps)
        self.actor = DecidingActor(self.model.policy)
        self.sequencer = DecisionSequencer()
        self.tracker = EpisodeTracker()
        self.kl_coef = cfg.kl_coef
        self.counters = dict(iteration=0, frames=0, decisions=0, updates=0, sessions=0, wall_s=0.0)
        self.pending: TensorDict | None = None  # decision table collected but not trained on
        self.pending_info: dict[str, float] = {}  # its collection-time metrics
        self.collector = None
        self._weight_sync = None  # the worker collector's weight-sync scheme
        self.logger = None
        self.dropped_on_resume = 0
        self.resume_env_states: list[bytes] | None = None  # set by run() for an exact resume
        self.collector_nodes: list[str] = []  # ray: the node of each remote collector (its envs: batch rows w*E ..)
        self.resume_note = ""
        if self.state_in is not None:
            self._load(self.state_in)

    def _init_weights(self, path: str) -> None:
        """Network weights from another checkpoint (e.g. behaviour cloning); shapes must match."""
        try:
            src = ckpt.load_checkpoint(path)
            ckpt.require_keys(src, path, "model_meta", "model")
        except ckpt.LoadError as exc:
            raise ckpt.LoadError(f"--init-from: {exc}") from None
        mine, theirs = self.model_meta(), src["model_meta"]
        theirs = ActorCritic.from_meta(theirs).meta()  # the defaults of older checkpoints filled in
        if mine != theirs:
            raise ValueError(
                f"--init-from {path!r}: its networks {theirs} do not match this run's {mine}; set --hidden / "
                "--value-hidden / --activation / --policy-arch to match"
            )
        self.model.load_state_dict(src["model"])

    # -- state ------------------------------------------------------------------------------
    def model_meta(self) -> dict:
        return self.model.meta()

    def state_dict(self) -> dict:
        return {
            "format_version": ckpt.FORMAT_VERSION,
            "config": config_to_dict(self.cfg),
            "model_meta": self.model_meta(),
            "model": self.model.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "kl_coef": float(self.kl_coef),
            "rng": ckpt.rng_state(self.generator),
            "counters": dict(self.counters),
            "sequencer": self.sequencer.state_dict(),
            "tracker": self.tracker.state_dict(),
            "pending": None if self.pending is None else self.pending.to_dict(),
            "pending_info": dict(self.pending_info) if self.pending is not None else None,
            "collection": self._collection_state(),
        }

    def collector_layout(self) -> list:
        """What a saved env state belongs to: the backend, its number of collectors and (where above
        1) the envs each steps together; a layout saved before ``envs_per_worker`` existed is of 1."""
        cfg = self.cfg
        layout = ["ray", int(cfg.ray_collectors)] if cfg.backend == "ray" else ["local", int(cfg.workers)]
        return layout + ([int(cfg.envs_per_worker)] if cfg.envs_per_worker > 1 else [])

    def _collection_state(self) -> dict | None:
        """Every collector env's state (``save_env_state``), or None without a running collector.
        Called between batches, while the workers wait: what they return is where they stand."""
        if not self.cfg.save_env_state:
            return None
        if self.collector is None:  # not collected this session: the states it resumed from still hold
            blobs = self.resume_env_states
        elif self.cfg.backend == "ray" or self.cfg.workers > 0:
            blobs = self.collector.map_fn("env.collection_state")
        else:
            blobs = [self.collector.env.collection_state()]
        if blobs is None:
            return None
        envs = [torch.frombuffer(bytearray(b), dtype=torch.uint8) for b in blobs]
        return {"layout": self.collector_layout(), "envs": envs}

    def _load(self, s: dict) -> None:
        self.model.load_state_dict(s["model"])
        self.optimizer.load_state_dict(s["optimizer"])
        for group in self.optimizer.param_groups:  # allow a changed --lr on resume
            group["lr"] = self.cfg.lr
        self.kl_coef = s["kl_coef"]
        ckpt.set_rng_state(s["rng"], self.generator)
        self.counters = dict(s["counters"])
        self.sequencer.load_state_dict(s["sequencer"])
        self.tracker.load_state_dict(s["tracker"])
        p = s.get("pending")
        self.pending_info = dict(s.get("pending_info") or {})
        self.pending = None
        if p is not None:
            self.pending = TensorDict.from_dict(p, auto_batch_size=False)
            self.pending.batch_size = self.pending["valid"].shape

    def save(self, path: Path | None = None, keep: bool = True) -> Path:
        """Write ``checkpoint.pt`` (or ``path``); with ``keep_checkpoints``, also a numbered copy."""
        path = path or self.run_dir / "checkpoint.pt"
        out = ckpt.save_checkpoint(path, self.state_dict())
        if keep and self.cfg.keep_checkpoints and path.name == "checkpoint.pt":
            keep = self.run_dir / "checkpoints" / f"ckpt_{self.counters['iteration']:06d}.pt"
            keep.parent.mkdir(exist_ok=True)
            tmp = keep.with_suffix(".tmp")
            shutil.copyfile(out, tmp)
            os.replace(tmp, keep)
        return out

    # -- collection ---------------------------------------------------------------------------
    def _session_seed(self) -> int:
        return self.cfg.seed + 100_003 * self.counters["sessions"]

    def make_collector(self):
        """This session's collector: :meth:`_ray_collector` (``backend="ray"``), :meth:`_in_process_collector`
        (``workers <= 0``) or :meth:`_worker_collector` (``workers`` processes). On an exact resume its
        envs restore the checkpoint's states (and are not seeded again)."""
        cfg, seed = self.cfg, self._session_seed()
        if cfg.backend == "ray":
            return self._ray_collector(seed)
        if cfg.workers <= 0:
            return self._in_process_collector(seed)
        return self._worker_collector(seed)

    def _frames_per_batch(self, n_collectors: int) -> int:
        """``frames_per_batch`` rounded down to a multiple of all the envs (at least one step of each)."""
        n = n_collectors * self.cfg.envs_per_worker
        return max(n, self.cfg.frames_per_batch // n * n)

    def _env_factories(self, seed: int, n: int) -> list[EnvFactory]:
        factories = [env_factory(self.cfg, seed + i) for i in range(n)]
        if self.resume_env_states is not None:
            factories = [f.resuming(b) for f, b in zip(factories, self.resume_env_states, strict=True)]
        return factories

    def _ray_collector(self, seed: int):
        """TorchRL's RayCollector: ``ray_collectors`` remote collectors (one env each)."""
        from torchrl.collectors import Collector
        from torchrl.collectors.distributed import RayCollector

        cfg = self.cfg
        n = cfg.ray_collectors
        col = RayCollector(
            self._env_factories(seed, n),
            policy=self.actor,
            frames_per_batch=self._frames_per_batch(n),
            total_frames=1 << 62,  # RayCollector has no "unbounded" (-1); we stop ourselves
            collector_class=Collector,
            collector_kwargs={"auto_register_policy_transforms": False},
            sync=True,
            ray_init_config=None if cfg.ray_address is None else {"address": cfg.ray_address},
            remote_configs={
                "num_cpus": cfg.ray_cpus_per_collector,
                "num_gpus": 0,
                "memory": int(cfg.ray_memory_gb * 1024**3),
            },
        )
        if self.resume_env_states is None:
            col.set_seed(seed)
        col.update_policy_weights_(self.actor)  # initialise the Ray weight sync
        self.collector_nodes = [ray_node_id(c) for c in col.remote_collectors]
        return col

    def _in_process_collector(self, seed: int):
        """One env stepped in this process."""
        from torchrl.collectors import Collector

        cfg = self.cfg
        col = Collector(
            self._env_factories(seed, 1)[0](),
            self.actor,
            frames_per_batch=self._frames_per_batch(1),
            total_frames=-1,
            auto_register_policy_transforms=False,
        )
        # the env's first reset is seeded by the factory, and so is the policy's sampling noise
        # (the adapter's sample_noise): this process's torch RNG plays no part in collection
        return col

    def _worker_collector(self, seed: int):
        """``workers`` processes, one env each (MultiSyncCollector, shared-memory weight sync)."""
        from torchrl.collectors import MultiSyncCollector
        from torchrl.weight_update import SharedMemWeightSyncScheme

        cfg = self.cfg
        W = cfg.workers
        # workers keep a private copy, refreshed by update_policy_weights_() after each update
        self._weight_sync = SharedMemWeightSyncScheme(atomic=True)
        try:
            col = MultiSyncCollector(
                self._env_factories(seed, W),
                self.actor,
                frames_per_batch=self._frames_per_batch(W),
                total_frames=-1,
                cat_results="stack",
                auto_register_policy_transforms=False,
                weight_sync_schemes={"policy": self._weight_sync},
                num_threads=cfg.threads,  # (it would otherwise lower this process to 1 thread)
            )
        except BaseException:  # a worker failed to start: TorchRL has ended the workers
            self._close_weight_sync()
            raise
        if self.resume_env_states is None:
            col.set_seed(seed)
        return col

    def _close_weight_sync(self) -> None:
        """Close the workers' weight-sync queues now. TorchRL leaves that to the scheme's ``__del__``,
        which, when the interpreter exits after a worker failed at start, waits forever to start a
        queue thread (the run then hangs instead of exiting with the worker's error)."""
        scheme, self._weight_sync = self._weight_sync, None
        if scheme is not None:
            scheme.shutdown()

    def close_collector(self) -> None:
        """Shut the collector down (its workers end, within TorchRL's 10 s grace) and its weight sync."""
        try:
            if self.collector is not None:
                self.collector.shutdown()
        finally:
            self.collector = None
            self._close_weight_sync()

    # -- learning -------------------------------------------------------------------------------
    @torch.no_grad()
    def _values(self, obs: torch.Tensor, chunk: int = 8192) -> torch.Tensor:
        if obs.shape[0] == 0:
            return torch.zeros(0)
        return torch.cat([self.model.value(obs[i : i + chunk]) for i in range(0, len(obs), chunk)])

    def advantages(self, table: TensorDict) -> TensorDict:
        """Flat ``[N]`` training samples (valid decisions) with advantage and value target."""
        cfg = self.cfg
        valid = table["valid"]
        v = self._values(table["observation"][valid])
        nv = self._values(table["next_observation"][valid])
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
        return TensorDict(
            {
                "observation": table["observation"][valid],
                "action_mask": table["action_mask"][valid],
                "action": table["action"][valid],
                "old_log_prob": table["action_log_prob"][valid].to(torch.float32),
                "advantage": adv[valid].to(torch.float32),
                "value_target": target[valid].to(torch.float32),
                "old_value": v.to(torch.float32),
                "reward": table["reward"][valid],
                "dt": table["dt"][valid],
            },
            batch_size=(int(valid.sum()),),
        )

    def update(self, table: TensorDict) -> dict[str, float]:
        """PPO epochs on one decision table; returns metrics."""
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
                mb = data[idx]
                dist = self.model.dist(mb["observation"], mb["action_mask"])
                terms = ppo_loss(
                    dist.log_prob(mb["action"]), mb["old_log_prob"], mb["advantage"],
                    self.model.value(mb["observation"]), mb["value_target"], dist.entropy(),
                    clip_eps=cfg.clip_eps, vf_coef=cfg.vf_coef, ent_coef=cfg.ent_coef, kl_coef=self.kl_coef,
                    normalize_advantage=cfg.normalize_advantage, vf_loss_clip=cfg.vf_loss_clip,
                )  # fmt: skip
                loss = terms.total
                if not torch.isfinite(loss):
                    raise FloatingPointError(
                        f"non-finite PPO loss (policy {float(terms.policy)}, value {float(terms.value)}); "
                        "check the observations and rewards for inf/nan"
                    )
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                if cfg.max_grad_norm is not None:
                    gn = torch.nn.utils.clip_grad_norm_(self.model.parameters(), cfg.max_grad_norm)
                else:
                    gn = torch.nn.utils.clip_grad_norm_(self.model.parameters(), float("inf"))
                self.optimizer.step()
                for k, val in (
                    ("loss/policy", terms.policy),
                    ("loss/value", terms.value),
                    ("loss/entropy", terms.entropy),
                    ("ppo/approx_kl", terms.approx_kl),
                    ("ppo/clip_frac", terms.clip_frac),
                    ("ppo/grad_norm", gn),
                ):
                    sums[k] = sums.get(k, 0.0) + float(val.detach())
                count += 1
                epoch_kl.append(float(terms.approx_kl.detach()))
            kls.append(float(np.mean(epoch_kl)))
            if cfg.target_kl_stop is not None and kls[-1] > 1.5 * cfg.target_kl_stop:
                break
        metrics = {k: v / count for k, v in sums.items()}
        mean_kl = float(np.mean(kls))
        if self.kl_coef > 0:  # RLlib's adaptive KL coefficient
            if mean_kl > 2.0 * cfg.kl_target:
                self.kl_coef *= 1.5
            elif mean_kl < 0.5 * cfg.kl_target:
                self.kl_coef *= 0.5
        tgt, old_v = data["value_target"], data["old_value"]
        var = tgt.var()
        metrics["ppo/explained_var"] = float(1 - (tgt - old_v).var() / var) if var > 0 else 0.0
        metrics["ppo/kl_coef"] = float(self.kl_coef)
        metrics["ppo/epochs_done"] = float(len(kls))
        metrics["decision/advantage_mean"] = float(data["advantage"].mean())
        metrics["decision/value_target_mean"] = float(tgt.mean())
        self.counters["updates"] += 1
        return metrics

    # -- logging ----------------------------------------------------------------------------------
    def _make_logger(self, resume_step: int | None):
        names = [n.strip() for n in self.cfg.loggers.split(",") if n.strip()]
        loggers = []
        if "csv" in names:
            from torchrl.record.loggers import CSVLogger

            if resume_step is not None:
                _trim_csv_logs(self.run_dir / "csv" / "scalars", resume_step)
            loggers.append(CSVLogger(exp_name="csv", log_dir=str(self.run_dir)))
        if "tensorboard" in names:
            try:
                import tensorboard  # noqa: F401
                from torchrl.record.loggers import TensorboardLogger
            except ImportError:
                warnings.warn("tensorboard is not installed: logging to CSV only", stacklevel=2)
            else:
                purge = None if resume_step is None else resume_step + 1

                class _TB(TensorboardLogger):  # purge events a resumed run logs again
                    def _create_experiment(self):
                        from torch.utils.tensorboard import SummaryWriter

                        return SummaryWriter(
                            log_dir=os.path.join(self.log_dir, self.exp_name), purge_step=purge
                        )

                loggers.append(_TB(exp_name="tb", log_dir=str(self.run_dir)))
        return loggers

    def _log(self, metrics: dict[str, float], step: int) -> None:
        for lg in self.logger or []:
            for k, v in metrics.items():
                if v is not None and math.isfinite(v):
                    lg.log_scalar(k, float(v), step=step)

    # -- loop -----------------------------------------------------------------------------------
    def _train_on(self, table: TensorDict, info: dict[str, float], t_iter0: float) -> dict:
        t0 = time.perf_counter()
        metrics = self.update(table)
        train_s = time.perf_counter() - t0
        self.pending = None
        self.collector_update_weights()
        valid = table["valid"]
        n = int(valid.sum())
        self.counters["decisions"] += n
        wall = time.perf_counter() - t_iter0
        self.counters["wall_s"] += wall
        metrics.update(info)
        metrics["time/train_s"] = train_s
        metrics["time/iteration_s"] = wall
        metrics["counters/decisions"] = float(self.counters["decisions"])
        metrics["counters/frames"] = float(self.counters["frames"])
        metrics["counters/iteration"] = float(self.counters["iteration"])
        metrics["counters/wall_s"] = float(self.counters["wall_s"])
        metrics["throughput/decisions_per_s"] = n / wall if wall > 0 else 0.0
        metrics["decision/count"] = float(n)
        if n:
            metrics["decision/reward_mean"] = float(table["reward"][valid].mean())
            metrics["decision/dt_mean"] = float(table["dt"][valid].mean())
        self._log(metrics, step=self.counters["decisions"])
        return metrics

    def _next_batch(self, it) -> TensorDictBase:
        """The collector's next ``[W, T]`` batch (one place, so a test can record them)."""
        return next(it)

    def collector_update_weights(self) -> None:
        if self.collector is not None:
            self.collector.update_policy_weights_()

    def run(self, max_iterations: int | None = None) -> dict[str, Any]:
        """Train until ``total_frames`` (or ``max_iterations`` more batches); returns a summary."""
        cfg = self.cfg
        resumed = self.state_in is not None
        resume_step = self.counters["decisions"] if resumed else None
        self.logger = self._make_logger(resume_step)
        if resumed:
            self.counters["sessions"] += 1
            saved = self.state_in.get("collection")
            if saved is not None and list(saved["layout"]) == self.collector_layout():
                self.resume_env_states = [t.numpy().tobytes() for t in saved["envs"]]
                for i, blob in enumerate(self.resume_env_states):  # here, before a worker unpickles it
                    try:
                        check_collection_state(blob, f"env state {i}")
                    except ValueError as exc:
                        raise ckpt.LoadError(f"{self.resume_path}: {exc}") from None
                self.resume_note = f"exact resume: {len(saved['envs'])} env(s) continue their episodes"
            else:
                self.dropped_on_resume = self.sequencer.flush()  # envs restart: carried decisions lost
                self.tracker.reset()
                why = ("the checkpoint holds no env state" if saved is None else
                       f"the collector changed ({saved['layout']} -> {self.collector_layout()})")
                self.resume_note = (f"fresh episodes ({why}); {self.dropped_on_resume} carried decision(s) dropped")
                if saved is not None:
                    warnings.warn(f"resume: {self.resume_note}", stacklevel=2)
        try:
            from tqdm.auto import tqdm
        except ImportError:  # pragma: no cover
            tqdm = None
        bar = None
        if cfg.progress and tqdm is not None:
            bar = tqdm(total=cfg.total_frames, initial=self.counters["frames"], unit="step",
                       dynamic_ncols=True, desc=cfg.preset)
        last: dict[str, Any] = {}
        iters = 0
        try:
            if self.pending is not None:  # redo the update the checkpoint was taken before
                t0 = time.perf_counter()
                info = {**self.pending_info, "seq/dropped_on_resume": float(self.dropped_on_resume)}
                last = self._train_on(self.pending, info, t0)
                iters += 1
            def more() -> bool:
                return self.counters["frames"] < cfg.total_frames and (
                    max_iterations is None or iters < max_iterations
                )

            if more():
                self.collector = self.make_collector()
                self.resume_env_states = None  # restored: from now on the collector's envs hold the state
                it = iter(self.collector)
            while more():
                t0 = time.perf_counter()
                in_process = cfg.backend == "local" and cfg.workers <= 0
                # The env steps in this process while collecting (see tipcue.rl.process).
                with torch_threads(cfg.collect_threads if in_process else cfg.threads, after=cfg.threads):
                    batch = self._next_batch(it)
                # [T] (one env), [E, T] (one vector env), [W, T] or [W, E, T] (W collectors): one row per env
                batch = batch.reshape(-1, batch.shape[-1])
                collect_s = time.perf_counter() - t0
                table = self.sequencer(share_rewards(batch, cfg.reward_sharing))
                finished = self.tracker(batch)
                self.counters["frames"] += batch.numel()
                self.counters["iteration"] += 1
                st = self.sequencer.stats
                info = {
                    "time/collect_s": collect_s,
                    "seq/completed_carried": float(st.completed_carried),
                    "seq/pending": float(st.pending),
                    "seq/orphans": float(st.orphans),
                    "episode/finished": float(len(finished)),
                    "counters/episodes": float(self.tracker.episodes),
                }
                if finished:
                    info["episode/reward_mean"] = float(np.mean([f[0] for f in finished]))
                    info["episode/decisions_mean"] = float(np.mean([f[1] for f in finished]))
                    info["episode/sim_time_mean"] = float(np.mean([f[2] for f in finished]))
                if self.tracker.recent:
                    info["episode/reward_mean_100"] = float(np.mean([f[0] for f in self.tracker.recent]))
                if cfg.checkpoint_every and self.counters["iteration"] % cfg.checkpoint_every == 0:
                    self.pending, self.pending_info = table, info
                    self.save()
                last = self._train_on(table, info, t0)
                iters += 1
                if bar is not None:
                    bar.update(batch.numel())
                    post = {"dec/s": f"{last.get('throughput/decisions_per_s', 0):.0f}"}
                    if "episode/reward_mean_100" in last:
                        post["ep_R"] = f"{last['episode/reward_mean_100']:.3g}"
                    if "decision/reward_mean" in last:
                        post["R/dec"] = f"{last['decision/reward_mean']:.3g}"
                    bar.set_postfix(post)
            self.save(keep=False)  # final, post-update (no pending table)
        finally:
            if bar is not None:
                bar.close()
            self.close_collector()
        summary = {"run_dir": str(self.run_dir), "counters": dict(self.counters), "last": last,
                   "resume_note": self.resume_note, "collector_nodes": list(self.collector_nodes)}
        return summary
