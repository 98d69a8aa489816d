"""(n) Ray with 2 workers against 1, and against the local pool: the measurement of
:mod:`benchmarks.ray_scaling` (its grid, alternated repeats, each sweep's whole time and
its cells' span) as a figure of the harness. Needs Ray (``pip install ".[ray]"``)."""

from __future__ import annotations

from typing import Any

from . import TARGETS


def ray_figure(*, repeats: int = 2, seeds: int = 6, trajectories: int = 200) -> dict[str, Any]:
    from dadbench.results.running.executors import require_ray

    from ..ray_scaling import measure

    require_ray()  # the one-line error that says how to install it
    res = measure(repeats=repeats, seeds=seeds, trajectories=trajectories,
                  progress=lambda s: None)
    res.update({"target": TARGETS["ray"],
                "met": bool(res["ray2_cells_speedup_vs_ray1"] >= 1.8),
                "met_end_to_end": bool(res["ray2_speedup_vs_ray1"] >= 1.8)})
    return res
