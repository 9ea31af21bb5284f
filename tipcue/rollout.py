"""Run one episode of a policy and report its metrics (``tipcue rollout``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .env import EnvConfig, TipCueParallelEnv
from .env.loop import play_episode
from .env.metrics import EpisodeMetrics


def run_episode(env: TipCueParallelEnv, policy, seed: int | None = None, progress: bool = False) -> dict:
    """Play one episode with ``policy(obs [M, D], info) -> actions [M]`` for the deciding satellites
    (:func:`tipcue.env.loop.play_episode`).

    Returns the episode metrics plus wall-clock figures (``wall_s``, ``reset_wall_s``, ``steps``).
    """
    if not progress:
        played = play_episode(env, policy, seed)
    else:
        from tqdm import tqdm

        agent0 = env.possible_agents[0]
        total_s = round(env.sim.k_final * env.sim.control_period_s)
        with tqdm(total=total_s, unit="sim s", desc="episode", leave=False) as bar:
            played = play_episode(env, policy, seed,
                                  on_step=lambda infos: bar.update(round(infos[agent0]["t"]) - bar.n))
    return {**env.metrics().as_dict(), "wall_s": played.wall_s, "reset_wall_s": played.reset_wall_s,
            "steps": played.steps}


#: (metric, label, format) of the summary: the labelled fields of EpisodeMetrics.
SUMMARY_KEYS = EpisodeMetrics.summary_lines()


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
