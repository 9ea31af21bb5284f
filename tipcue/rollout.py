"""Run one episode of a policy and report its metrics (``tipcue rollout``)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from .env import EnvConfig, TipCueParallelEnv


def run_episode(env: TipCueParallelEnv, policy, seed: int | None = None, progress: bool = False) -> dict:
    """Play one episode with ``policy(obs [M, D], info) -> actions [M]`` for the deciding satellites.

    Returns the episode metrics plus wall-clock figures (``wall_s``, ``reset_wall_s``, ``steps``).
    """
    t0 = time.perf_counter()
    obs, infos = env.reset(seed=seed)
    t_reset = time.perf_counter() - t0
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=round(env.sim.k_final * env.sim.control_period_s), unit="sim s", desc="episode", leave=False)
    steps = 0
    last_t = 0.0
    while env.agents:
        need = [a for a in env.agents if infos[a]["needs_action"]]
        actions = {}
        if need:
            acts = policy(np.stack([obs[a]["observation"] for a in need]),
                          {"action_mask": np.stack([obs[a]["action_mask"] for a in need])})
            actions = dict(zip(need, (int(x) for x in acts)))
        obs, rew, term, trunc, infos = env.step(actions)
        steps += 1
        if bar is not None:
            t = infos[env.possible_agents[0]]["t"]
            bar.update(round(t - last_t))
            last_t = t
    if bar is not None:
        bar.close()
    metrics = env.metrics()
    metrics.update(wall_s=time.perf_counter() - t0, reset_wall_s=t_reset, steps=steps)
    return metrics


SUMMARY_KEYS = (
    ("known_pct", "K%", "{:.1f}"),
    ("imaged_pct", "I%", "{:.1f}"),
    ("imaged_per_known_pct", "I/K %", "{:.1f}"),
    ("scan_fraction", "scan fraction", "{:.3f}"),
    ("total_reward", "sum of rewards", "{:.2f}"),
    ("reward_per_sat_rate", "reward / (S x rate)", "{:.4f}"),
    ("unique_images", "unique images", "{}"),
    ("total_images", "total images", "{}"),
    ("decisions", "decisions", "{}"),
    ("n_targets_with_opportunity", "targets with an opportunity", "{}"),
)


def format_summary(metrics: dict) -> str:
    lines = [f"{label:>28}: {fmt.format(metrics[key])}" for key, label, fmt in SUMMARY_KEYS]
    lines.append(f"{'images per satellite':>28}: {metrics['images_per_satellite']}")
    lines.append(f"{'scan fraction per satellite':>28}: {[round(x, 3) for x in metrics['scan_fraction_per_satellite']]}")
    delays = np.asarray(metrics["scan_to_image_delay_s"])
    if delays.size:
        same = np.mean(metrics["imager_is_scanner"]) * 100
        lines.append(f"{'scan-to-image delay':>28}: median {np.median(delays):.0f} s, imaged by the scanner {same:.1f} %")
    failed = metrics["failed_actions"]
    lines.append(f"{'failed actions':>28}: {failed}")
    lines.append(
        f"{'wall time':>28}: {metrics['wall_s']:.2f} s (reset {metrics['reset_wall_s']:.2f} s), "
        f"{metrics['t_s'] / metrics['wall_s']:.0f} sim s per wall s, {metrics['decisions'] / metrics['wall_s']:.0f} decisions per s"
    )
    return "\n".join(lines)


def rollout(config: EnvConfig, policy_name: str, seed: int | None, progress: bool = True, log_json=None,
            log_csv=None, as_json: bool = False) -> dict:
    from .policies import config_for, make_policy

    config = config_for(policy_name, config)  # e.g. the oracle needs knowledge="oracle"
    env = TipCueParallelEnv(config)
    policy = make_policy(policy_name, config.n_obs_targets, seed=seed)
    metrics = run_episode(env, policy, seed=seed, progress=progress)
    if log_json:
        env.event_log.to_json(Path(log_json))
    if log_csv:
        env.event_log.to_csv(Path(log_csv))
    head = (f"{config.constellation}-{config.n_satellites}, rate {metrics['target_rate_per_hour']:.0f}/h, "
            f"comm {config.comm}, {config.episode_orbits:g} orbits, policy {policy_name}, seed {seed}")
    if as_json:
        print(json.dumps({"run": head, **metrics}))
    else:
        print(head)
        print(format_summary(metrics))
    return metrics
