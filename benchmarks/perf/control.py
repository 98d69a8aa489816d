"""(j) One control evaluation (``dadbench run --control``) at the default settings.

Fits a single-step model (not timed), then times :func:`dadbench.control.evaluate_control`
in wall time with the oracle and floor computed afresh (what the first run of a task and
seed pays; they are memoised per process after that) and again with them memoised (what
every further learner on that task and seed pays). The target is on the first.
"""

from __future__ import annotations

import time
from typing import Any

from . import TARGETS
from .common import loadavg

LIMIT_S = 60.0


def control_figure(task_refs, *, K: int = 200, cache=None) -> dict[str, Any]:
    from dadbench.control import MPCSettings, evaluate
    from dadbench.data.cache import load_or_generate
    from dadbench.learners import SingleStep
    from dadbench.tasks.task import get_task

    out: dict[str, Any] = {"tasks": {}, "settings": MPCSettings().describe(),
                           "target": TARGETS["control"]}
    for ref in task_refs:
        task = get_task(ref)
        ds, _ = load_or_generate(task, seed=0, trajectories=K, cache=cache)
        kw = {} if ds.inputs is None else {"train_inputs": ds.part_inputs("train"),
                                           "val_inputs": ds.part_inputs("val")}
        est = SingleStep(random_state=0).fit(ds.part("train"), ds.part("val"), **kw)
        evaluate._REFS.clear()
        runs = []
        for _ in range(2):  # cold references, then memoised
            t0, c0 = time.perf_counter(), time.process_time()
            res = evaluate.evaluate_control(task, est, seed=0)
            runs.append({"wall_s": time.perf_counter() - t0,
                         "cpu_s": time.process_time() - c0, "score": res["score"]})
        out["tasks"][task.id] = {"method": res["method"], "cold": runs[0], "warm": runs[1],
                                 "trajectories": K}
    out["met"] = all(v["cold"]["wall_s"] <= LIMIT_S for v in out["tasks"].values())
    out["loadavg_after"] = loadavg()
    return out
