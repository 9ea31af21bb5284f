"""Episode metrics: a function of the event log and the episode's targets and windows.

K% and I% are over the targets with at least one access opportunity after appearing (others could
never be imaged, by geometry); I/K is imaged over known among them. Scan fractions count the time
satellites spend in the scan action (warm-up, active and processing).

:class:`EpisodeMetrics` is the one definition of the metrics: their names, types, units and what
they mean; the benchmark's results columns and the rollout's summary derive from it. Each field's
``metadata``: ``kind`` (``"scalar"``: a number per episode, a results column; ``"per_reason"``: a
count per failure reason, one column each; ``"list"``: per satellite or orbit, a JSON column;
``"detail"``: per imaged target, kept beside the results; ``"key"``: part of the benchmark cell),
``doc`` and, for the rollout's summary, ``label`` and ``fmt``.
"""

from __future__ import annotations

import collections.abc
import dataclasses

import numpy as np

from .events import FAILURE_REASONS


def scan_time_s(scans: np.ndarray, n_satellites: int, t0_s: float, t1_s: float) -> np.ndarray:
    """Seconds each satellite spent in the scan action within [t0_s, t1_s], array [S]."""
    overlap = np.clip(np.minimum(scans["t_end_s"], t1_s) - np.maximum(scans["t_start_s"], t0_s), 0.0, None)
    return np.bincount(scans["sat"], weights=overlap, minlength=n_satellites)


def _m(kind: str, doc: str, label: str | None = None, fmt: str | None = None):
    return dataclasses.field(metadata={"kind": kind, "doc": doc, "label": label, "fmt": fmt})


@dataclasses.dataclass(frozen=True, eq=False)
class EpisodeMetrics(collections.abc.Mapping):
    """An episode's metrics (so far). Read as attributes or as a mapping (``m["total_reward"]``;
    equal to a dict of the same items); :meth:`as_dict` is a plain JSON-ready dict."""

    t_s: float = _m("scalar", "simulation time at the end [s]")
    n_satellites: int = _m("key", "satellites S")
    target_rate_per_hour: float = _m("scalar", "the episode's target rate [1/h]")
    n_targets: int = _m("scalar", "targets that appeared")
    n_targets_with_opportunity: int = _m("scalar", "targets with at least one access opportunity after appearing",
                                         "targets with an opportunity", "{}")
    known_pct: float = _m("scalar", "K%: of those, known to some satellite [%]", "K%", "{:.1f}")
    imaged_pct: float = _m("scalar", "I%: of those, imaged [%]", "I%", "{:.1f}")
    imaged_per_known_pct: float = _m("scalar", "I/K: imaged over known among them [%]", "I/K %", "{:.1f}")
    scan_fraction: float = _m("scalar", "share of satellite time in the scan action", "scan fraction", "{:.3f}")
    total_reward: float = _m("scalar", "sum of every image's reward", "sum of rewards", "{:.2f}")
    reward_per_sat_rate: float = _m("scalar", "total reward / (S x rate)", "reward / (S x rate)", "{:.4f}")
    unique_images: int = _m("scalar", "targets imaged at least once", "unique images", "{}")
    total_images: int = _m("scalar", "images taken, repeats included", "total images", "{}")
    decisions: int = _m("scalar", "decisions (actions started)", "decisions", "{}")
    scans: int = _m("scalar", "scans (completed or running at the end)")
    failed_actions: dict = _m("per_reason", "failed actions per reason (tipcue.env.events.FAILURE_REASONS)")
    images_per_satellite: list = _m("list", "images taken by each satellite")
    scan_fraction_per_satellite: list = _m("list", "each satellite's share of time in the scan action")
    scan_fraction_per_orbit: list = _m("list", "[orbit][satellite] share of time in the scan action")
    scan_to_image_delay_s: list = _m("detail", "per imaged target: first image time - first reveal time [s]")
    imager_is_scanner: list = _m("detail", "per imaged target: its first imager is its first scanner")
    imager: list = _m("detail", "per imaged target: the satellite that first imaged it")
    scanner: list = _m("detail", "per imaged target: the satellite that first revealed it (-1: oracle)")

    def __getitem__(self, name: str):
        if name not in _NAMES:
            raise KeyError(name)
        return getattr(self, name)

    def __iter__(self):
        return iter(_NAMES)

    def __len__(self) -> int:
        return len(_NAMES)

    def as_dict(self) -> dict:
        return {name: getattr(self, name) for name in _NAMES}

    @classmethod
    def names(cls, kind: str) -> tuple[str, ...]:
        """The fields of one ``kind`` (see the module docstring), in order."""
        return tuple(f.name for f in dataclasses.fields(cls) if f.metadata["kind"] == kind)

    @classmethod
    def field_type(cls, name: str) -> type:
        return {"float": float, "int": int, "dict": dict, "list": list}[_TYPES[name]]

    @classmethod
    def summary_lines(cls) -> tuple[tuple[str, str, str], ...]:
        """``(name, label, fmt)`` of the fields the rollout's summary prints, in order."""
        return tuple((f.name, f.metadata["label"], f.metadata["fmt"]) for f in dataclasses.fields(cls)
                     if f.metadata["label"] is not None)


_NAMES = tuple(f.name for f in dataclasses.fields(EpisodeMetrics))
_TYPES = {f.name: f.type for f in dataclasses.fields(EpisodeMetrics)}


def episode_metrics(sim) -> EpisodeMetrics:
    """Metrics of the current episode of a :class:`tipcue.env.core.TipCueSimulation` (so far)."""
    tables = sim.log.tables()
    n_sat = sim.n_satellites
    t_end = sim.t_s
    period = float(sim.constellation.period_s[0])
    out = sim.target_outcomes()
    opp, known_any, imaged = out.has_opportunity, out.known_by_any, out.imaged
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
    delay = out.first_image_time_s[imaged_idx] - out.first_reveal_s[imaged_idx]
    imager = out.first_imager[imaged_idx]
    scanner = out.first_scanner[imaged_idx]
    decisions = tables["decisions"]
    failures = tables["failures"]
    return EpisodeMetrics(
        t_s=t_end,
        n_satellites=n_sat,
        target_rate_per_hour=sim.rate_per_hour,
        n_targets=int(sim.targets.n_targets),
        n_targets_with_opportunity=n_opp,
        known_pct=100.0 * n_known / n_opp if n_opp else 0.0,
        imaged_pct=100.0 * n_imaged / n_opp if n_opp else 0.0,
        imaged_per_known_pct=100.0 * n_imaged / n_known if n_known else 0.0,
        scan_fraction=float(per_sat_scan.sum() / (n_sat * t_end)) if t_end > 0 else 0.0,
        total_reward=total_reward,
        reward_per_sat_rate=total_reward / (n_sat * sim.rate_per_hour),
        unique_images=int(imaged.sum()),
        total_images=int(images.size),
        decisions=int(decisions.size),
        scans=int(scans.size),
        failed_actions={r: int((failures["reason"] == r).sum()) for r in FAILURE_REASONS},
        images_per_satellite=np.bincount(images["sat"], minlength=n_sat).tolist() if images.size else [0] * n_sat,
        scan_fraction_per_satellite=(per_sat_scan / t_end).tolist() if t_end > 0 else [0.0] * n_sat,
        scan_fraction_per_orbit=per_orbit.tolist(),
        scan_to_image_delay_s=delay.tolist(),
        imager_is_scanner=(imager == scanner).tolist(),
        imager=imager.tolist(),
        scanner=scanner.tolist(),
    )
