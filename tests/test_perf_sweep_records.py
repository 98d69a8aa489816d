"""benchmarks/perf/sweep_records.py, figure (o): the default grid's cell-seconds from
records, on a tiny grid and three synthetic records (no timing is asserted: the times are
the records' own numbers)."""

import copy
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.perf import report, sweep_records  # noqa: E402
from benchmarks.perf.common import machine  # noqa: E402
from dadbench.results.grids import Grid  # noqa: E402
from dadbench.results.running.sweep import plan  # noqa: E402


@pytest.fixture(scope="module")
def template():
    files = sorted((ROOT / "results" / "runs").glob("pendulum-v0__single-step__rff__seed0*"))
    if not files:
        pytest.skip("no committed pendulum record to build synthetic ones from")
    return json.loads(files[0].read_text())


def _write(folder: Path, template: dict, cell, wall: float, control_s=None) -> None:
    rec = copy.deepcopy(template)
    rec["config"], rec["config_hash"] = dict(cell.config), cell.config_hash
    rec["timings"] = {"wall_seconds": wall, "fit_seconds": wall / 2}
    rec["git_commit"] = "abc123"
    rec.pop("control", None)
    if control_s is not None:
        rec["control"] = {"method": "mpc-cem", "seconds": control_s}
    (folder / f"{cell.config_hash}.json").write_text(json.dumps(rec))


def test_records_figure_counts_sums_and_projects_the_grid(tmp_path, template):
    cells = plan([Grid(tasks=["pendulum"], learners=["single-step", "dad"], bases=["linear"],
                       seeds=[0, 1], trajectories=12),
                  Grid(tasks=["pendulum"], learners=["lagged-error"], bases=["linear"],
                       seeds=[0], trajectories=12)])
    by = {(c.learner, c.seed): c for c in cells}
    runs = tmp_path / "runs"
    runs.mkdir()
    _write(runs, template, by[("single-step", 0)], 2.0)
    _write(runs, template, by[("single-step", 1)], 4.0, control_s=3.0)  # 1 s of sweep work
    _write(runs, template, by[("dad", 0)], 10.0)  # dad seed 1 has no record
    fig = sweep_records.records_figure(runs, cells=cells)
    assert fig["grid_cells"] == 5 and fig["records"] == 3
    ss, dad, le = (fig["per_learner"][f"{n} (linear)"] for n in
                   ("single-step", "dad", "lagged-error"))
    assert (ss["records"], ss["grid_cells"], ss["sum_s"], ss["median_s"]) == (2, 2, 3.0, 1.5)
    assert ss["per_task"]["pendulum-v0"] == {"records": 2, "sum_s": 3.0, "median_s": 1.5}
    assert fig["control_seconds_excluded"] == 3.0
    # dad's missing seed is projected at its median on the task; lagged-error has no record
    assert dad["projected_s"] == 20.0 and dad["unprojected_cells"] == 0
    assert le["records"] == 0 and le["unprojected_cells"] == 1 and le["median_s"] is None
    assert fig["cell_seconds"] == 13.0 and fig["projected_cell_seconds"] == 23.0
    assert fig["unprojected_cells"] == 1 and fig["met"] is False  # a lower bound only
    assert fig["record_commits"] == ["abc123"] and not fig["records_carry_rates"]
    assert list(fig["per_learner"])[0] == "dad (linear)"  # the costliest first
    md = report.markdown({"machine": machine(1), "mode": "tiny", "command": "x",
                          "created": "now", "git_commit": "g", "figures": {"o": fig},
                          "notes": report.explain({"o": fig})})
    assert "| o | default sweep, from the records |" in md and "not a measured sweep" in md
    assert "| dad (linear) | 1 / 2 | 10 | 10.0 | 20 | 0 | 10 (1) |" in md
    assert "| lagged-error (linear) | 0 / 1 | 0 | - | 0 | 1 | - |" in md
    assert "(o) The committed records of 3 of the 5 default cells" in md
    # with a measured sweep (l), that is the headline and (o) says so
    measured = {"wall_s": 600.0, "cells": 5, "met": True, "cells_seconds": 500.0,
                "datasets_seconds": 1.0, "cell_seconds": 900.0, "issue_cell_seconds": 9047.0,
                "speedup_vs_issue": 10.0, "compared_with_committed": 0,
                "metrics_differing": [], "per_learner": {}, "parallel_efficiency": 0.75,
                "tasks": ["pendulum-v0"], "source": "run now"}
    md = report.markdown({"machine": machine(1), "mode": "tiny", "command": "x",
                          "created": "now", "git_commit": "g",
                          "figures": {"l": measured, "o": fig}, "notes": []})
    assert "(l)'s measured 10.0 min is the headline" in md
    # a measured sweep of another grid (an earlier default) is not this grid's time
    other = dict(measured, cells=200)
    md = report.markdown({"machine": machine(1), "mode": "tiny", "command": "x",
                          "created": "now", "git_commit": "g",
                          "figures": {"l": other, "o": fig},
                          "notes": report.explain({"l": other, "o": fig})})
    assert "is the headline" not in md
    assert "ran an earlier 200-cell grid" in md and "not these 5 cells" in md
