"""Learning-curve PNG from a run's CSV logs (TorchRL ``CSVLogger`` layout).

``<run_dir>/csv/scalars/<metric>.csv`` holds ``step,value`` rows (step = decisions trained on).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["read_scalar", "plot_learning_curve"]


def read_scalar(run_dir: str | Path, name: str) -> tuple[np.ndarray, np.ndarray]:
    """``(steps, values)`` of one logged scalar; the last row wins for a repeated step."""
    f = Path(run_dir) / "csv" / "scalars" / f"{name}.csv"
    if not f.is_file():
        return np.zeros(0), np.zeros(0)
    rows: dict[float, float] = {}
    for line in f.read_text().splitlines():
        if line.strip():
            s, v = line.split(",", 1)
            rows[float(s)] = float(v)
    steps = np.array(sorted(rows))
    return steps, np.array([rows[s] for s in steps])


def _smooth(y: np.ndarray, k: int) -> np.ndarray:
    if len(y) < k or k <= 1:
        return y
    c = np.cumsum(np.insert(y, 0, 0.0))
    head = c[1:k] / np.arange(1, k)
    return np.concatenate([head, (c[k:] - c[:-k]) / k])


def plot_learning_curve(
    run_dir: str | Path,
    out: str | Path | None = None,
    baselines: dict[str, float] | None = None,
    title: str | None = None,
) -> Path | None:
    """Plot mean episode reward (and reward per decision) against decisions; returns the PNG
    path, or None when nothing was logged yet. ``baselines`` draws horizontal reference lines
    (e.g. ``{"random": 12.3}``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    out = Path(out) if out is not None else run_dir / "learning_curve.png"
    x_ep, y_ep = read_scalar(run_dir, "episode/reward_mean")
    x_d, y_d = read_scalar(run_dir, "decision/reward_mean")
    if len(x_ep) == 0 and len(x_d) == 0:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    ax = axes[0]
    if len(x_ep):
        ax.plot(x_ep, y_ep, ".", alpha=0.35, color="C0", label="batch mean")
        ax.plot(x_ep, _smooth(y_ep, 10), "-", color="C0", label="moving mean (10)")
    for i, (name, val) in enumerate((baselines or {}).items()):
        ax.axhline(val, ls="--", color=f"C{i + 2}", label=name)
    ax.set_xlabel("decisions trained on")
    ax.set_ylabel("episode reward (sum over satellites)")
    ax.set_title("mean reward per episode")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax = axes[1]
    if len(x_d):
        ax.plot(x_d, y_d, ".", alpha=0.35, color="C1")
        ax.plot(x_d, _smooth(y_d, 10), "-", color="C1")
    ax.set_xlabel("decisions trained on")
    ax.set_ylabel("reward per decision")
    ax.set_title("mean reward per decision")
    ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
