"""Multi-agent PPO with semi-MDP GAE over asynchronous decisions (the training loop).

One iteration::

    batch  = collector.next()              # [W*E, T] env steps (W collectors of E envs each)
    table  = sequencer(batch)              # [W*E*S, K] per-agent decisions, carry-over kept
    (checkpoint here, holding `table`, every `checkpoint_every` batches)
    learner.update(table)                  # semi-MDP GAE, then PPO epochs (tipcue.rl.learner)
    collector.update_policy_weights_()

:class:`PPOTrainer` is the orchestration; each concern has its own module:

* :mod:`tipcue.rl.collectors` -- the collector back-ends: in the main process (``workers=0``, TorchRL
  ``Collector``), in ``workers`` processes (``MultiSyncCollector``, picklable
  :class:`~tipcue.rl.envs.EnvFactory`), or on a Ray cluster (``backend="ray"``, TorchRL
  ``RayCollector``). Each collector steps ``envs_per_worker`` envs together
  (:class:`~tipcue.rl.adapter.VectorAsyncMultiAgentEnv`: one policy forward per step for all of
  them); the batch is one row per env, ``[W*E, T]`` (``W`` = 1 in the main process).
* :mod:`tipcue.rl.learner` -- the PPO update (advantages, epochs, adaptive KL coefficient).
* :mod:`tipcue.rl.resume` -- the checkpoint a run resumes from, the ones it writes, its envs' states.
* :mod:`tipcue.rl.logs` -- episode summaries, CSV / TensorBoard scalars and their trim on resume.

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
import os
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase

from . import checkpoint as ckpt
from . import resume as saved_state
from .collectors import Collection, collector_layout, env_factory, env_options, open_collection, session_seed
from .config import PPOConfig, config_to_dict
from .envs import make_parallel_env
from .learner import PPOLearner, learning_rate, share_rewards
from .logs import EpisodeTracker, collection_metrics, log_scalars, make_loggers, progress_bar, progress_postfix
from .models import ActorCritic, DecidingActor
from .process import configure_torch, torch_threads
from .sequences import DecisionSequencer

__all__ = ["PPOTrainer", "env_factory", "env_options", "share_rewards"]


class PPOTrainer:
    """The training loop; see the module docstring. ``PPOTrainer(cfg).run()``."""

    def __init__(self, cfg: PPOConfig, resume: str | os.PathLike | None = None) -> None:
        if cfg.run_dir is None:  # the caller's config is not changed
            cfg = dataclasses.replace(cfg, run_dir=str(Path("runs") / f"{cfg.preset}-{time.strftime('%Y%m%d-%H%M%S')}"))
        self.cfg = cfg
        configure_torch(cfg.threads)
        self.state_in: dict | None = None
        self.resume_path: Path | None = None
        if resume is not None:
            self.state_in, self.resume_path = saved_state.load_training_state(resume)
        self.run_dir = Path(cfg.run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        saved_state.remove_unfinished_writes(self.run_dir)
        torch.manual_seed(cfg.seed)
        np.random.seed(cfg.seed % 2**32)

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
            saved_state.load_init_weights(self.model, cfg.init_from)
        self.learner = PPOLearner(cfg, self.model)
        self.actor = DecidingActor(self.model.policy)
        self.sequencer = DecisionSequencer()
        self.tracker = EpisodeTracker()
        self.counters = dict(iteration=0, frames=0, decisions=0, updates=0, sessions=0, wall_s=0.0)
        self.pending: TensorDict | None = None  # decision table collected but not trained on
        self.pending_info: dict[str, float] = {}  # its collection-time metrics
        self.collection: Collection | None = None  # this session's collector, while it runs
        self.logger: list = []
        self.dropped_on_resume = 0
        self.resume_env_states: list[bytes] | None = None  # set by run() for an exact resume
        self.collector_nodes: list[str] = []  # ray: the node of each remote collector (its envs: batch rows w*E ..)
        self.resume_note = ""
        if self.state_in is not None:
            self._load(self.state_in)

    # the learner's state, under the trainer's names
    @property
    def optimizer(self) -> torch.optim.Optimizer:
        return self.learner.optimizer

    @property
    def generator(self) -> torch.Generator:
        return self.learner.generator

    @property
    def kl_coef(self) -> float:
        return self.learner.kl_coef

    @kl_coef.setter
    def kl_coef(self, value: float) -> None:
        self.learner.kl_coef = value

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
        """What a saved env state belongs to (:func:`tipcue.rl.collectors.collector_layout`)."""
        return collector_layout(self.cfg)

    def _collection_state(self) -> dict | None:
        """Every collector env's state (``save_env_state``), or None without a running collector.
        Called between batches, while the workers wait: what they return is where they stand."""
        if not self.cfg.save_env_state:
            return None
        if self.collection is None:  # not collected this session: the states it resumed from still hold
            blobs = self.resume_env_states
        else:
            blobs = self.collection.env_states()
        return saved_state.collection_entry(self.collector_layout(), blobs)

    def _load(self, s: dict) -> None:
        self.model.load_state_dict(s["model"])
        self.optimizer.load_state_dict(s["optimizer"])
        self.kl_coef = s["kl_coef"]
        ckpt.set_rng_state(s["rng"], self.generator)
        self.counters = dict(s["counters"])  # (update() sets the rate of a changed --lr, --lr-final or --total-frames)
        self.sequencer.load_state_dict(s["sequencer"])
        self.tracker.load_state_dict(s["tracker"])
        self.pending_info = dict(s.get("pending_info") or {})
        self.pending = saved_state.pending_table(s.get("pending"))

    def save(self, path: Path | None = None, keep: bool = True) -> Path:
        """Write ``checkpoint.pt`` (or ``path``); with ``keep_checkpoints``, also a numbered copy."""
        path = path or self.run_dir / "checkpoint.pt"
        copy = None
        if keep and self.cfg.keep_checkpoints and path.name == "checkpoint.pt":
            copy = self.run_dir / "checkpoints" / f"ckpt_{self.counters['iteration']:06d}.pt"
        return saved_state.write_checkpoint(path, self.state_dict(), copy)

    def _resume_collection(self) -> None:
        """A resumed session's envs: the checkpoint's states when they fit this collector layout
        (exact resume), else fresh episodes, the carried decisions dropped."""
        saved = self.state_in.get("collection")
        layout = self.collector_layout()
        self.resume_env_states = saved_state.resumable_env_states(saved, layout, self.resume_path)
        if self.resume_env_states is not None:
            self.resume_note = f"exact resume: {len(saved['envs'])} env(s) continue their episodes"
            return
        self.dropped_on_resume = self.sequencer.flush()  # envs restart: carried decisions lost
        self.tracker.reset()
        self.resume_note = saved_state.fresh_episodes_note(saved, layout, self.dropped_on_resume)
        if saved is not None:
            warnings.warn(f"resume: {self.resume_note}", stacklevel=3)

    # -- collection ---------------------------------------------------------------------------
    def make_collector(self) -> Collection:
        """This session's collector (:func:`tipcue.rl.collectors.open_collection`). On an exact
        resume its envs restore the checkpoint's states (and are not seeded again)."""
        return open_collection(self.cfg, self.actor, session_seed(self.cfg, self.counters["sessions"]),
                               self.resume_env_states)

    def close_collector(self) -> None:
        """Shut the collector down (its workers end, within TorchRL's 10 s grace) and its weight sync."""
        collection, self.collection = self.collection, None
        if collection is not None:
            collection.close()

    def collector_update_weights(self) -> None:
        if self.collection is not None:
            self.collection.update_weights()

    # -- learning -------------------------------------------------------------------------------
    def advantages(self, table: TensorDict) -> TensorDict:
        """Flat ``[N]`` training samples (valid decisions) with advantage and value target."""
        return self.learner.advantages(table)

    def update(self, table: TensorDict) -> dict[str, float]:
        """PPO epochs on one decision table (:meth:`tipcue.rl.learner.PPOLearner.update`) at the
        learning rate of the run's env steps so far (:func:`tipcue.rl.learner.learning_rate`); returns metrics."""
        self.learner.set_learning_rate(learning_rate(self.cfg, self.counters["frames"]))
        metrics = self.learner.update(table, value_only=self.counters["updates"] < self.cfg.value_warmup_updates)
        if metrics:  # a table without a valid decision trains nothing
            self.counters["updates"] += 1
        return metrics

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
        log_scalars(self.logger, metrics, step=self.counters["decisions"])
        return metrics

    def _next_batch(self, it) -> TensorDictBase:
        """The collector's next ``[W, T]`` batch (one place, so a test can record them)."""
        return next(it)

    def _collect(self, it, t_iter0: float) -> tuple[TensorDictBase, TensorDict, dict[str, float]]:
        """The next batch (one row per env), its decision table and its collection metrics."""
        cfg = self.cfg
        # The env steps in this process while collecting (see tipcue.rl.process).
        with torch_threads(cfg.collect_threads if self.collection.in_process else cfg.threads, after=cfg.threads):
            batch = self._next_batch(it)
        # [T] (one env), [E, T] (one vector env), [W, T] or [W, E, T] (W collectors): one row per env
        batch = batch.reshape(-1, batch.shape[-1])
        collect_s = time.perf_counter() - t_iter0
        table = self.sequencer(share_rewards(batch, cfg.reward_sharing))
        finished = self.tracker(batch)
        self.counters["frames"] += batch.numel()
        self.counters["iteration"] += 1
        return batch, table, collection_metrics(collect_s, self.sequencer.stats, finished, self.tracker)

    def run(self, max_iterations: int | None = None) -> dict[str, Any]:
        """Train until ``total_frames`` (or ``max_iterations`` more batches); returns a summary."""
        cfg = self.cfg
        resumed = self.state_in is not None
        self.logger = make_loggers(cfg.loggers, self.run_dir, self.counters["decisions"] if resumed else None)
        if resumed:
            self.counters["sessions"] += 1
            self._resume_collection()
        bar = progress_bar(cfg.total_frames, self.counters["frames"], cfg.preset) if cfg.progress else None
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
                self.collection = self.make_collector()
                self.collector_nodes = self.collection.nodes
                self.resume_env_states = None  # restored: from now on the collector's envs hold the state
                it = iter(self.collection)
            while more():
                t0 = time.perf_counter()
                batch, table, info = self._collect(it, t0)
                if cfg.checkpoint_every and self.counters["iteration"] % cfg.checkpoint_every == 0:
                    self.pending, self.pending_info = table, info
                    self.save()
                last = self._train_on(table, info, t0)
                iters += 1
                if bar is not None:
                    bar.update(batch.numel())
                    bar.set_postfix(progress_postfix(last))
            self.save(keep=False)  # final, post-update (no pending table)
        finally:
            if bar is not None:
                bar.close()
            self.close_collector()
        summary = {"run_dir": str(self.run_dir), "counters": dict(self.counters), "last": last,
                   "resume_note": self.resume_note, "collector_nodes": list(self.collector_nodes)}
        return summary
