"""The policy benchmark: a grid of episodes (policy x constellation x S x rate x comm x seed), run in
parallel into a resumable results table, and the paper's tables, figures and claims from it.

```python
from tipcue.benchmark import quick_grid, run_grid, build_report
summary = run_grid(quick_grid(), "bench-out", jobs=2)      # resumable: rerun skips finished cells
report = build_report("bench-out", figures_dir="docs/figures")
print(report.claims_text)
```

``tipcue bench`` (tipcue/cli.py) is the command line of the same.
"""

from .grid import BASELINES, PAPER_RATES, PAPER_SATS, Cell, Grid, focus_ring6, paper_grid, quick_grid
from .runner import COLUMNS, METRIC_COLUMNS, TIMING_COLUMNS, ResultsTable, follower_offsets, run_cell, run_grid

__all__ = [
    "BASELINES", "COLUMNS", "Cell", "Grid", "METRIC_COLUMNS", "PAPER_RATES", "PAPER_SATS", "ResultsTable",
    "TIMING_COLUMNS", "build_report", "check_claims", "focus_ring6", "follower_offsets", "paper_grid", "quick_grid",
    "run_cell", "run_grid",
]


def __getattr__(name):  # the report needs matplotlib: import it only when asked for
    if name in ("build_report", "check_claims"):
        from . import report

        return getattr(report, name)
    raise AttributeError(name)
