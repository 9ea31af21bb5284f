"""A small asynchronous multi-agent toy environment that follows tipcue's environment contract.

It exists to test and smoke-check the RL stack (adapter, decision sequences, semi-MDP GAE, PPO)
without the real satellite simulation. It has the same shape of API as ``tipcue.parallel_env``
(a PettingZoo ``ParallelEnv``), the same asynchrony and a known optimal behaviour.

The task
--------
Each agent ``sat_i`` sees, at each of its decisions, ``n_slots`` fresh "targets", each present with
probability ``p_slot``; a present target has a value ``v ~ U(0, 1)`` and an imaging duration
``d`` drawn from a 0.25 s grid in ``[d_min, d_max]`` (non-integer seconds, and a grid so that
several agents often finish together). Actions: ``i < n_slots`` images target ``i`` (``d`` seconds,
pays ``v`` at the end), the last action (always unmasked) is a "scan" that takes ``scan_duration``
and pays nothing (it is the fallback when nothing is worth imaging). A masked action is legal but
useless: it fails after ``fail_duration`` with zero reward (as in the real env).

When an agent finishes an image worth ``v``, its neighbour ``sat_{i+1}`` is paid ``relay * v`` at
that instant, usually in the middle of the neighbour's own action: reward that goes to an agent
that is not deciding, which the RL code must never lose.

Episodes are truncated at ``episode_time`` (every agent at the same step; pending actions pay
nothing) or, with probability ``terminate_prob`` per episode, terminated at a random time drawn
at reset (all agents at the same step).

Known optimum
-------------
Targets are drawn afresh at every decision, independently of what the agent did, so the
reward-rate-optimal policy is myopic: pick ``argmax_a v_a - rho * d_a`` over unmasked actions,
where ``rho`` (reward per second of one agent, relays excluded) solves
``E[max_a (v_a - rho d_a)] = 0`` (a renewal-reward argument). :func:`oracle_rate` computes
``rho`` and :func:`oracle_actions` the policy; :func:`random_rate` the rate of the uniform-random
policy over unmasked actions. Team reward per agent-second is ``(1 + relay)`` times these (up to
the truncation effect at the end of an episode).

Ground truth
------------
With ``log=True`` the env records every decision it saw: agent, episode, start/end time,
action, the sum of all rewards paid to that agent in ``(t_start, t_end]`` (relays included), and
whether it ended by termination or truncation (:attr:`ToyAsyncEnv.decision_log`). Tests compare
the RL stack's decision sequences with it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

try:  # PettingZoo is a dependency of tipcue; keep the import soft for documentation builds
    from pettingzoo import ParallelEnv
except ImportError:  # pragma: no cover
    ParallelEnv = object  # type: ignore[assignment,misc]

from gymnasium import spaces

__all__ = [
    "ToyConfig",
    "ToyAsyncEnv",
    "ToyEnvFault",
    "make_toy_env",
    "oracle_rate",
    "oracle_actions",
    "random_rate",
]

_EPS = 1e-9


class ToyEnvFault(RuntimeError):
    """The failure :attr:`ToyConfig.fail_at_step` asks for."""


@dataclass(frozen=True)
class ToyConfig:
    """Configuration of :class:`ToyAsyncEnv` (all times in simulated seconds)."""

    n_agents: int = 3
    n_slots: int = 4
    episode_time: float = 60.0
    p_slot: float = 0.6
    d_min: float = 0.5
    d_max: float = 3.0
    d_quantum: float = 0.25
    scan_duration: float = 1.25
    fail_duration: float = 0.25
    relay: float = 0.25
    terminate_prob: float = 0.25
    seed: int | None = None
    log: bool = False
    #: raise ``ToyEnvFault`` at this env step, counted over the env's life (0: at its first reset);
    #: a way to test how a collector or a training run handles an env that fails
    fail_at_step: int | None = None

    def __post_init__(self) -> None:
        def check(cond: bool, field: str, allowed: str) -> None:
            if not cond:
                raise ValueError(f"ToyConfig.{field}={getattr(self, field)!r}: must be {allowed}")

        check(isinstance(self.n_agents, int) and self.n_agents >= 1, "n_agents", "an int >= 1")
        check(isinstance(self.n_slots, int) and self.n_slots >= 1, "n_slots", "an int >= 1")
        check(self.episode_time > 0, "episode_time", "> 0")
        check(0.0 <= self.p_slot <= 1.0, "p_slot", "in [0, 1]")
        check(self.d_quantum > 0, "d_quantum", "> 0")
        check(0 < self.d_min <= self.d_max, "d_min", "in (0, d_max]")
        check(self.scan_duration > 0, "scan_duration", "> 0")
        check(self.fail_duration > 0, "fail_duration", "> 0")
        check(self.relay >= 0, "relay", ">= 0")
        check(0.0 <= self.terminate_prob <= 1.0, "terminate_prob", "in [0, 1]")
        check(self.fail_at_step is None or (isinstance(self.fail_at_step, int) and self.fail_at_step >= 0),
              "fail_at_step", "None or an int >= 0")

    @property
    def obs_dim(self) -> int:
        return 3 * self.n_slots + 1

    @property
    def n_actions(self) -> int:
        return self.n_slots + 1

    def duration_grid(self) -> np.ndarray:
        n = int(np.floor((self.d_max - self.d_min) / self.d_quantum + 1e-9)) + 1
        return self.d_min + self.d_quantum * np.arange(n)


def _draw_slots(cfg: ToyConfig, rng: np.random.Generator, n: int):
    """Fresh targets for ``n`` agents: values [n, K], durations [n, K], present flags [n, K]."""
    grid = cfg.duration_grid()
    present = rng.random((n, cfg.n_slots)) < cfg.p_slot
    value = rng.random((n, cfg.n_slots))
    dur = grid[rng.integers(0, len(grid), size=(n, cfg.n_slots))]
    value = np.where(present, value, 0.0)
    dur = np.where(present, dur, 0.0)
    return value, dur, present


class ToyAsyncEnv(ParallelEnv):
    """Asynchronous toy tip-and-cue env following tipcue's ParallelEnv contract (see module doc)."""

    metadata = {"name": "tipcue_toy_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(self, config: ToyConfig | None = None, **overrides: Any) -> None:
        cfg = config if config is not None else ToyConfig()
        if overrides:
            cfg = dataclasses.replace(cfg, **overrides)
        self.config = cfg
        S, K = cfg.n_agents, cfg.n_slots
        self.possible_agents = [f"sat_{i}" for i in range(S)]
        self.agents: list[str] = []
        self._obs_space = spaces.Dict(
            {
                "observation": spaces.Box(-np.inf, np.inf, (cfg.obs_dim,), np.float32),
                "action_mask": spaces.Box(0, 1, (cfg.n_actions,), np.int8),
            }
        )
        self._act_space = spaces.Discrete(cfg.n_actions)
        self._rng = np.random.default_rng(cfg.seed)
        self.episode = -1
        self.decision_log: list[dict] = []
        self.reward_log: list[tuple[int, int, float, float]] = []  # (episode, agent, t, amount)
        # per-agent state
        self._value = np.zeros((S, K))
        self._dur = np.zeros((S, K))
        self._present = np.zeros((S, K), bool)
        self._needs = np.zeros(S, bool)
        self._busy_until = np.zeros(S)
        self._pay = np.zeros(S)  # paid at the end of the current action
        self._t_decision = np.zeros(S)
        self._action = np.zeros(S, np.int64)
        self._acc = np.zeros(S)  # ground truth: rewards since the last decision
        self.t = 0.0
        self._t_end = cfg.episode_time
        self._terminating = False
        self._steps_taken = 0  # resets and steps over the env's life (for fail_at_step)

    # -- PettingZoo API ---------------------------------------------------------------------
    def observation_space(self, agent: str) -> spaces.Dict:
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Discrete:
        return self._act_space

    def _count_step(self) -> None:
        at = self.config.fail_at_step
        if at is not None and self._steps_taken >= at:
            raise ToyEnvFault(f"toy env: failing at step {self._steps_taken} as configured (fail_at_step={at})")
        self._steps_taken += 1

    def reset(self, seed: int | None = None, options: dict | None = None):
        cfg = self.config
        if self._steps_taken == 0:
            self._count_step()  # fail_at_step=0: the first reset fails
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        S = cfg.n_agents
        self.episode += 1
        self.agents = list(self.possible_agents)
        self.t = 0.0
        if self._rng.random() < cfg.terminate_prob:
            self._t_end = float(self._rng.uniform(0.3, 0.9) * cfg.episode_time)
            self._terminating = True
        else:
            self._t_end = float(cfg.episode_time)
            self._terminating = False
        self._value, self._dur, self._present = _draw_slots(cfg, self._rng, S)
        self._needs[:] = True
        self._busy_until[:] = 0.0
        self._pay[:] = 0.0
        self._t_decision[:] = 0.0
        self._acc[:] = 0.0
        dt = np.zeros(S)
        return self._observations(), self._infos(dt)

    def step(self, actions: dict):
        cfg = self.config
        if not self.agents:
            raise RuntimeError("step() called on a finished episode: call reset() first")
        self._count_step()
        S = cfg.n_agents
        deciding = np.flatnonzero(self._needs)
        for i in deciding:
            agent = self.possible_agents[i]
            if agent not in actions:
                raise ValueError(f"agent {agent!r} must decide now but no action was given")
            a = actions[agent]
            if isinstance(a, np.ndarray):
                if a.size != 1:
                    raise ValueError(f"action for {agent!r} must be a scalar, got shape {a.shape}")
                a = a.reshape(()).item()
            if isinstance(a, (bool, np.bool_)) or not float(a).is_integer():
                raise ValueError(f"action for {agent!r} must be an integer, got {a!r}")
            a = int(a)
            if not 0 <= a < cfg.n_actions:
                raise ValueError(f"action for {agent!r} must be in [0, {cfg.n_actions}), got {a}")
            self._start_action(i, a)
        # simulate until at least one agent finishes (or the episode ends)
        t_next = float(self._busy_until.min())
        ended = t_next >= self._t_end - _EPS
        if ended:
            t_next = self._t_end
        self.t = t_next
        finishing = self._busy_until <= t_next + _EPS
        rewards = np.zeros(S)
        fin = np.flatnonzero(finishing)
        for i in fin:
            v = self._pay[i]
            rewards[i] += v
            if cfg.relay > 0 and v > 0 and S > 1:
                rewards[(i + 1) % S] += cfg.relay * v
        self._acc += rewards
        if cfg.log:
            for i in np.flatnonzero(rewards):
                self.reward_log.append((self.episode, int(i), t_next, float(rewards[i])))
        dt = t_next - self._t_decision
        terminated = ended and self._terminating
        truncated = ended and not self._terminating
        # decisions that end now: finished actions, or every pending one at the end of the episode
        closing = np.ones(S, bool) if ended else finishing
        if cfg.log:
            for i in np.flatnonzero(closing):
                self.decision_log.append(
                    dict(
                        episode=self.episode,
                        agent=int(i),
                        t_start=float(self._t_decision[i]),
                        t_end=t_next,
                        action=int(self._action[i]),
                        reward=float(self._acc[i]),
                        terminated=bool(terminated),
                        truncated=bool(truncated),
                        finished=bool(finishing[i]),
                    )
                )
        self._acc[closing] = 0.0
        self._needs[:] = finishing
        if fin.size:
            v, d, p = _draw_slots(cfg, self._rng, fin.size)
            self._value[fin], self._dur[fin], self._present[fin] = v, d, p
        obs = self._observations()
        infos = self._infos(dt)
        agents = list(self.possible_agents)
        rew = {a: float(rewards[i]) for i, a in enumerate(agents)}
        terms = {a: bool(terminated) for a in agents}
        truncs = {a: bool(truncated) for a in agents}
        # the decision time of an agent that must decide now is now
        self._t_decision[finishing] = t_next
        if ended:
            self.agents = []
        return obs, rew, terms, truncs, infos

    def render(self) -> None:
        return None

    def close(self) -> None:
        return None

    # -- internals --------------------------------------------------------------------------
    def _start_action(self, i: int, a: int) -> None:
        cfg = self.config
        self._action[i] = a
        if a == cfg.n_slots:  # scan
            dur, pay = cfg.scan_duration, 0.0
        elif self._present[i, a]:
            dur, pay = self._dur[i, a], self._value[i, a]
        else:  # masked: legal but useless
            dur, pay = cfg.fail_duration, 0.0
        self._busy_until[i] = self.t + dur
        self._pay[i] = pay
        self._t_decision[i] = self.t
        self._needs[i] = False

    def _mask(self) -> np.ndarray:
        S = self.config.n_agents
        return np.concatenate([self._present, np.ones((S, 1), bool)], axis=1).astype(np.int8)

    def _observations(self) -> dict:
        cfg = self.config
        S = cfg.n_agents
        obs = np.concatenate(
            [
                self._value,
                self._dur / cfg.d_max,
                self._present.astype(np.float64),
                np.full((S, 1), self.t / cfg.episode_time),
            ],
            axis=1,
        ).astype(np.float32)
        mask = self._mask()
        return {
            a: {"observation": obs[i], "action_mask": mask[i]}
            for i, a in enumerate(self.possible_agents)
        }

    def _infos(self, dt: np.ndarray) -> dict:
        mask = self._mask()
        return {
            a: {
                "needs_action": bool(self._needs[i]),
                "dt": float(dt[i]),
                "t": float(self.t),
                "action_mask": mask[i],
            }
            for i, a in enumerate(self.possible_agents)
        }


def make_toy_env(config: ToyConfig | None = None, **overrides: Any) -> ToyAsyncEnv:
    """Top-level (picklable) factory, the toy counterpart of ``tipcue.parallel_env``."""
    return ToyAsyncEnv(config, **overrides)


# -- known optimum ---------------------------------------------------------------------------


def _sample_decisions(cfg: ToyConfig, n: int, seed: int):
    rng = np.random.default_rng(seed)
    v, d, p = _draw_slots(cfg, rng, n)
    values = np.concatenate([v, np.zeros((n, 1))], axis=1)
    durs = np.concatenate([d, np.full((n, 1), cfg.scan_duration)], axis=1)
    mask = np.concatenate([p, np.ones((n, 1), bool)], axis=1)
    return values, durs, mask


def oracle_rate(cfg: ToyConfig | None = None, n_samples: int = 200_000, seed: int = 0) -> float:
    """Optimal reward per second of one agent (own images, relays excluded), by bisection."""
    cfg = cfg or ToyConfig()
    values, durs, mask = _sample_decisions(cfg, n_samples, seed)
    lo, hi = 0.0, 1.0 / cfg.d_min
    for _ in range(60):
        rho = 0.5 * (lo + hi)
        gain = np.where(mask, values - rho * durs, -np.inf).max(axis=1).mean()
        lo, hi = (rho, hi) if gain > 0 else (lo, rho)
    return 0.5 * (lo + hi)


def random_rate(cfg: ToyConfig | None = None, n_samples: int = 200_000, seed: int = 0) -> float:
    """Reward per second of one agent under the uniform-random policy over unmasked actions."""
    cfg = cfg or ToyConfig()
    values, durs, mask = _sample_decisions(cfg, n_samples, seed)
    n_valid = mask.sum(axis=1)
    ev = (values * mask).sum(axis=1) / n_valid
    ed = (durs * mask).sum(axis=1) / n_valid
    return float(ev.mean() / ed.mean())


def oracle_actions(
    observation: np.ndarray, action_mask: np.ndarray, rho: float, cfg: ToyConfig | None = None
) -> np.ndarray:
    """Rate-optimal actions for a batch of toy observations ``[n, 3K+1]`` and masks ``[n, K+1]``."""
    cfg = cfg or ToyConfig()
    K = cfg.n_slots
    obs = np.asarray(observation, np.float64).reshape(-1, 3 * K + 1)
    mask = np.asarray(action_mask).reshape(-1, K + 1).astype(bool)
    v = np.concatenate([obs[:, :K], np.zeros((len(obs), 1))], axis=1)
    d = np.concatenate([obs[:, K : 2 * K] * cfg.d_max, np.full((len(obs), 1), cfg.scan_duration)], 1)
    score = np.where(mask, v - rho * d, -np.inf)
    return score.argmax(axis=1)
