"""Kick-starting PPO from a heuristic: behaviour cloning of the policy and value pre-training.

1. :func:`collect_teacher_data` plays episodes with a teacher policy (e.g. ``greedy``) and records,
   per decision of every satellite, its observation, action mask and the teacher's action, plus the
   semi-MDP discounted return that followed (paper eqs. 5-7 with the reward at the end of each
   action: ``G_k = gamma**dt_k * (R_k + G_{k+1})``, 0 after the episode's last decision).
2. :func:`clone` fits the :class:`~tipcue.rl.models.ActorCritic`'s policy to the teacher's actions
   (cross-entropy over the legal actions) and its value net to the returns (squared error), on a
   train split, and reports accuracy on held-out decisions.
3. :func:`save_cloned` writes a checkpoint in the trainer's format; ``train/ppo.py --init-from
   PATH`` starts PPO from its weights (fresh optimizer and counters).

``train/bc.py`` is the command line.
"""

from __future__ import annotations

import dataclasses
import json
import time
from typing import Any

import numpy as np
import torch

from . import checkpoint as ckpt
from .config import PPOConfig, config_to_dict
from .envs import make_parallel_env
from .models import ActorCritic, masked_dist

__all__ = ["TeacherData", "collect_teacher_data", "clone", "CloneReport", "save_cloned"]


@dataclasses.dataclass
class TeacherData:
    """Decisions of a teacher: ``obs [n, D]`` float32, ``mask [n, A]`` bool, ``action [n]`` int64,
    ``ret [n]`` float32 (discounted return from the decision on), ``episode [n]`` (episode index)."""

    obs: np.ndarray
    mask: np.ndarray
    action: np.ndarray
    ret: np.ndarray
    episode: np.ndarray
    episode_rewards: list[float]
    wall_s: float

    @property
    def n(self) -> int:
        return int(self.action.shape[0])

    def save(self, path, about: dict[str, Any]) -> None:
        """Write the decisions to ``path`` (npz) with ``about`` (what produced them: teacher, env
        options, seeds), which :meth:`load` checks."""
        np.savez_compressed(path, obs=self.obs, mask=self.mask, action=self.action, ret=self.ret,
                            episode=self.episode, episode_rewards=np.asarray(self.episode_rewards),
                            wall_s=np.asarray(self.wall_s), about=np.asarray(json.dumps(about, sort_keys=True,
                                                                                          default=str)))

    @classmethod
    def load(cls, path, about: dict[str, Any]) -> "TeacherData":
        """Decisions saved by :meth:`save`; ``ValueError`` if they came from other settings than ``about``
        (:class:`~tipcue.rl.checkpoint.LoadError` if the file is missing or not such an npz)."""
        expected = "teacher decisions saved by train/bc.py --teacher-data (an .npz)"
        try:
            with np.load(path) as npz:  # (allow_pickle=False: its arrays only, no objects)
                z = {k: npz[k] for k in ("about", "obs", "mask", "action", "ret", "episode", "episode_rewards",
                                         "wall_s")}
            theirs = json.loads(str(z["about"]))
        except FileNotFoundError:
            raise ckpt.LoadError(f"{path}: no such file; expected {expected}") from None
        except Exception as exc:  # noqa: BLE001 - a damaged npz raises many kinds
            raise ckpt.LoadError(f"{path}: not readable ({ckpt.load_error_reason(exc)}); expected {expected}") from None
        mine = json.loads(json.dumps(about, sort_keys=True, default=str))
        if theirs != mine:
            diff = {k: (theirs.get(k), mine.get(k)) for k in set(theirs) | set(mine) if theirs.get(k) != mine.get(k)}
            raise ValueError(f"{path}: teacher data from other settings (saved, asked): {diff}")
        return cls(z["obs"], z["mask"], z["action"], z["ret"], z["episode"], [float(x) for x in z["episode_rewards"]],
                   float(z["wall_s"]))


def _teacher_episode(env, teacher, seed: int, gamma: float) -> dict:
    """One teacher episode: its decisions' observations, masks, actions and semi-MDP returns."""
    obs, infos = env.reset(seed=seed)
    agents = list(env.possible_agents)
    obs_l, mask_l, act_l, ret_l = [], [], [], []
    # per agent: its decisions' (row index, reward received since, dt) in order
    rows: dict[str, list[int]] = {a: [] for a in agents}
    acc = {a: 0.0 for a in agents}
    rew_k: dict[str, list[float]] = {a: [] for a in agents}
    dt_k: dict[str, list[float]] = {a: [] for a in agents}
    total = 0.0
    while env.agents:
        deciding = [a for a in agents if infos[a]["needs_action"]]
        for a in deciding:
            if rows[a]:  # the previous decision ends here
                rew_k[a].append(acc[a])
                dt_k[a].append(float(infos[a]["dt"]))
            acc[a] = 0.0
        if deciding:
            o = np.stack([obs[a]["observation"] for a in deciding])
            m = np.stack([obs[a]["action_mask"] for a in deciding])
            acts = np.asarray(teacher(o, {"action_mask": m}))
            for i, a in enumerate(deciding):
                rows[a].append(len(act_l))
                obs_l.append(o[i])
                mask_l.append(m[i])
                act_l.append(int(acts[i]))
                ret_l.append(0.0)
            actions = dict(zip(deciding, (int(x) for x in acts)))
        else:
            actions = {}
        obs, rew, _, _, infos = env.step(actions)
        for a in agents:
            acc[a] += float(rew[a])
            total += float(rew[a])
    for a in agents:  # the last decision: its reward so far, no bootstrap (end of the episode)
        if rows[a] and len(rew_k[a]) < len(rows[a]):
            rew_k[a].append(acc[a])
            dt_k[a].append(float(infos[a]["dt"]))
        g = 0.0
        for idx, r, dt in zip(reversed(rows[a]), reversed(rew_k[a]), reversed(dt_k[a])):
            g = gamma**dt * (r + g)
            ret_l[idx] = g
    return dict(obs=obs_l, mask=mask_l, action=act_l, ret=ret_l, total=total)


def _teacher_episode_job(env_options: dict, teacher_name: str, seed: int, gamma: float) -> dict:
    """A worker process's episode: its own env and teacher (made from the name, seeded by ``seed``)."""
    from ..policies import make_policy
    from .process import configure_torch

    configure_torch(1)

    env = make_parallel_env("tipcue", env_options)
    teacher = make_policy(teacher_name, env.config.n_obs_targets, seed=seed)
    try:
        return _teacher_episode(env, teacher, seed, gamma)
    finally:
        env.close()


def collect_teacher_data(env_options: dict, teacher, n_episodes: int, seed: int = 0, gamma: float = 0.995,
                         progress=None, jobs: int = 1) -> TeacherData:
    """Play ``n_episodes`` (seeds ``seed, seed + 1, ...``) of the tipcue env with ``teacher`` and record
    every decision (see the module docstring).

    ``teacher`` is a ``tipcue.policies`` callable, or a policy name: then each episode gets its own
    teacher made with the episode's seed, and ``jobs`` > 1 plays episodes in that many processes
    (the data are the same for any ``jobs``: episodes are put together in seed order).
    """
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be an int >= 1, got {jobs!r}")
    by_name = isinstance(teacher, str)
    if jobs > 1 and not by_name:
        raise ValueError("jobs > 1 needs the teacher as a tipcue.policies name (each process makes its own)")
    t0 = time.perf_counter()
    episodes: list[dict] = []

    def done(ep: dict) -> None:
        episodes.append(ep)
        if progress is not None:
            progress(len(episodes), n_episodes, len(ep["action"]), ep["total"])

    seeds = [seed + i for i in range(n_episodes)]
    if jobs > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            for ep in pool.map(_teacher_episode_job, [env_options] * n_episodes, [teacher] * n_episodes, seeds,
                               [gamma] * n_episodes):
                done(ep)
    else:
        env = make_parallel_env("tipcue", env_options)
        if by_name:
            from ..policies import make_policy
        for s in seeds:
            policy = make_policy(teacher, env.config.n_obs_targets, seed=s) if by_name else teacher
            done(_teacher_episode(env, policy, s, gamma))
        env.close()
    return TeacherData(
        obs=np.asarray([o for ep in episodes for o in ep["obs"]], dtype=np.float32),
        mask=np.asarray([m for ep in episodes for m in ep["mask"]]).astype(bool),
        action=np.asarray([a for ep in episodes for a in ep["action"]], dtype=np.int64),
        ret=np.asarray([r for ep in episodes for r in ep["ret"]], dtype=np.float32),
        episode=np.concatenate([np.full(len(ep["action"]), i, dtype=np.int64) for i, ep in enumerate(episodes)]),
        episode_rewards=[ep["total"] for ep in episodes], wall_s=time.perf_counter() - t0,
    )


@dataclasses.dataclass
class CloneReport:
    train_accuracy: float
    heldout_accuracy: float
    heldout_chance_accuracy: float  # a uniform choice among the legal actions
    heldout_contested_accuracy: float  # on held-out decisions with >= 2 legal actions
    heldout_contested_chance: float
    heldout_contested_n: int
    heldout_value_r2: float
    epochs: int
    n_train: int
    n_heldout: int
    wall_s: float

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def clone(data: TeacherData, hidden=(256, 256), activation: str = "tanh", epochs: int = 20, lr: float = 1e-3,
          minibatch_size: int = 1024, heldout_fraction: float = 0.1, value_coef: float = 1.0, seed: int = 0,
          model: ActorCritic | None = None, log=None, policy_arch: str = "mlp",
          value_hidden=None) -> tuple[ActorCritic, CloneReport]:
    """Fit an :class:`ActorCritic` to ``data`` (a new one of ``hidden`` / ``value_hidden`` (none: the same)
    / ``policy_arch`` unless ``model`` is given); the held-out decisions are whole episodes (the last
    ``heldout_fraction`` of them, at least one when there are two or more)."""
    if not 0.0 <= heldout_fraction < 1.0:
        raise ValueError(f"heldout_fraction must be in [0, 1), got {heldout_fraction}")
    torch.manual_seed(seed)
    n_ep = int(data.episode.max()) + 1
    n_hold = max(1, int(round(heldout_fraction * n_ep))) if (heldout_fraction > 0 and n_ep >= 2) else 0
    hold = data.episode >= n_ep - n_hold
    obs = torch.as_tensor(data.obs)
    mask = torch.as_tensor(data.mask)
    act = torch.as_tensor(data.action)
    ret = torch.as_tensor(data.ret)
    if model is None:
        model = ActorCritic(obs.shape[1], mask.shape[1], hidden, activation, value_hidden, policy_arch)
    train_idx = torch.as_tensor(np.flatnonzero(~hold))
    hold_idx = torch.as_tensor(np.flatnonzero(hold))
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    g = torch.Generator().manual_seed(seed)
    t0 = time.perf_counter()
    model.train()
    for epoch in range(epochs):
        perm = train_idx[torch.randperm(train_idx.numel(), generator=g)]
        tot, n = 0.0, 0
        for i in range(0, perm.numel(), minibatch_size):
            b = perm[i:i + minibatch_size]
            d = masked_dist(model.policy(obs[b]), mask[b])
            loss_pi = -d.log_prob(act[b]).mean()
            loss_v = ((model.value(obs[b]) - ret[b]) ** 2).mean()
            loss = loss_pi + value_coef * loss_v
            opt.zero_grad()
            loss.backward()
            opt.step()
            tot += float(loss_pi.detach()) * b.numel()
            n += b.numel()
        if log is not None:
            log(epoch + 1, epochs, tot / max(n, 1))
    model.eval()

    @torch.no_grad()
    def accuracy(idx):
        if idx.numel() == 0:
            return float("nan")
        pred = masked_dist(model.policy(obs[idx]), mask[idx]).mode
        return float((pred == act[idx]).float().mean())

    def chance_of(idx):
        return float((1.0 / mask[idx].sum(-1).float()).mean()) if idx.numel() else float("nan")

    contested = hold_idx[mask[hold_idx].sum(-1) >= 2] if hold_idx.numel() else hold_idx
    with torch.no_grad():
        chance = chance_of(hold_idx)
        if hold_idx.numel():
            v = model.value(obs[hold_idx])
            r = ret[hold_idx]
            r2 = float(1.0 - ((v - r) ** 2).sum() / ((r - r.mean()) ** 2).sum().clamp_min(1e-12))
        else:
            r2 = float("nan")
    report = CloneReport(accuracy(train_idx), accuracy(hold_idx), chance, accuracy(contested), chance_of(contested),
                         int(contested.numel()), r2, epochs, int(train_idx.numel()), int(hold_idx.numel()),
                         time.perf_counter() - t0)
    return model, report


def save_cloned(path, model: ActorCritic, cfg: PPOConfig, extra: dict[str, Any] | None = None):
    """A checkpoint with ``model`` in the trainer's format (``load_policy``, ``--init-from``)."""
    state = {
        "format_version": ckpt.FORMAT_VERSION,
        "config": config_to_dict(cfg),
        "model_meta": model.meta(),
        "model": model.state_dict(),
        "behaviour_cloning": dict(extra or {}),
    }
    return ckpt.save_checkpoint(path, state)
