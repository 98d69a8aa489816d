"""Run the figures and write ``bench.json`` / ``bench.md``."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from . import FIGURES, SIZES
from .anchor import anchor_figure
from .common import loadavg, machine
from .control import control_figure
from .end_to_end import end_to_end_figure
from .generation import generation_figure
from .incremental import incremental_figure
from .machine_rates import MachineProbe, beside, normalised
from .memory import memory_figure
from .profile_cells import cell_profile_figure
from .ray import ray_figure
from .rendering import rendering_figure
from .report import explain, markdown
from .roofline import roofline_figure
from .scaling import scaling_figure
from .sweep_cost import bptt_kernel_figure, sweep_cost_figure
from .sweep_records import records_figure
from .sweep_wall import PAPER_TASKS, sweep_wall_figure

COMMAND = "python -m benchmarks.perf"
#: The figures a plain run measures ((o) only reads the committed records). (c),
#: incremental against a home-made refit, is retired (issue 31) in favour of (k), against
#: the authors' own loop; ``--only c`` runs it.
DEFAULT_FIGURES = "abdefko"


def run_bench(*, mode: str = "full", out: str | Path = "results/bench", threads: int = 1,
              only: str = DEFAULT_FIGURES, task_ref: str | None = None, cache=None,
              e_threads: int | None = None, merge: bool = False,
              sweep_runs: str | Path | None = None, sweep_summary: str | Path | None = None,
              progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run the figures in ``only`` (letters of :data:`~benchmarks.perf.FIGURES`) and write
    ``bench.json`` / ``bench.md`` under ``out``."""
    from dadbench.results.records import git_commit, now_iso
    from dadbench.tasks.ids import task_name
    from dadbench.tasks.task import discover_tasks, get_task

    S = SIZES[mode]
    nf = S.get("n_features")
    known = set(discover_tasks())
    heli = next((t for t in sorted(known) if task_name(t) == "helicopter"), None)
    main_ref = task_ref or (heli or "cartpole")
    say = progress or (lambda s: None)
    prior = None
    if merge and (Path(out) / "bench.json").is_file():
        prior = json.loads((Path(out) / "bench.json").read_text())
    res: dict[str, Any] = {"mode": mode, "created": now_iso(), "git_commit": git_commit(),
                           "command": COMMAND + (f" --{mode}" if mode != "full" else ""),
                           "sizes": {k: v for k, v in S.items()}, "figures": {}, "notes": []}
    if prior is not None:  # keep the other figures of an earlier run, each with its stamp
        res["figures"] = {k: v for k, v in prior.get("figures", {}).items() if k not in only}
        res["merged_from"] = {"created": prior.get("created"),
                              "git_commit": prior.get("git_commit"),
                              "figures": sorted(res["figures"])}
    if heli is None:
        res["notes"].append("no helicopter task found: figures use cartpole")
    with blas_pinned(threads):
        res["machine"] = machine(threads)
        main_task = get_task(main_ref)
        jobs = {
            "roofline": lambda: roofline_figure(
                main_task, K=S["a_K"], N=S["a_N"], repeats=S["a_repeats"], cache=cache,
                n_features=nf, rate_repeats=S["rate_repeats"]),
            "memory": lambda: memory_figure(main_task, K=S["b_K"], Ns=S["b_N"],
                                            threads=threads, cache=cache, n_features=nf),
            "incremental": lambda: incremental_figure(main_task, K=S["c_K"], N=S["c_N"],
                                                      cache=cache, n_features=nf),
            "generation": lambda: generation_figure(
                [get_task(t) for t in S.get("d_tasks", ("cartpole", heli)) if t],
                K=S["d_K"], repeats=S["d_repeats"], raw_traj=S["d_raw_traj"]),
            "end_to_end": lambda: end_to_end_figure(main_ref, threads=int(e_threads or threads),
                                                    K=S.get("e_K")),
            "scaling": lambda: scaling_figure(main_task, Ks=S["f_K"], N=S["f_N"], cache=cache,
                                              n_features=nf),
            "rendering": lambda: rendering_figure(get_task(S.get("g_task", "flag")),
                                                  frames=S.get("g_frames", 200)),
            "sweep": lambda: sweep_cost_figure(S["h_task"], cache=cache,
                                               learners=S.get("h_learners")),
            "bptt_kernel": lambda: bptt_kernel_figure(
                S["i_tasks"], pairs=S["i_pairs"], trajectories=S.get("i_K"), cache=cache,
                n_features=nf),
            "control": lambda: control_figure(
                S.get("j_tasks", ("dmc-cartpole", "gym-inverted-double-pendulum",
                                  "helicopter-inputs")), K=S.get("j_K", 200), cache=cache),
            "anchor": lambda: anchor_figure(main_task, K=S["k_K"], N=S["k_N"], cache=cache,
                                            n_features=nf),
            "sweep_wall": lambda: sweep_wall_figure(
                S.get("l_tasks", PAPER_TASKS), seeds=S.get("l_seeds"),
                trajectories=S.get("l_K"), learners=S.get("l_learners"), runs=sweep_runs,
                summary=sweep_summary),
            "profile": lambda: cell_profile_figure(S.get("m_task", "helicopter"),
                                                   trajectories=S.get("m_K"),
                                                   iterations=S.get("m_N"), cache=cache),
            "sweep_records": lambda: records_figure(S.get("o_runs", "results/runs"),
                                                    S.get("o_tasks", PAPER_TASKS)),
            "ray": lambda: ray_figure(repeats=S.get("n_repeats", 2), seeds=S.get("n_seeds", 6),
                                      trajectories=S.get("n_K", 200)),
        }
        probe = MachineProbe(S["rate_repeats"])  # the machine's rates, beside each figure
        for key, name in FIGURES.items():
            if key not in only or (name == "end_to_end" and not S["e"]):
                continue
            say(f"figure ({key}) {name} ...")
            before = probe.sample()
            t0 = time.perf_counter()
            stamp = {"measured_at": now_iso(), "git_commit": res["git_commit"],
                     "loadavg_before": loadavg()}
            try:
                fig = jobs[name]()
            except Exception as exc:  # a failing figure is reported, the others still run
                fig = {"error": f"{type(exc).__name__}: {exc}", "met": False}
            fig["bench_seconds"] = time.perf_counter() - t0
            fig.update(stamp)
            fig["machine_rates"] = beside(before, probe.sample())
            if "error" not in fig:
                fig["normalised"] = normalised(name, fig, fig["machine_rates"]["mean"])
            res["figures"][key] = fig
            say(f"figure ({key}) done in {time.perf_counter() - t0:.1f} s")
            write(res, out)  # partial results survive an interrupted run
    res["loadavg_end"] = loadavg()
    res["notes"] += explain(res["figures"])
    write(res, out)
    return res


@contextmanager
def blas_pinned(n: int):
    """``dadbench.threads.pin_blas(n)`` for the duration of a ``with`` block: this process's
    BLAS pools and the BLAS variables its children inherit, both restored on exit."""
    from dadbench.threads import blas_env, pin_blas

    saved = {k: os.environ.get(k) for k in blas_env(n)}
    try:
        with pin_blas(n):
            yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def write(res: dict[str, Any], out: str | Path) -> tuple[Path, Path]:
    """Write ``bench.json`` and its rendering ``bench.md`` under ``out`` (atomically)."""
    from dadbench.fileio import atomic_write_json, atomic_write_text

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    pj, pm = out / "bench.json", out / "bench.md"
    atomic_write_json(pj, res)
    atomic_write_text(pm, markdown(res))
    return pj, pm


def render(bench_json: str | Path) -> dict[str, Any]:
    """Re-render ``bench.md`` (and the figures' notes) beside an existing ``bench.json``."""
    path = Path(bench_json)
    res = json.loads(path.read_text())
    ours = {f"({k}) " for k in FIGURES}
    res["notes"] = [n for n in res.get("notes", []) if n[:4] not in ours]
    res["notes"] += explain(res["figures"])
    write(res, path.parent)
    return res
