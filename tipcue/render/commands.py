"""What ``tipcue render`` does: the slew movie (PNG + MP4/GIF) and the constellation figure (PNG)."""

from __future__ import annotations

import time
from pathlib import Path

WHATS = ("all", "slew", "figure")


def play_episode(config, policy: str = "greedy", seed: int = 0, orbits: float = 1.0):
    """An environment after ``orbits`` orbits of ``policy`` (its simulation is what the figure shows)."""
    import tipcue
    from tipcue.env.loop import play_episode as play
    from tipcue.policies import make_policy

    env = tipcue.parallel_env(config)
    pol = make_policy(policy, config.n_obs_targets, seed=seed)
    play(env, pol, seed, stop_at_t_s=orbits * float(env.sim.constellation.period_s[0]))
    return env


def render_outputs(
    out_dir,
    *,
    what: str = "all",
    video_format: str = "mp4",
    width: int = 640,
    height: int = 480,
    fps: float = 15.0,
    camera: str = "both",
    hud: bool = True,
    slew_start_s: float = 400.0,
    target_lead_s: float = 110.0,
    cross_track_km: float = 180.0,
    figure_config=None,
    figure_policy: str = "greedy",
    figure_orbits: float = 1.0,
    seed: int = 0,
) -> dict:
    """Write the outputs to ``out_dir``; returns ``{"files": [...], "slew": {...}, "figure": {...}}``."""
    if what not in WHATS:
        raise ValueError(f"what must be one of {WHATS}, got {what!r}")
    if video_format not in ("mp4", "gif", "none"):
        raise ValueError(f"video format must be mp4, gif or none, got {video_format!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    report: dict = {"files": []}
    if what in ("all", "slew"):
        from .gl import backend_reason, gl_backend
        from .slew import render_slew
        from .video import write_png, write_video

        t0 = time.perf_counter()
        movie = render_slew(
            width=width, height=height, camera=camera, hud=hud, slew_start_s=slew_start_s,
            target_lead_s=target_lead_s, cross_track_km=cross_track_km,
        )  # fmt: skip
        render_s = time.perf_counter() - t0
        key = movie.image_frame if movie.image_frame >= 0 else len(movie.frames) - 1
        report["files"].append(str(write_png(movie.frames[key], out / "slew.png")))
        if video_format != "none":
            report["files"].append(str(write_video(movie.frames, out / f"slew.{video_format}", fps=fps)))
        report["slew"] = {
            **movie.summary(),
            "gl_backend": gl_backend(),
            "gl_backend_reason": backend_reason(),
            "render_s": round(render_s, 2),
            "frames_per_s": round(len(movie.frames) / render_s, 1),
        }
    if what in ("all", "figure"):
        from tipcue.env import EnvConfig

        from .figure import save_constellation_figure

        config = figure_config if figure_config is not None else EnvConfig(target_rate_per_hour=1000.0, seed=seed)
        env = play_episode(config, figure_policy, seed, figure_orbits)
        path = save_constellation_figure(env, out / "constellation.png")
        report["files"].append(str(path))
        sim = env.sim
        report["figure"] = {
            "t_s": sim.t_s,
            "images": len(sim.log.images),
            "known_targets": int(sim.target_outcomes().known_by_any.sum()),
            "policy": figure_policy,
        }
    return report
