"""The benchmark: grid definition, the resumable runner (finished cells are skipped, a cell reruns to
the same result, serial and parallel agree), follower offsets, the claims checks and the report."""

import csv
import math

import numpy as np
import pytest

from tipcue.benchmark import Cell, Grid, METRIC_COLUMNS, ResultsTable, follower_offsets, quick_grid, run_cell, run_grid
from tipcue.benchmark.runner import EnvReuse
from tipcue.benchmark import runner as runner_mod
from tipcue.benchmark.report import build_report, check_claims, relative_reward_table, write_markdown

TINY = dict(constellations=("ring",), rates=(1500.0,), comms=("free",), seeds=(0,), episode_orbits=0.06)


def _same(a, b):
    for c in METRIC_COLUMNS:
        x, y = a[c], b[c]
        if isinstance(x, float) and math.isnan(x):
            assert isinstance(y, float) and math.isnan(y), c
        else:
            assert x == y, c


# ----------------------------------------------------------------------------- grid
def test_grid_is_the_cross_product_with_unique_cell_ids():
    g = Grid(policies=("random", "greedy"), constellations=("ring", "string"), sats=(1, 6), rates=(100, 1000),
             comms=("free", "none"), seeds=(0, 1), episode_orbits=2)
    cells = g.cells()
    assert len(cells) == 2 * 2 * 2 * 2 * 2 * 2
    assert len({c.cell_id for c in cells}) == len(cells)
    assert len({c.file_stem for c in cells}) == len(cells)
    q = quick_grid()
    assert len(q) == 4 * 2 * 4 * 2 * 2 + 1  # + the 15-orbit Ring-6 @ 1000/h cell of the greedy policy
    assert {c.episode_orbits for c in q.cells()} == {3.0, 15.0}
    assert Cell("oracle", "ring", 6, 1000, "free", 0, 1.0).env_config().knowledge == "oracle"
    assert Cell("greedy", "ring", 6, 1000, "none", 0, 1.0).env_config().knowledge == "scan"


@pytest.mark.parametrize("bad, match", [
    (dict(policies=("gredy",)), "unknown policy"),
    (dict(sats=(0,)), "sats"),
    (dict(comms=("radio",)), "comms"),
    (dict(rates=(-5.0,)), "rates"),
    (dict(sats=(37,)), "wraps past 360"),
    (dict(seeds=()), "must not be empty"),
    (dict(episode_orbits=0.0), "episode_orbits"),
])
def test_grid_validation(bad, match):
    with pytest.raises(ValueError, match=match):
        Grid(**bad)


def test_follower_offsets_wrap_around_the_ring():
    # Satellite k + 1 trails satellite k: the follower of 5 is 0 in a ring of 6.
    assert follower_offsets([0, 3, 2, 1, 4], [5, 3, 0, -1, 1], 6).tolist() == [1, 0, 2, -1, 3]


# ----------------------------------------------------------------------------- runner
def test_resume_skips_finished_cells(tmp_path, monkeypatch):
    grid = Grid(policies=("random", "greedy"), sats=(1, 2), **TINY)
    first = run_grid(grid, tmp_path, jobs=1, progress=False)
    assert (first.ran, first.skipped, first.total) == (4, 0, 4)
    rows = ResultsTable(tmp_path).rows()
    assert sorted(r["cell_id"] for r in rows) == sorted(c.cell_id for c in grid.cells())
    assert all(ResultsTable(tmp_path).details(r["cell_id"]) is not None for r in rows)

    played = []
    real = runner_mod.run_cell
    monkeypatch.setattr(runner_mod, "run_cell", lambda cell, reuse=None: played.append(cell) or real(cell, reuse))
    again = run_grid(grid, tmp_path, jobs=1, progress=False)
    assert (again.ran, again.skipped) == (0, 4) and played == []

    # Drop one finished row and leave a half-written line (an interrupted run): only that cell reruns.
    path = tmp_path / "results.csv"
    lines = path.read_text().splitlines(keepends=True)
    dropped = next(csv.reader([lines[2]]))[0]
    path.write_text("".join(lines[:2] + lines[3:]) + lines[2][:40])
    assert len(ResultsTable(tmp_path).rows()) == 3
    third = run_grid(grid, tmp_path, jobs=1, progress=False)
    assert (third.ran, third.skipped) == (1, 3)
    assert [c.cell_id for c in played] == [dropped]
    rows = ResultsTable(tmp_path).rows()
    assert len(rows) == 4 and len({r["cell_id"] for r in rows}) == 4
    # A bigger grid over the same directory runs only the new cells.
    bigger = Grid(policies=("random", "greedy"), sats=(1, 2, 3), **TINY)
    played.clear()
    fourth = run_grid(bigger, tmp_path, jobs=1, progress=False)
    assert fourth.ran == 2 and {c.n_satellites for c in played} == {3}


def test_a_compressed_table_is_read_and_resumed_from(tmp_path, monkeypatch):
    """A results.csv.gz committed alone (docs/data/bench-full/) reads as the table it packs, and a run
    into its directory unpacks it, skips its cells and appends only the new ones."""
    import gzip

    grid = Grid(policies=("random", "greedy"), sats=(1,), **TINY)
    run_grid(grid, tmp_path, jobs=1, progress=False)
    path = tmp_path / "results.csv"
    plain = path.read_bytes()
    rows = ResultsTable(tmp_path).rows()
    (tmp_path / "results.csv.gz").write_bytes(gzip.compress(plain))
    path.unlink()
    packed = ResultsTable(tmp_path).rows()
    assert [r["cell_id"] for r in packed] == [r["cell_id"] for r in rows] and len(rows) == 2
    for a, b in zip(packed, rows):
        _same(a, b)
    assert ResultsTable(tmp_path).finished() == {c.cell_id for c in grid.cells()}

    played = []
    real = runner_mod.run_cell
    monkeypatch.setattr(runner_mod, "run_cell", lambda cell, reuse=None: played.append(cell) or real(cell, reuse))
    bigger = Grid(policies=("random", "greedy"), sats=(1, 2), **TINY)
    summary = run_grid(bigger, tmp_path, jobs=1, progress=False)
    assert (summary.ran, summary.skipped) == (2, 2) and {c.n_satellites for c in played} == {2}
    assert path.read_bytes().startswith(plain)  # the packed rows first, unchanged, then the new ones
    assert len(ResultsTable(tmp_path).rows()) == 4


def test_a_cell_reruns_to_the_same_result(tmp_path):
    cell = Cell("random", "string", 3, 2000.0, "free", 4, 0.1)
    other = Cell("greedy", "string", 3, 2000.0, "free", 4, 0.1)
    fresh, det_fresh = run_cell(cell)
    reuse = EnvReuse()
    run_cell(other, reuse)  # leaves a used env of the same config in the reuse holder
    reused, det_reused = run_cell(cell, reuse)
    assert reused["env_reused"] and not fresh["env_reused"]
    _same(fresh, reused)
    assert det_fresh == det_reused
    assert fresh["decisions"] > 0 and fresh["n_targets"] > 0
    # ... and through the table (floats round-trip exactly through the CSV).
    run_grid([cell], tmp_path, jobs=1, progress=False)
    (row,) = ResultsTable(tmp_path).rows()
    _same(row, fresh)
    assert ResultsTable(tmp_path).details(cell) == det_fresh


@pytest.mark.slow  # starts 2 worker processes
def test_parallel_runner_matches_serial(tmp_path):
    cells = [Cell(p, "ring", s, 1500.0, "free", 1, 0.06) for p in ("random", "oracle") for s in (1, 2)]
    run_grid(cells, tmp_path / "serial", jobs=1, progress=False)
    summary = run_grid(cells, tmp_path / "parallel", jobs=2, progress=False)
    assert summary.ran == 4
    serial = {r["cell_id"]: r for r in ResultsTable(tmp_path / "serial").rows()}
    parallel = {r["cell_id"]: r for r in ResultsTable(tmp_path / "parallel").rows()}
    assert serial.keys() == parallel.keys()
    for k in serial:
        _same(serial[k], parallel[k])


def test_runner_refuses_a_foreign_table(tmp_path):
    (tmp_path / "results.csv").write_text("a,b,c\n1,2,3\n")
    with pytest.raises(ValueError, match="other columns"):
        run_grid(Grid(policies=("random",), sats=(1,), **TINY), tmp_path, jobs=1, progress=False)


# ----------------------------------------------------------------------------- claims and report
def _row(policy, const, s, rate, comm, reward, ik=80.0, ipct=50.0, uniq=10, total=10, seed=0):
    return dict(policy=policy, constellation=const, n_satellites=s, rate=rate, comm=comm, seed=seed,
                episode_orbits=3.0, total_reward=reward, imaged_per_known_pct=ik, imaged_pct=ipct,
                unique_images=uniq, total_images=total)


def test_claims_checks_hold_and_fail_as_they_should():
    good = [_row("a", "ring", 1, 1000.0, "free", 10.0), _row("a", "ring", 1, 1000.0, "none", 10.0),
            _row("a", "ring", 6, 1000.0, "free", 70.0, ik=80.0, ipct=60, uniq=30),
            _row("a", "ring", 6, 1000.0, "none", 50.0, ik=70.0, ipct=40, uniq=20)]
    claims = {c.key: c for c in check_claims(good)}
    assert claims["ik75"].holds and claims["superlinear"].holds and claims["nocomm"].holds and claims["unique"].holds
    bad = [_row("b", "ring", 1, 1000.0, "free", 10.0), _row("b", "ring", 6, 1000.0, "free", 50.0, ik=70.0),
           _row("b", "ring", 6, 1000.0, "none", 55.0, uniq=12)]
    claims = {c.key: c for c in check_claims(bad)}
    assert claims["ik75"].holds is False and "70.0 %" in claims["ik75"].detail
    assert claims["superlinear"].holds is False  # 50 < 6 x 10
    assert claims["nocomm"].holds is False and claims["unique"].holds is False
    assert {c.holds for c in check_claims([_row("c", "ring", 2, 100.0, "free", 1.0)])} == {None}


def test_relative_reward_table_matches_cells():
    rows = [_row("ref", "ring", 6, 100.0, "free", 10.0), _row("x", "ring", 6, 100.0, "free", 5.0),
            _row("ref", "string", 6, 100.0, "free", 20.0), _row("x", "string", 6, 100.0, "free", 30.0),
            _row("x", "string", 3, 100.0, "free", 30.0)]  # no reference cell: left out
    t = relative_reward_table(rows, "ref")
    assert t["ref"]["all"][:2] == (100.0, 0.0)
    assert t["x"]["ring"][0] == pytest.approx(50.0) and t["x"]["string"][0] == pytest.approx(150.0)
    assert t["x"]["all"] == (pytest.approx(100.0), pytest.approx(50.0), 2)


@pytest.mark.slow  # 16 cells of 0.25 orbits and 10 figures
def test_report_writes_tables_figures_and_claims(tmp_path):
    pytest.importorskip("matplotlib")
    grid = Grid(policies=("random", "greedy"), sats=(1, 6), comms=("free", "none"), constellations=("ring", "string"),
                rates=(1000.0,), seeds=(0,), episode_orbits=0.25)
    run_grid(grid, tmp_path, jobs=1, progress=False)
    report = build_report(tmp_path, figures_dir=tmp_path / "figs")
    import imageio.v3 as iio

    pictures = {}
    for name in ("fig3a", "fig3b", "fig4a", "fig4b", "fig5a", "fig5b", "fig6", "fig7", "fig8", "fig9"):
        img = iio.imread(report.figures[name])[..., :3].astype(float)
        # Drawn, not blank: many colours besides the white background, and each figure its own.
        assert img.shape[0] > 200 and img.shape[1] > 200, name
        assert (img.min(axis=2) < 200).mean() > 0.01 and len(np.unique(img.reshape(-1, 3), axis=0)) > 20, name
        pictures[name] = img
    assert not np.array_equal(pictures["fig4a"], pictures["fig4b"])
    assert "| **greedy** | 100.0 ± 0.0" in report.tables["table2"]
    # Table 2's random row against a plain loop over the results: 100 R_random / R_greedy per matched cell.
    rows = list(csv.DictReader(open(tmp_path / "results.csv")))
    ref = {(r["constellation"], r["n_satellites"], r["rate"]): float(r["total_reward"])
           for r in rows if r["policy"] == "greedy" and r["comm"] == "free"}
    shares = [100.0 * float(r["total_reward"]) / ref[(r["constellation"], r["n_satellites"], r["rate"])]
              for r in rows if r["policy"] == "random" and r["comm"] == "free"]
    mean, std = np.mean(shares), np.std(shares)  # the population spread, as _mean_std
    assert "| random | " in report.tables["table2"]
    assert f"{mean:.1f} ± {std:.1f} (n={len(shares)})" in report.tables["table2"]
    assert (tmp_path / "table2.md").exists() and (tmp_path / "summary.csv").exists()
    # Table 2 again relative to a second reference (the "relative to ring6 and to greedy"):
    # greedy's row against random's, by the same plain loop.
    again = build_report(tmp_path, figures_dir=tmp_path / "figs", also_references=("random", "greedy"))
    assert again.also_references == ("random",)
    inverse = [100.0 * ref[(r["constellation"], r["n_satellites"], r["rate"])] / float(r["total_reward"])
               for r in rows if r["policy"] == "random" and r["comm"] == "free" and float(r["total_reward"]) > 0]
    greedy_row = next(line for line in again.tables["table2_random"].splitlines() if line.startswith("| greedy |"))
    assert greedy_row.endswith(f"| {np.mean(inverse):.1f} ± {np.std(inverse):.1f} (n={len(inverse)}) |")  # "All"
    assert "| **random** | 100.0 ± 0.0" in again.tables["table2_random"] and (tmp_path / "table2b_random.csv").exists()
    assert "### Relative to `random` [%]" in write_markdown(again, tmp_path / "again.md", "x").read_text()
    with pytest.raises(ValueError, match=r"references \['ring6'\] have no 0.25-orbit rows.*'greedy', 'random'"):
        build_report(tmp_path, figures_dir=tmp_path / "figs", also_references=("ring6",))
    assert {c.key for c in report.claims} == {"ik75", "superlinear", "nocomm", "unique"}
    md = write_markdown(report, tmp_path / "docs" / "results.md", "tipcue bench --quick", 12.0, grid.describe())
    text = md.read_text()
    assert "tipcue bench --quick" in text and "](../figs/fig9_greedy.png)" in text
    # Notes between the markers survive a regeneration.
    md.write_text(text.replace("(notes written here are kept when the page is regenerated)", "MY NOTES"))
    text = write_markdown(report, md, "tipcue bench --quick", 12.0).read_text()
    assert "MY NOTES" in text and np.char.count(text, "MY NOTES") == 1


def test_policy_vs_heuristics_takes_the_better_heuristic_per_cell_on_common_seeds(tmp_path):
    """bench/policy_vs_heuristics.py against sums written out here: per cell the better heuristic's
    mean over the seeds every policy played, the summed share, the cells at or above it."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "policy_vs_heuristics", Path(__file__).resolve().parents[1] / "bench" / "policy_vs_heuristics.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    rows = []
    def add(policy, constellation, s, seed, reward):
        rows.append(dict(policy=policy, constellation=constellation, n_satellites=str(s), rate="500.0", comm="free",
                         seed=str(seed), total_reward=str(reward)))
    # ring-6: greedy better (means 100, 90); the policy 110 -> 110 %; seed 2 only the policy played: not counted
    for seed, (p, g, w) in enumerate([(100, 90, 80), (120, 110, 100)]):
        add("pol", "ring", 6, seed, p), add("greedy", "ring", 6, seed, g), add("swf", "ring", 6, seed, w)
    add("pol", "ring", 6, 2, 10_000)
    # string-3: swf better (40 against 30); the policy 36 -> 90 %
    add("pol", "string", 3, 0, 36), add("greedy", "string", 3, 0, 30), add("swf", "string", 3, 0, 40)
    path = tmp_path / "results.csv"
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    out = tmp_path / "cells.json"
    assert mod.main([str(path), "--policy", "pol", "--heuristics", "greedy", "swf", "--out", str(out)]) == 0
    import json

    got = json.loads(out.read_text())
    by = {(c["constellation"], c["n_satellites"]): c for c in got["cells"]}
    assert by["ring", 6]["seeds"] == [0, 1] and by["ring", 6]["best_heuristic"] == "greedy"
    assert math.isclose(by["ring", 6]["share_pct"], 100 * 110 / 100)
    assert by["string", 3]["best_heuristic"] == "swf" and math.isclose(by["string", 3]["share_pct"], 90.0)
    assert got["summary"]["cells"] == 2 and got["summary"]["cells_at_or_above"] == 1
    assert math.isclose(got["summary"]["summed_share_pct"], 100 * (110 + 36) / (100 + 40))
    assert got["summary"]["lowest_cell"]["constellation"] == "string"
    with pytest.raises(SystemExit):
        mod.main([str(path), "--policy", "nobody"])
