"""(d) Dataset generation throughput against raw stepping of the same model."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from . import TARGETS
from .common import timed


def physics_steps(task, ds_meta, K: int) -> dict[str, int]:
    """Physics steps a generation of K trajectories simulates, and how many it records.

    A closed-loop task simulates every drawn start for the controller's convergence check
    (``check_periods`` control periods, noise-free), then, with process noise, the kept
    starts again for the record."""
    T = task.spec.simulation.steps
    ctrl = task.controller
    if getattr(ctrl, "closed_loop", False):
        nsub = int(ctrl.nsub)
        nrec = (T - 1) * int(ctrl.record_every)
        drawn = int(ds_meta.get("controller", {}).get("starts", {}).get("drawn", K))
        sim = drawn * int(ctrl.check_periods) * nsub
        if task.spec.noise.process > 0:
            sim += K * nrec * nsub
        return {"simulated": int(sim), "recorded": int(K * nrec * nsub)}
    return {"simulated": int(K * (T - 1) * task.substeps),
            "recorded": int(K * (T - 1) * task.substeps)}


def raw_step_loop(model, init, nstep: int, threads: int) -> None:
    """Raw ``mj_step`` in a Python loop, trajectories split over ``threads`` threads (the
    bindings release the GIL inside ``mj_step``)."""
    import mujoco

    from dadbench.tasks.mjstate import STATE_SPEC

    def work(rows):
        d = mujoco.MjData(model)
        for k in rows:
            mujoco.mj_setState(model, d, init[k], STATE_SPEC)
            for _ in range(nstep):
                mujoco.mj_step(model, d)

    parts = np.array_split(np.arange(len(init)), threads)
    ths = [threading.Thread(target=work, args=(r,)) for r in parts]
    for t in ths:
        t.start()
    for t in ths:
        t.join()


def throughput_row(task, init, *, threads: int, repeats: int, raw_traj: int):
    """Throughputs of one task at one thread count (physics steps/s, wall time)."""
    import mujoco
    from mujoco import rollout as mj_rollout

    from dadbench.data import generate

    m, K = task.model, len(init)
    T = task.spec.simulation.steps
    ctrl = task.controller
    closed = bool(getattr(ctrl, "closed_loop", False))
    nstep = ((T - 1) * int(ctrl.record_every) * int(ctrl.nsub) if closed
             else (T - 1) * task.substeps)
    ds = generate(task, seed=0, trajectories=K, threads=threads)  # warm-up
    steps = physics_steps(task, ds.meta, K)
    datas = [mujoco.MjData(m) for _ in range(threads)]
    ctrl_arr = np.zeros((K, nstep, m.nu)) if m.nu else None
    sub = init[: int(raw_traj)]
    # name -> (callable, physics steps it simulates); the raw baselines simulate as many
    # steps per trajectory as are recorded, from the same starts
    jobs: dict[str, tuple[Callable[[], Any], int]] = {
        "generate": (lambda: generate(task, seed=0, trajectories=K, threads=threads),
                     steps["simulated"]),
        "raw_rollout": (lambda: mj_rollout.rollout(m, datas if threads > 1 else datas[0],
                                                   init, ctrl_arr, nstep=nstep), K * nstep),
        "raw_mj_step_loop": (lambda: raw_step_loop(m, sub, nstep, threads),
                             len(sub) * nstep),
    }
    if closed:
        from mujoco import batch as mj_batch

        def raw_batch():
            b = mj_batch.Batch(m, nsim=K, nthread=threads)
            b.step(nstep=nstep)

        jobs["raw_batch"] = (raw_batch, K * nstep)
    # interleaved rounds, so that a load change on the shared machine hits every
    # candidate alike; minimum over rounds
    best = {k: {"wall": np.inf, "cpu": np.inf} for k in jobs}
    for _ in range(max(1, repeats)):
        for k, (fn, _) in jobs.items():
            _, w, c = timed(fn)
            best[k] = {"wall": min(best[k]["wall"], w), "cpu": min(best[k]["cpu"], c)}
    row: dict[str, Any] = {"steps": steps, "generate_wall_s": best["generate"]["wall"]}
    for k, (_, n) in jobs.items():
        row[f"{k}_steps_per_s"] = n / best[k]["wall"]
        row[f"{k}_steps_per_cpu_s"] = n / best[k]["cpu"]
    row["generate_recorded_steps_per_s"] = steps["recorded"] / best["generate"]["wall"]
    raw = [k for k in jobs if k.startswith("raw_")]
    row["generate_vs_best_raw"] = (row["generate_steps_per_s"]
                                   / max(row[f"{k}_steps_per_s"] for k in raw))
    row["generate_vs_best_raw_cpu"] = (row["generate_steps_per_cpu_s"]
                                       / max(row[f"{k}_steps_per_cpu_s"] for k in raw))
    return row


def generation_figure(tasks, *, K: int, repeats: int, raw_traj: int) -> dict[str, Any]:
    """Generation throughput (physics steps/s) against raw stepping of the same model."""
    from dadbench.seeding import DatasetStreams
    from dadbench.sim.simulate import sample_initial_state

    out = {}
    for task in tasks:
        init = sample_initial_state(task, DatasetStreams.of(0).init, int(K))
        res: dict[str, Any] = {"trajectories": int(K),
                               "closed_loop": bool(task.controller.closed_loop)}
        for threads in (1, 2):
            res[f"threads_{threads}"] = throughput_row(task, init, threads=threads,
                                                       repeats=repeats, raw_traj=raw_traj)
        res["ratio_2_threads"] = res["threads_2"]["generate_vs_best_raw"]
        res["ratio_2_threads_cpu"] = res["threads_2"]["generate_vs_best_raw_cpu"]
        res["met"] = bool(res["ratio_2_threads"] >= 0.7)
        out[task.id] = res
    return {"tasks": out, "target": TARGETS["generation"],
            "met": bool(all(v["met"] for v in out.values()))}
