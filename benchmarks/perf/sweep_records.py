"""(o) The default sweep's cell-seconds from the committed records: per learner x base,
how many of its grid cells have a record, their summed and median ``timings.wall_seconds``
and the sum per task, and the grid's projected total.

No sweep is run: this is a **sum of the records' cell times**, each timed when its record
was made (by ``dadbench sweep`` or ``dadbench run``, one BLAS thread, a tuning shared by a
dataset's cells counted in the cell that computed it), at the commits and on the machines
the records name. Records carry the machine's platform, CPU count and BLAS pools
(``machine``), but no rate probe, so these times cannot be scaled to the reference rates;
(l) is the measured end-to-end figure, and the headline whenever it has been run. A record
made with ``--control`` also timed its control evaluation (``control.seconds``, inside its
``wall_seconds``); the default sweep scores no control, so that time is subtracted (and
reported as ``control_seconds_excluded``).

The grid is the default sweep's (:func:`dadbench.results.grids.default_grids` over
:data:`~benchmarks.perf.sweep_wall.PAPER_TASKS`); a record belongs to a cell when its
``config_hash`` is the cell's (the sweep's own test of a finished cell). A cell without a
record is projected at the median of the records of the same learner, base and task;
where there are none (a learner or base not yet run on that task) it is counted as
*unprojected*, and the total is a lower bound.
"""

from __future__ import annotations

import subprocess
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from . import TARGETS
from .sweep_wall import PAPER_TASKS


def _name(learner: str, base: str) -> str:
    return f"{learner} ({'rff' if base == 'rff' else base.rsplit(':', 1)[-1]})"


def cell_seconds(record: dict) -> tuple[float, float]:
    """A record's cell time as the default sweep spends it, and the control evaluation's
    seconds taken out of its ``wall_seconds`` (0 without one)."""
    wall = float(record["timings"]["wall_seconds"])
    ctl = (record.get("control") or {}).get("seconds")
    ctl = float(ctl) if isinstance(ctl, int | float) and 0 <= ctl <= wall else 0.0
    return wall - ctl, ctl


def runs_commit(runs: Path) -> str | None:
    """The last commit that changed ``runs`` (``None`` outside a git checkout)."""
    if not runs.is_dir():
        return None
    try:
        out = subprocess.run(["git", "log", "-1", "--format=%h", "--", "."], cwd=runs,
                             capture_output=True, text=True, check=False, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def records_figure(runs: str | Path = "results/runs", tasks=PAPER_TASKS, *,
                   cells=None) -> dict[str, Any]:
    """The table of the module docstring. ``cells``: the grid (default: the default
    sweep's over ``tasks``)."""
    from dadbench.results.grids import default_grids
    from dadbench.results.records import load_records
    from dadbench.results.running.sweep import plan

    runs = Path(runs)
    grid = list(cells) if cells is not None else plan(default_grids(tasks=list(tasks)))
    by_hash = {r["config_hash"]: r for r in load_records(runs)}
    per: dict[str, dict[str, Any]] = {}
    walls: dict[tuple, list[float]] = defaultdict(list)  # (name, task) -> record times
    missing: dict[tuple, int] = defaultdict(int)
    used, excluded = [], 0.0
    for c in grid:
        name, task = _name(c.learner, c.config["base"]), c.config["task_id"]
        row = per.setdefault(name, {"grid_cells": 0, "records": 0, "sum_s": 0.0,
                                    "per_task": {}})
        row["grid_cells"] += 1
        rec = by_hash.get(c.config_hash)
        if rec is None:
            missing[(name, task)] += 1
            continue
        w, ctl = cell_seconds(rec)
        excluded += ctl
        walls[(name, task)].append(w)
        used.append(rec)
        row["records"] += 1
        row["sum_s"] += w
    projected, unprojected = 0.0, 0
    for name, row in per.items():
        mine = [w for (n, _), ws in walls.items() if n == name for w in ws]
        row["median_s"] = float(np.median(mine)) if mine else None
        row["projected_s"] = row["sum_s"]
        row["unprojected_cells"] = 0
        for (n, task), k in sorted(missing.items()):
            if n != name:
                continue
            if walls.get((n, task)):
                row["projected_s"] += k * float(np.median(walls[(n, task)]))
            else:
                row["unprojected_cells"] += k
        for (n, task), ws in sorted(walls.items()):
            if n == name:
                row["per_task"][task] = {"records": len(ws), "sum_s": float(sum(ws)),
                                         "median_s": float(np.median(ws))}
        projected += row["projected_s"]
        unprojected += row["unprojected_cells"]
    total = sum(r["sum_s"] for r in per.values())
    machines = sorted({f"{(r.get('machine') or {}).get('platform')}, "
                       f"{(r.get('machine') or {}).get('cpus')} CPUs" for r in used})
    rate_probe = any("rates" in (r.get("machine") or {}) for r in used)
    return {"source": f"sum of committed records' cell times ({runs}), not a measured sweep",
            "tasks": sorted({c.config["task_id"] for c in grid}), "grid_cells": len(grid),
            "records": len(used), "cell_seconds": total, "control_seconds_excluded": excluded,
            "projected_cell_seconds": projected, "unprojected_cells": unprojected,
            "projected_wall_2_workers_s": projected / 2.0,
            "per_learner": dict(sorted(per.items(), key=lambda kv: -kv[1]["projected_s"])),
            "record_commits": sorted({str(r.get("git_commit"))[:12] for r in used}),
            "runs_commit": runs_commit(runs), "record_machines": machines,
            "records_carry_rates": rate_probe, "target": TARGETS["sweep_records"],
            "met": bool(unprojected == 0 and projected / 2.0 <= 20 * 60)}


def row_text(f: dict[str, Any]) -> str:
    """The figure's line in the results table."""
    lower = " (a lower bound)" if f["unprojected_cells"] else ""
    return (f"sum of {f['records']} committed records' cell times, **not a measured "
            f"sweep**: {f['cell_seconds']:.0f} cell-seconds; the {f['grid_cells']}-cell "
            f"grid projected at **{f['projected_cell_seconds']:.0f} cell-seconds{lower}**, "
            f"{f['projected_wall_2_workers_s'] / 60:.1f} min on 2 workers if perfectly "
            f"packed; {f['unprojected_cells']} cells without any record to project from "
            f"(records at `{f['runs_commit'] or '?'}`)")


def section(f: dict[str, Any]) -> list[str]:
    """The per learner x base table of ``bench.md``."""
    tasks = f["tasks"]
    lines = [f"## (o) The default sweep's cell-seconds from the committed records "
             f"(`results/runs` at commit `{f['runs_commit'] or '?'}`)", "",
             f"A **sum of records' cell times, not a measured sweep** ((l) is the measured "
             f"one): {f['records']} of the {f['grid_cells']} grid cells have a record, made "
             f"at commit(s) {', '.join(f'`{c}`' for c in f['record_commits']) or '-'} on "
             f"{'; '.join(f['record_machines']) or '-'}. The records carry "
             f"{'a' if f['records_carry_rates'] else 'no'} rate probe, so their times are "
             f"as measured then. The control evaluations timed inside some records "
             f"({f.get('control_seconds_excluded', 0.0):.0f} s in all) are left out: the "
             "default sweep scores none. A cell without a record is projected at the "
             "median of its learner x base on the same task; *unprojected*: cells with no "
             "record of their learner x base on that task.", "",
             "| learner (base) | records / grid cells | sum s | median s per cell | "
             "projected s | unprojected | " + " | ".join(tasks) + " |",
             "|---|---|---|---|---|---|" + "---|" * len(tasks)]
    for name, r in f["per_learner"].items():
        per_task = [f"{r['per_task'][t]['sum_s']:.0f} ({r['per_task'][t]['records']})"
                    if t in r["per_task"] else "-" for t in tasks]
        med = "-" if r["median_s"] is None else f"{r['median_s']:.1f}"
        lines.append(f"| {name} | {r['records']} / {r['grid_cells']} | {r['sum_s']:.0f} | "
                     f"{med} | {r['projected_s']:.0f} | {r['unprojected_cells']} | "
                     + " | ".join(per_task) + " |")
    lines += ["", f"Per task: summed seconds (records). Projected total "
              f"**{f['projected_cell_seconds']:.0f} cell-seconds**"
              + (f", plus {f['unprojected_cells']} unprojected cells" if f["unprojected_cells"]
                 else "") + ".", ""]
    return lines


def note(f: dict[str, Any], measured: dict[str, Any] | None = None) -> str:
    """The figure's note: the largest learners, the cells without records, and how it
    stands beside a measured sweep (l)."""
    per = f["per_learner"]
    total = f["projected_cell_seconds"] or 1.0
    head = ", ".join(f"{k} {v['projected_s']:.0f} s ({100 * v['projected_s'] / total:.0f} %)"
                     for k, v in list(per.items())[:4])
    gaps = ", ".join(f"{k} ({v['unprojected_cells']})" for k, v in per.items()
                     if v["unprojected_cells"])
    text = (f"(o) The committed records of {f['records']} of the {f['grid_cells']} default "
            f"cells sum to {f['cell_seconds']:.0f} cell-seconds (records at "
            f"`{f['runs_commit'] or '?'}`; a sum of their cell times, not a measured sweep),"
            f" the grid projected at {f['projected_cell_seconds']:.0f}: at best "
            f"{f['projected_wall_2_workers_s'] / 60:.1f} min on 2 workers. Largest: {head}.")
    if gaps:
        text += f" No record to project from yet: {gaps} cells, so the total is a lower bound."
    if measured and "error" not in measured:
        if measures_this_grid(measured, f):
            text += (f" The measured sweep (l), {measured['wall_s'] / 60:.1f} min wall for "
                     f"{measured['cells']} cells, is the headline.")
        else:
            text += (f" The measured sweep (l) ran an earlier {measured['cells']}-cell grid "
                     f"({measured['wall_s'] / 60:.1f} min wall), not these "
                     f"{f['grid_cells']} cells: this grid has no measured end-to-end time "
                     "until (l) is run again.")
    return text


def measures_this_grid(measured: dict, fig: dict) -> bool:
    """Whether the measured sweep (l) ran the grid (o) reads: the same number of cells."""
    return int(measured.get("cells", -1)) == int(fig.get("grid_cells", -2))


def main(argv=None) -> int:
    """``python -m benchmarks.perf.sweep_records [--runs DIR]``: print the table."""
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", default="results/runs")
    args = ap.parse_args(argv)
    f = records_figure(args.runs)
    print("\n".join(section(f)))
    print(note(f))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
