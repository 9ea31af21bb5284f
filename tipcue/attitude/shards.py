"""Physics in shards: a constellation's satellites stepped as several independent MuJoCo models.

The satellites never touch each other, so their physics need not share one ``MjModel``. Past a few
hundred satellites one model costs more than it must (compiling a 1,000-satellite model takes 8 s,
and at 10,000 MuJoCo cannot allocate it) and keeps the physics on one core. A :class:`ShardPlan`
splits the S satellites into contiguous shards of at most ``shard_satellites`` each; shards of one
size share one compiled ``MjModel`` (``mj_step`` only reads the model), each has its own ``MjData``,
and thread groups of shards step on numba's threads at once.

Every satellite's arithmetic is the same in any layout (MuJoCo's dynamics of independent kinematic
trees do not mix them), so a sharded episode is bit for bit the episode of one model; the tests
hold a 400-satellite episode to that.

Measured on the 2-core development machine (docs/performance.md, "Planet scale"): ``mj_step`` costs
3.6-3.8 us per satellite and RK4 step from 50 to 2,000 satellites per model, so the shard size only
sets the compile time and the count of models; a 1,000-satellite env (4 shards of 250) is built in
0.7-1.1 s, one model of 1,000 took 8.3 s.
"""

from __future__ import annotations

import dataclasses
import math

import numba

#: Satellites per MuJoCo model unless ``AttitudeConfig.shard_satellites`` says otherwise.
DEFAULT_SHARD_SATELLITES = 250
#: From this many satellites on, ``physics_threads=None`` steps the physics on every numba thread;
#: below, on one (the threads' hand-over each control step costs more than it saves there).
PARALLEL_MIN_SATELLITES = 200
#: The most physics threads a configuration may ask for.
MAX_PHYSICS_THREADS = 64


@dataclasses.dataclass(frozen=True)
class ShardPlan:
    """How S satellites are split: ``first[j]`` is shard ``j``'s first satellite (``first[-1]`` is S)
    and thread group ``g`` steps shards ``groups[g] .. groups[g + 1] - 1``."""

    n_satellites: int
    first: tuple[int, ...]
    groups: tuple[int, ...]

    @property
    def n_shards(self) -> int:
        return len(self.first) - 1

    @property
    def threads(self) -> int:
        return len(self.groups) - 1

    @property
    def sizes(self) -> tuple[int, ...]:
        return tuple(b - a for a, b in zip(self.first[:-1], self.first[1:]))


def available_threads() -> int:
    """Threads numba may run (``NUMBA_NUM_THREADS``: by default the machine's cores)."""
    return int(numba.config.NUMBA_NUM_THREADS)


def plan_shards(n_satellites: int, shard_satellites: int | None = None, physics_threads: int | None = None) -> ShardPlan:
    """The :class:`ShardPlan` of ``n_satellites``: shards of at most ``shard_satellites`` (None:
    :data:`DEFAULT_SHARD_SATELLITES`), as equal as can be, and ``physics_threads`` thread groups
    (None: :func:`available_threads` from :data:`PARALLEL_MIN_SATELLITES` satellites on, else 1).
    With several threads there are at least as many shards, a multiple of the threads where the
    satellites allow, so that each thread steps as many satellites."""
    n = int(n_satellites)
    size = DEFAULT_SHARD_SATELLITES if shard_satellites is None else int(shard_satellites)
    if physics_threads is None:
        threads = available_threads() if n >= PARALLEL_MIN_SATELLITES else 1
    else:
        threads = int(physics_threads)
    threads = max(1, min(threads, n))
    n_shards = math.ceil(n / size)
    if threads > 1:
        n_shards = min(n, threads * math.ceil(n_shards / threads))
    base, extra = divmod(n, n_shards)
    first = [0]
    for j in range(n_shards):
        first.append(first[-1] + base + (1 if j < extra else 0))
    groups = [round(g * n_shards / threads) for g in range(threads + 1)]
    return ShardPlan(n, tuple(first), tuple(groups))
