"""Performance harness: ``python -m benchmarks.perf [--quick] [--out results/bench]``.

Run from the repository root. Measures the six figures of issue 6 and writes ``bench.json``
and ``bench.md``, one module per question:

(a) :mod:`.roofline`: one DaD iteration against a roofline built from this machine's own
    rates (:mod:`.rates`: symmetric rank-k update ``P.T @ P``, GEMM, float32 ``cos`` /
    ``sin``, Cholesky of the Gram matrix), all measured in the same run;
(b) :mod:`.memory`: peak RSS of DaD (RFF ridge) at N = 5 and N = 50 iterations, each in a
    fresh process;
(c) :mod:`.incremental`: incremental normal equations against a home-made refit of features
    and Gram on the whole aggregate every iteration, against N. Retired (issue 31): at
    K = 100 its cost is fixed overheads, not the refit, so its 10x target said little;
    (k), against the authors' own loop, is the anchor now. It runs only with ``--only c``;
(d) :mod:`.generation`: dataset generation throughput against a raw ``mj_step`` loop, raw
    ``mujoco.rollout`` and (closed-loop tasks) raw ``mujoco.batch`` stepping of the same
    model, 1 and 2 threads;
(e) :mod:`.end_to_end`: wall time of ``dadbench run --task helicopter --learner dad``;
(f) :mod:`.scaling`: DaD time against the number of trajectories K;
(h) :mod:`.sweep_cost`: the default sweep's cell-seconds, projected from one dataset's
    cells run now (shared tuning, the sweep's order) against the committed records;
(i) :mod:`.sweep_cost`: the BPTT objective's fast path against its plain loop;
(j) :mod:`.control`: one control evaluation (MPC or learned LQR) at the default settings.
(k) :mod:`.anchor`: the authors' released loop (refit from scratch, 200k-row cap) against
    dadbench's incremental ``dad-paper`` and its ``dad``, at the default K, time and test
    error side by side.
(l) :mod:`.sweep_wall`: the default sweep itself, on 2 workers: wall time, cell-seconds per
    learner, each cell's metrics against the committed record (``--sweep-runs DIR
    --sweep-summary FILE`` analyses a sweep run by hand instead).
(m) :mod:`.profile_cells`: cProfile of the costliest sweep cells of one dataset (tree
    DaD, DaD, BPTT, lagged-error): each cell's functions with the largest own time.
(n) :mod:`.ray`: Ray with 2 workers against 1 and against the local pool
    (:mod:`benchmarks.ray_scaling`'s measurement).
(o) :mod:`.sweep_records`: the default sweep's cell-seconds per learner x base (count,
    sum, median per cell, per task) from the committed records' ``timings``, and the
    grid's projected total: a sum of records' cell times, not a measured sweep.
A plain run measures a, b, d, e, f and k and reads (o) (seconds); (c) and (g) to (n)
run when asked for by letter (``--only hijklmn``).

Every figure carries the machine's rates, measured in the same process just before and
just after it (:mod:`.machine_rates`: the Gram update's syrk, float32 trig, raw
``mj_step``), and every time target is judged on its wall time (the headline) and on that
time scaled to a stated reference machine's rates, so that a slower machine shows as
slower, not as a regression.

:mod:`.harness` runs them and writes the results, :mod:`.report` renders the markdown.

The machine is shared, so every figure is a *ratio* of two timings taken in the same run.
Single-threaded compute is timed in process CPU time (``time.process_time``), which other
processes' load inflates far less than wall time; multi-threaded generation and the
end-to-end run are timed in wall time (minimum over repeats) and the load average is
recorded. BLAS threads are pinned (``dadbench.threads``) for every in-process measurement
and through the environment for subprocesses. Nothing here is part of the test suite:
timings never gate tests (``tests/test_bench.py`` only smoke-tests ``--tiny`` sizes).

The result files keep the figures under their letters ``a`` ... ``f`` (:data:`FIGURES`
maps each letter to its question), so older ``bench.json`` files still render.
"""

from __future__ import annotations

from typing import Any

#: Figure letter (the key in ``bench.json`` and the row label of ``bench.md``) -> question.
FIGURES: dict[str, str] = {
    "a": "roofline",
    "b": "memory",
    "c": "incremental",  # retired (issue 31) in favour of (k); run with --only c
    "d": "generation",
    "e": "end_to_end",
    "f": "scaling",
    "g": "rendering",  # video tasks; run with --only g (not in the default set)
    "h": "sweep",  # run with --only h (not in the default set)
    "i": "bptt_kernel",  # run with --only i (not in the default set)
    "j": "control",  # run with --only j (not in the default set)
    "k": "anchor",  # in the default set since (c) retired
    "l": "sweep_wall",  # run with --only l (not in the default set; about an hour)
    "m": "profile",  # run with --only m (not in the default set)
    "n": "ray",  # run with --only n (not in the default set; needs Ray)
    "o": "sweep_records",  # in the default set: reads the committed records, runs nothing
}

#: What each question's figure is held to, keyed by question (see :data:`FIGURES`).
TARGETS: dict[str, str] = {
    "roofline": "<= 1.3x the roofline bound",
    "memory": "flat: RSS(N=50) within 10 % of RSS(N=5)",
    "incremental": "retired (issue 31) in favour of (k), the authors' own loop (was: >= 10x "
                   "at N = 20)",
    "generation": "generation >= 70 % of raw multithreaded stepping",
    "end_to_end": "<= 60 s on 2 cores",
    "scaling": "linear in K",
    "rendering": "our offscreen frames >= 70 % of a bare mujoco.Renderer loop's rate",
    "sweep": "<= 20 min wall on 2 cores (default sweep, projected)",
    "sweep_wall": "<= 20 min wall on 2 cores (default sweep, measured)",
    "sweep_records": "<= 20 min on 2 workers (default sweep: the committed records' cell-"
                     "seconds / 2, every cell projected; a sum, not a measured sweep)",
    "profile": "where the time goes (no target)",
    "ray": ">= 1.8x one worker with 2 (over the cells' span, which is what remains of a "
           "default sweep; end to end beside it)",
    "bptt_kernel": ">= 2x the plain loop on every task",
    "control": "<= 60 s wall on 2 cores per control evaluation (oracle and floor included)",
    "anchor": "dadbench's dad-paper takes less CPU time than the released loop; test errors "
              "side by side",
}

# Sizes of each figure. "full" is the committed run (a few minutes on 2 shared cores);
# "quick" is the smoke run; "tiny" is what the test suite runs (seconds). The key names
# are stored in bench.json ("sizes") and stay as they are.
SIZES: dict[str, dict[str, Any]] = {
    "full": {"a_K": 200, "a_N": 5, "a_repeats": 2, "b_K": 100, "b_N": (5, 50),
             "c_K": 100, "c_N": 20, "d_K": 300, "d_repeats": 2, "d_raw_traj": 60,
             "f_K": (250, 500, 1000, 2000), "f_N": 3, "e": True, "rate_repeats": 5,
             "h_task": "pendulum", "i_tasks": ("pendulum", "helicopter"), "i_pairs": 3,
             "m_task": "helicopter",
             "k_K": 1000, "k_N": 20},
    "quick": {"a_K": 40, "a_N": 3, "a_repeats": 1, "b_K": 20, "b_N": (2, 6),
              "c_K": 12, "c_N": 4, "d_K": 100, "d_repeats": 1, "d_raw_traj": 20,
              "f_K": (40, 80), "f_N": 1, "e": True, "e_K": 60, "rate_repeats": 3,
              "h_task": "pendulum", "h_learners": ("single-step", "dad-paper"),
              "i_tasks": ("pendulum",), "i_pairs": 1, "i_K": 60, "k_K": 60, "k_N": 3},
    "tiny": {"a_K": 12, "a_N": 2, "a_repeats": 1, "b_K": 10, "b_N": (1, 2),
             "c_K": 8, "c_N": 2, "d_K": 12, "d_repeats": 1, "d_raw_traj": 4,
             "f_K": (10, 20), "f_N": 1, "e": False, "rate_repeats": 1, "n_features": 50,
             "d_tasks": ("cartpole",), "h_task": "pendulum", "h_learners": ("single-step",),
             "i_tasks": ("pendulum",), "i_pairs": 1, "i_K": 12, "k_K": 12, "k_N": 2,
             "l_tasks": ("pendulum",), "l_seeds": 2, "l_K": 12,
             "l_learners": ("single-step",), "m_task": "pendulum", "m_K": 12, "m_N": 2,
             "n_seeds": 1, "n_K": 12, "n_repeats": 1},
}


def target(letter: str) -> str:
    """The target of the figure stored under ``letter``."""
    return TARGETS[FIGURES[letter]]
