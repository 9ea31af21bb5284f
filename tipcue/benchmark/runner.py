"""Run benchmark cells in parallel processes into a resumable results table.

``run_grid(grid, out_dir, jobs)`` plays every cell of the grid that ``out_dir/results.csv`` does not
hold yet, over ``jobs`` worker processes (``jobs=1``: in this process), with a tqdm progress bar, and
appends one row per finished cell (flushed and fsynced, so an interrupted run loses at most the
cells in flight). Rerunning skips finished cells. A cell's episode metrics depend only on the cell
(the episode and the policy are seeded with its seed), so a rerun reproduces them exactly; the
timing columns (wall-clock, decision latency) are measurements and do not.

Layout of ``out_dir``::

    results.csv             one row per cell: the cell, its metrics, its timings
    details/<stem>.json     per cell: scan-to-image delays, imager and scanner of each imaged target
"""

from __future__ import annotations

import csv
import dataclasses
import gzip
import hashlib
import json
import math
import multiprocessing
import os
import shutil
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

import numpy as np

from ..env import TipCueParallelEnv
from ..env.events import FAILURE_REASONS
from ..env.loop import play_episode
from ..env.metrics import EpisodeMetrics
from ..policies import config_for, make_policy
from .grid import Cell, Grid

RESULTS_FILE = "results.csv"
#: A results table committed compressed (docs/data/bench-full/): read when results.csv is absent.
RESULTS_ARCHIVE = RESULTS_FILE + ".gz"
DETAILS_DIR = "details"
SCHEMA_VERSION = 1

KEY_COLUMNS = ("cell_id", "policy", "constellation", "n_satellites", "rate", "comm", "seed", "episode_orbits")
#: One count column per failure reason.
FAILURE_COLUMNS = tuple(f"failed_{r}" for r in FAILURE_REASONS)
#: Columns computed here from the imaged targets' details (scanner, imager, delay).
DERIVED_COLUMNS = ("n_imaged_with_scanner", "share_imager_is_scanner", "share_followers_1_3", "delay_median_s")
#: Episode metrics: a function of the cell alone (identical when the cell is rerun): the knowledge
#: model, then :class:`tipcue.env.metrics.EpisodeMetrics`' scalars, a count per failure reason,
#: the derived columns and its per-satellite lists.
METRIC_COLUMNS = (
    ("knowledge",) + EpisodeMetrics.names("scalar") + FAILURE_COLUMNS + DERIVED_COLUMNS + EpisodeMetrics.names("list")
)
#: Measurements of this run (not reproducible).
TIMING_COLUMNS = (
    "wall_s", "construct_wall_s", "reset_wall_s", "policy_calls", "policy_wall_s",
    "decision_latency_us", "policy_call_latency_us", "sim_s_per_wall_s", "env_reused",
)
COLUMNS = KEY_COLUMNS + METRIC_COLUMNS + TIMING_COLUMNS + ("schema",)
LIST_COLUMNS = EpisodeMetrics.names("list")
INT_COLUMNS = (
    ("n_satellites", "seed") + tuple(n for n in EpisodeMetrics.names("scalar") if EpisodeMetrics.field_type(n) is int)
    + FAILURE_COLUMNS + ("n_imaged_with_scanner", "policy_calls", "schema")
)
STR_COLUMNS = ("cell_id", "policy", "constellation", "comm", "knowledge")
BOOL_COLUMNS = ("env_reused",)


# ----------------------------------------------------------------------------- one cell
class TimedPolicy:
    """Wraps a policy: checks its answer's shape and times every call (the decision latency)."""

    def __init__(self, policy, n_actions: int):
        self.policy = policy
        self.n_actions = n_actions
        self.calls = 0
        self.decisions = 0
        self.wall_s = 0.0

    def __call__(self, obs, info):
        t0 = time.perf_counter()
        acts = np.asarray(self.policy(obs, info))
        self.wall_s += time.perf_counter() - t0
        m = obs.shape[0]
        if acts.shape != (m,) or acts.dtype.kind not in "iu":
            raise ValueError(f"policy returned {acts.dtype} array of shape {acts.shape}; expected ints of shape ({m},)")
        self.calls += 1
        self.decisions += m
        return acts


def follower_offsets(imager, scanner, n_satellites: int) -> np.ndarray:
    """Follower offset of each imaged target, ``(imager - scanner) mod S`` (satellite k + 1 trails
    satellite k, so offset 1 is the next satellite over the same ground track); -1 where no satellite
    scanned the target (oracle knowledge)."""
    imager = np.asarray(imager, dtype=np.int64)
    scanner = np.asarray(scanner, dtype=np.int64)
    out = np.full(imager.shape, -1, dtype=np.int64)
    ok = (scanner >= 0) & (imager >= 0)
    out[ok] = (imager[ok] - scanner[ok]) % n_satellites
    return out


def _row_from_metrics(cell: Cell, m: dict, knowledge: str) -> tuple[dict, dict]:
    delays = np.asarray(m["scan_to_image_delay_s"], dtype=float)
    offs = follower_offsets(m["imager"], m["scanner"], cell.n_satellites)
    with_scanner = offs >= 0
    n_ws = int(with_scanner.sum())
    share_self = float(np.mean(offs[with_scanner] == 0)) if n_ws else math.nan
    share_13 = float(np.mean((offs[with_scanner] >= 1) & (offs[with_scanner] <= 3))) if n_ws else math.nan
    row = {
        "cell_id": cell.cell_id, "policy": cell.policy, "constellation": cell.constellation,
        "n_satellites": cell.n_satellites, "rate": cell.rate, "comm": cell.comm, "seed": cell.seed,
        "episode_orbits": cell.episode_orbits, "knowledge": knowledge,
    }
    for name in EpisodeMetrics.names("scalar"):
        row[name] = EpisodeMetrics.field_type(name)(m[name])
    for reason, column in zip(FAILURE_REASONS, FAILURE_COLUMNS):
        row[column] = int(m["failed_actions"][reason])
    row.update({
        "n_imaged_with_scanner": n_ws, "share_imager_is_scanner": share_self, "share_followers_1_3": share_13,
        "delay_median_s": float(np.median(delays)) if delays.size else math.nan,
        "images_per_satellite": [int(x) for x in m["images_per_satellite"]],
        "scan_fraction_per_satellite": [float(x) for x in m["scan_fraction_per_satellite"]],
        "scan_fraction_per_orbit": [[float(x) for x in o] for o in m["scan_fraction_per_orbit"]],
    })
    details = {
        "cell_id": cell.cell_id,
        "scan_to_image_delay_s": delays.tolist(),
        "imager": [int(x) for x in m["imager"]],
        "scanner": [int(x) for x in m["scanner"]],
    }
    return row, details


class EnvReuse:
    """The last env built, handed to the next cell of the same config instead of a new one (one
    env at a time: keeping every geometry's env would hold every MuJoCo model). ``reset(seed=...)``
    restarts an episode bit for bit, so reuse does not change results. Each group of cells (one
    process) owns one; there is no module-level cache."""

    def __init__(self) -> None:
        self.config = None
        self.env = None

    def env_for(self, config) -> tuple[TipCueParallelEnv, float, bool]:
        """``(env, construction wall s, reused)`` for ``config``."""
        if self.env is not None and self.config == config:
            return self.env, 0.0, True
        env, dt = _new_env(config)
        self.config, self.env = config, env
        return env, dt, False


def _new_env(config) -> tuple[TipCueParallelEnv, float]:
    t0 = time.perf_counter()
    env = TipCueParallelEnv(config)
    return env, time.perf_counter() - t0


def run_cell(cell: Cell, reuse: EnvReuse | None = None) -> tuple[dict, dict]:
    """Play one cell; returns ``(row, details)`` (see the module docstring). With ``reuse``, the env
    of the previous cell is played again when its config matches."""
    base = cell.env_config()
    policy = make_policy(cell.policy, base.n_obs_targets, seed=cell.seed)
    config = config_for(cell.policy, base, policy)
    if reuse is not None:
        env, construct_s, reused = reuse.env_for(config)
    else:
        (env, construct_s), reused = _new_env(config), False
    timed = TimedPolicy(policy, config.n_obs_targets + 1)
    played = play_episode(env, timed, cell.seed)
    wall, t_reset = played.wall_s, played.reset_wall_s
    metrics = env.metrics()
    row, details = _row_from_metrics(cell, metrics, config.knowledge)
    row.update(
        wall_s=wall, construct_wall_s=construct_s, reset_wall_s=t_reset, policy_calls=timed.calls,
        policy_wall_s=timed.wall_s,
        decision_latency_us=1e6 * timed.wall_s / timed.decisions if timed.decisions else math.nan,
        policy_call_latency_us=1e6 * timed.wall_s / timed.calls if timed.calls else math.nan,
        sim_s_per_wall_s=float(metrics["t_s"]) / wall if wall > 0 else math.nan,
        env_reused=reused, schema=SCHEMA_VERSION,
    )
    return row, details


def _run_group(cells: list[Cell], reuse_env: bool = True) -> list[tuple[dict, dict]]:
    reuse = EnvReuse() if reuse_env else None
    return [run_cell(c, reuse) for c in cells]


_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


def _limit_threads() -> dict:
    """One episode per process: keep numpy/numba/torch from starting threads that fight over the cores.
    Set (where unset) in the parent so that spawned workers inherit it; returns what to restore."""
    saved = {v: os.environ.get(v) for v in _THREAD_VARS}
    for var in _THREAD_VARS:
        os.environ.setdefault(var, "1")
    return saved


def _restore_env(saved: dict) -> None:
    for var, value in saved.items():
        if value is None:
            os.environ.pop(var, None)
        else:
            os.environ[var] = value


# ----------------------------------------------------------------------------- the table
def _encode(value) -> str:
    if isinstance(value, (list, tuple)):
        return json.dumps(value)
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return repr(value)  # round-trips exactly
    return str(value)


def _decode(column: str, text: str):
    if column in LIST_COLUMNS:
        return json.loads(text)
    if column in STR_COLUMNS:
        return text
    if column in BOOL_COLUMNS:
        return text == "1"
    if column in INT_COLUMNS:
        return int(text)
    return float(text)


class ResultsTable:
    """``results.csv`` under ``out_dir``: read the finished cells, append new ones safely.

    Where only ``results.csv.gz`` lies there (a table committed compressed), it is read instead, and
    running more cells into ``out_dir`` first unpacks it to ``results.csv``."""

    def __init__(self, out_dir):
        self.out_dir = Path(out_dir)
        self.path = self.out_dir / RESULTS_FILE
        self.archive = self.out_dir / RESULTS_ARCHIVE
        self.details_dir = self.out_dir / DETAILS_DIR

    def _open(self):
        if self.path.exists():
            return self.path.open(newline="")
        return gzip.open(self.archive, "rt", newline="")

    def exists(self) -> bool:
        return self.path.exists() or self.archive.exists()

    def rows(self) -> list[dict]:
        """Every complete, well-formed row (a truncated last line of an interrupted run is skipped)."""
        if not self.exists():
            return []
        out = []
        with self._open() as fh:
            reader = csv.reader(fh)
            header = next(reader, None)
            if header is None:
                return []
            if tuple(header) != COLUMNS:
                raise ValueError(f"{self.path} has other columns than this version of tipcue writes; "
                                 f"use another --out directory (or move the file away)")
            for fields in reader:
                if len(fields) != len(COLUMNS):
                    continue
                try:
                    out.append({c: _decode(c, v) for c, v in zip(COLUMNS, fields)})
                except ValueError:
                    continue
        return out

    def finished(self) -> set[str]:
        return {r["cell_id"] for r in self.rows()}

    def details(self, cell_id_or_cell) -> dict | None:
        cell_id = cell_id_or_cell.cell_id if isinstance(cell_id_or_cell, Cell) else cell_id_or_cell
        stem = _stem(cell_id)
        path = self.details_dir / f"{stem}.json"
        if not path.exists():
            return None
        return json.loads(path.read_text())

    def _prepare(self) -> None:
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.details_dir.mkdir(exist_ok=True)
        if not self.path.exists() and self.archive.exists():
            with gzip.open(self.archive, "rb") as src, self.path.open("wb") as dst:
                shutil.copyfileobj(src, dst)
        if not self.path.exists() or self.path.stat().st_size == 0:
            with self.path.open("w", newline="") as fh:
                csv.writer(fh).writerow(COLUMNS)
            return
        self.rows()  # raises on a foreign header
        # Drop a partial last line (an interrupted write) so that appends start on a fresh line.
        data = self.path.read_bytes()
        if not data.endswith(b"\n"):
            cut = data.rfind(b"\n") + 1
            with self.path.open("r+b") as fh:
                fh.truncate(cut)

    def append(self, row: dict, details: dict) -> None:
        tmp = self.details_dir / f"{_stem(row['cell_id'])}.json.tmp"
        tmp.write_text(json.dumps(details))
        os.replace(tmp, tmp.with_suffix(""))
        with self.path.open("a", newline="") as fh:
            csv.writer(fh).writerow([_encode(row[c]) for c in COLUMNS])
            fh.flush()
            os.fsync(fh.fileno())


def _stem(cell_id: str) -> str:
    return hashlib.sha1(cell_id.encode()).hexdigest()[:16]  # as Cell.file_stem


# ----------------------------------------------------------------------------- the runner
@dataclasses.dataclass
class RunSummary:
    total: int
    skipped: int
    ran: int
    wall_s: float
    out_dir: Path

    def __str__(self) -> str:
        return (f"{self.ran} cells run, {self.skipped} already finished (of {self.total}) in {self.wall_s:.1f} s "
                f"-> {self.out_dir / RESULTS_FILE}")


def _groups(cells: list[Cell], group_size: int) -> list[list[Cell]]:
    """Cells sharing an env config and seed go to one worker in a row (the env is built once); the
    costliest groups first, so the pool's tail is short."""
    by_key: dict = {}
    for c in cells:
        by_key.setdefault((c.env_config(), c.seed), []).append(c)
    groups = []
    for members in by_key.values():
        for i in range(0, len(members), group_size):
            groups.append(members[i:i + group_size])
    groups.sort(key=lambda g: -sum(c.cost for c in g))
    return groups


def run_grid(grid: Grid | list[Cell], out_dir, jobs: int | None = None, progress: bool = True,
             reuse_env: bool = True, group_size: int = 4) -> RunSummary:
    """Run the cells of ``grid`` (a :class:`Grid` or a list of cells) not yet in ``out_dir``."""
    t0 = time.perf_counter()
    cells = grid.cells() if isinstance(grid, Grid) else list(grid)
    table = ResultsTable(out_dir)
    table._prepare()
    done = table.finished()
    todo = [c for c in cells if c.cell_id not in done]
    jobs = max(1, int(jobs if jobs is not None else (os.cpu_count() or 1)))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(cells), initial=len(cells) - len(todo), unit="cell", desc="bench", dynamic_ncols=True)

    def record(results):
        for row, details in results:
            table.append(row, details)
            if bar is not None:
                bar.set_postfix_str(f"{row['policy']} {row['constellation']}-{row['n_satellites']} "
                                    f"{row['rate']:g}/h {row['comm']}", refresh=False)
                bar.update(1)

    groups = _groups(todo, group_size)
    try:
        if jobs == 1 or len(groups) <= 1:
            for g in groups:
                record(_run_group(g, reuse_env))
        else:
            saved = _limit_threads()
            ctx = multiprocessing.get_context("spawn")
            pool = ProcessPoolExecutor(max_workers=min(jobs, len(groups)), mp_context=ctx)
            try:
                pending = {pool.submit(_run_group, g, reuse_env) for g in groups}
                while pending:
                    finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for f in finished:
                        record(f.result())
            finally:  # on an error or Ctrl-C: finished cells are saved; drop the queued ones
                pool.shutdown(wait=True, cancel_futures=True)
                _restore_env(saved)
    finally:
        if bar is not None:
            bar.close()
    return RunSummary(len(cells), len(cells) - len(todo), len(todo), time.perf_counter() - t0, table.out_dir)
