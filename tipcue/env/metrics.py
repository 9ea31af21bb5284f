"""Episode metrics: a function of the event log and the episode's targets and windows.

K% and I% are over the targets with at least one access opportunity after appearing (others could
never be imaged, by geometry); I/K is imaged over known among them. Scan fractions count the time
satellites spend in the scan action (warm-up, active and processing).
"""

from __future__ import annotations

import numpy as np


def scan_time_s(scans: np.ndarray, n_satellites: int, t0_s: float, t1_s: float) -> np.ndarray:
    """Seconds each satellite spent in the scan action within [t0_s, t1_s], array [S]."""
    overlap = np.clip(np.minimum(scans["t_end_s"], t1_s) - np.maximum(scans["t_start_s"], t0_s), 0.0, None)
    return np.bincount(scans["sat"], weights=overlap, minlength=n_satellites)


def episode_metrics(sim) -> dict:
    """Metrics of the current episode of a :class:`tipcue.env.core.TipCueSimulation` (so far)."""
    tables = sim.log.tables()
    n_sat = sim.n_satellites
    t_end = sim.t_s
    period = float(sim.constellation.period_s[0])
    opp = sim.windows.has_opportunity()
    known_any = sim.knowledge.known.any(axis=0)
    imaged = sim.ledger.imaged
    n_opp = int(opp.sum())
    n_known = int((known_any & opp).sum())
    n_imaged = int((imaged & opp).sum())
    images = tables["images"]
    scans = tables["scans"]
    per_sat_scan = scan_time_s(scans, n_sat, 0.0, t_end)
    n_orbits = int(np.ceil(t_end / period - 1e-9)) if t_end > 0 else 0
    per_orbit = np.zeros((n_orbits, n_sat))
    for o in range(n_orbits):
        lo, hi = o * period, min((o + 1) * period, t_end)
        per_orbit[o] = scan_time_s(scans, n_sat, lo, hi) / max(hi - lo, 1e-12)
    total_reward = float(images["reward"].sum()) if images.size else 0.0
    imaged_idx = np.flatnonzero(imaged)
    delay = sim.ledger.first_image_time_s[imaged_idx] - sim.first_reveal_s[imaged_idx]
    imager = sim.first_imager[imaged_idx]
    scanner = sim.first_scanner[imaged_idx]
    decisions = tables["decisions"]
    failures = tables["failures"]
    return {
        "t_s": t_end,
        "n_satellites": n_sat,
        "target_rate_per_hour": sim.rate_per_hour,
        "n_targets": int(sim.targets.n_targets),
        "n_targets_with_opportunity": n_opp,
        "known_pct": 100.0 * n_known / n_opp if n_opp else 0.0,
        "imaged_pct": 100.0 * n_imaged / n_opp if n_opp else 0.0,
        "imaged_per_known_pct": 100.0 * n_imaged / n_known if n_known else 0.0,
        "scan_fraction": float(per_sat_scan.sum() / (n_sat * t_end)) if t_end > 0 else 0.0,
        "scan_fraction_per_satellite": (per_sat_scan / t_end).tolist() if t_end > 0 else [0.0] * n_sat,
        "scan_fraction_per_orbit": per_orbit.tolist(),
        "total_reward": total_reward,
        "reward_per_sat_rate": total_reward / (n_sat * sim.rate_per_hour),
        "unique_images": int(imaged.sum()),
        "total_images": int(images.size),
        "images_per_satellite": np.bincount(images["sat"], minlength=n_sat).tolist() if images.size else [0] * n_sat,
        "decisions": int(decisions.size),
        "failed_actions": {r: int((failures["reason"] == r).sum()) for r in ("masked", "window_closed", "already_imaged")},
        "scans": int(scans.size),
        "scan_to_image_delay_s": delay.tolist(),
        "imager_is_scanner": (imager == scanner).tolist(),
        "imager": imager.tolist(),
        "scanner": scanner.tolist(),
    }
