"""Performance harness: ``python -m dadbench.bench [--quick] [--out results/bench]``.

Measures the figures of issue 6 and writes ``bench.json`` and ``bench.md``:

(a) one DaD iteration against a roofline built from this machine's own measured rates
    (symmetric rank-k update ``P.T @ P``, GEMM, float32 ``cos``/``sin``, Cholesky of the
    Gram matrix), all measured in the same run;
(b) peak RSS of DaD (RFF ridge) at N = 5 and N = 50 iterations, each in a fresh process;
(c) incremental normal equations against refitting features and Gram on the whole
    aggregate every iteration (the reference code's approach), both curves against N;
(d) dataset generation throughput against a raw ``mj_step`` loop, raw ``mujoco.rollout``
    and (closed-loop tasks) raw ``mujoco.batch`` stepping of the same model, 1 and 2
    threads;
(e) end-to-end wall time of ``dadbench run --task helicopter --learner dad``;
(f) DaD time against the number of trajectories K.

The machine is shared, so every figure is a *ratio* of two timings taken in the same run.
Single-threaded compute is timed in process CPU time (``time.process_time``), which other
processes' load inflates far less than wall time; multi-threaded generation and the
end-to-end run are timed in wall time (minimum over repeats) and the load average is
recorded. BLAS threads are pinned with threadpoolctl for every in-process measurement and
through ``OPENBLAS_NUM_THREADS`` (and friends) for subprocesses. Nothing here is part of
the test suite: timings never gate tests (``tests/test_bench.py`` only smoke-tests
``--quick`` on tiny sizes).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

# Sizes of each figure. "full" is the committed run (a few minutes on 2 shared cores);
# "quick" is the smoke run; "tiny" is what the test suite runs (seconds).
SIZES: dict[str, dict[str, Any]] = {
    "full": {"a_K": 200, "a_N": 5, "a_repeats": 2, "b_K": 100, "b_N": (5, 50),
             "c_K": 100, "c_N": 20, "d_K": 300, "d_repeats": 2, "d_raw_traj": 60,
             "f_K": (250, 500, 1000, 2000), "f_N": 3, "e": True, "rate_repeats": 5},
    "quick": {"a_K": 40, "a_N": 3, "a_repeats": 1, "b_K": 20, "b_N": (2, 6),
              "c_K": 12, "c_N": 4, "d_K": 100, "d_repeats": 1, "d_raw_traj": 20,
              "f_K": (40, 80), "f_N": 1, "e": True, "e_K": 60, "rate_repeats": 3},
    "tiny": {"a_K": 12, "a_N": 2, "a_repeats": 1, "b_K": 10, "b_N": (1, 2),
             "c_K": 8, "c_N": 2, "d_K": 12, "d_repeats": 1, "d_raw_traj": 4,
             "f_K": (10, 20), "f_N": 1, "e": False, "rate_repeats": 1, "n_features": 50,
             "d_tasks": ("cartpole",)},
}

TARGETS = {
    "a": "<= 1.3x the roofline bound",
    "b": "flat: RSS(N=50) within 10 % of RSS(N=5)",
    "c": ">= 10x at N = 20, ratio growing with N",
    "d": "generation >= 70 % of raw multithreaded stepping",
    "e": "<= 60 s on 2 cores",
    "f": "linear in K",
}

_BLAS_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


# -- timing helpers ---------------------------------------------------------------------
def _clock() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def _timed(fn: Callable[[], Any]) -> tuple[Any, float, float]:
    w0, c0 = _clock()
    out = fn()
    w1, c1 = _clock()
    return out, w1 - w0, c1 - c0


def _best(fn: Callable[[], Any], repeats: int) -> dict[str, float]:
    """Minimum wall and CPU seconds of ``fn`` over ``repeats`` calls (after one warm-up
    when ``repeats`` > 1)."""
    if repeats > 1:
        fn()
    walls, cpus = [], []
    for _ in range(max(1, repeats)):
        _, w, c = _timed(fn)
        walls.append(w)
        cpus.append(c)
    return {"wall": min(walls), "cpu": min(cpus)}


def _loadavg() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:  # pragma: no cover
        return None


def machine(threads: int) -> dict[str, Any]:
    """Machine, BLAS and thread facts recorded with every result."""
    import mujoco
    from threadpoolctl import threadpool_info

    from dadbench.results.records import machine_info

    info = machine_info()
    info["blas_pinned_threads"] = int(threads)
    info["threadpools"] = [{k: t.get(k) for k in ("user_api", "internal_api", "num_threads",
                                                    "version", "architecture")}
                           for t in threadpool_info()]
    try:
        model = next(ln.split(":", 1)[1].strip() for ln in
                     Path("/proc/cpuinfo").read_text().splitlines()
                     if ln.startswith("model name"))
        info["cpu_model"] = model
    except (OSError, StopIteration):
        info["cpu_model"] = platform.processor()
    info["numpy"] = np.__version__
    info["mujoco"] = mujoco.__version__
    info["loadavg_start"] = _loadavg()
    return info


# -- data --------------------------------------------------------------------------------
def _dataset(task, K: int, cache):
    from dadbench.data.dataset import load_or_generate

    ds, _ = load_or_generate(task, seed=0, trajectories=int(K), cache=cache)
    return ds.part("train"), ds.part("val")


def _params(train, val, n_features: int | None) -> dict[str, Any]:
    """Tuned sigma / alpha (one one-step-cv search), so later fits skip tuning."""
    from dadbench.model.tuning import tune_rff

    fixed = {} if n_features is None else {"n_features": int(n_features)}
    best, _ = tune_rff(train, val=val, fixed=fixed)
    return {**fixed, **best}


def _dad(iterations: int, params: dict[str, Any]):
    from dadbench.learners import DaD

    return DaD(iterations=int(iterations), base_params=dict(params), random_state=0)


# -- (a) roofline ------------------------------------------------------------------------
def measure_rates(p: int, *, repeats: int = 5) -> dict[str, float]:
    """This machine's rates, measured now: ``P.T @ P`` (syrk), ``P.T @ Q`` (GEMM), float32
    cos/sin, and the Cholesky solve of a (p, p) Gram matrix."""
    import scipy.linalg

    from dadbench.model import regressors

    rng = np.random.default_rng(0)
    out: dict[str, float] = {}
    from scipy.linalg.blas import dsyrk

    syrk_best, gemm_best = 0.0, 0.0
    for rows in sorted({1024, 2048, 4096, int(regressors.GRAM_CHUNK)}):
        P = rng.standard_normal((rows, p))
        Q = P.copy()
        C = np.zeros((p, p), order="F")
        t = min(_best(lambda P=P: P.T @ P, repeats)["cpu"],
                _best(lambda P=P, C=C: dsyrk(1.0, P.T, beta=1.0, c=C, trans=0,
                                             overwrite_c=1), repeats)["cpu"])
        syrk_best = max(syrk_best, rows * p * p / t)
        t = _best(lambda P=P, Q=Q: P.T @ Q, max(1, repeats // 2))["cpu"]
        gemm_best = max(gemm_best, 2.0 * rows * p * p / t)
    out["syrk_flops_per_s"] = syrk_best
    out["gemm_flops_per_s"] = gemm_best
    a = rng.uniform(-20, 20, size=1 << 20).astype(np.float32)
    o = np.empty_like(a)
    tc = _best(lambda: np.cos(a, out=o), repeats)["cpu"]
    ts = _best(lambda: np.sin(a, out=o), repeats)["cpu"]
    out["trig32_values_per_s"] = 2 * a.size / (tc + ts)
    a64 = a.astype(np.float64)
    o64 = np.empty_like(a64)
    out["trig64_values_per_s"] = a.size / _best(lambda: np.cos(a64, out=o64),
                                                max(1, repeats // 2))["cpu"]
    P = rng.standard_normal((4 * p, p)) / np.sqrt(p)
    G = P.T @ P + np.eye(p)
    B = rng.standard_normal((p, 8))

    def chol():
        c = scipy.linalg.cho_factor(G, lower=False, check_finite=False)
        return scipy.linalg.cho_solve(c, B, check_finite=False)

    out["solve_seconds"] = _best(chol, repeats)["cpu"]
    return out


class _RateProbe:
    """One short sample of the roofline rates (syrk, GEMM, float32 trig, Cholesky solve),
    taken between DaD iterations. This machine's BLAS rate flips between two levels every
    few seconds (a 2048-row syrk measured 24 or 37 GFLOP/s, nothing between, over a 15 s
    series), so a bound from rates sampled once, at their best, against an iteration timed
    minutes later compares two different machines: each iteration is compared with the
    probes taken just before and just after it."""

    def __init__(self, p: int, rows: int):
        import scipy.linalg
        from scipy.linalg.blas import dsyrk

        rng = np.random.default_rng(1)
        self.p, self.rows = p, rows
        P = rng.standard_normal((rows, p))
        Q = rng.standard_normal((rows // 2, p))
        C = np.zeros((p, p), order="F")
        a = rng.uniform(-20, 20, size=1 << 20).astype(np.float32)
        o = np.empty_like(a)
        R = rng.standard_normal((2 * p, p)) / np.sqrt(p)
        G = R.T @ R + np.eye(p)
        B = rng.standard_normal((p, 8))
        self._syrk = lambda: dsyrk(1.0, P.T, beta=1.0, c=C, trans=0, overwrite_c=1)
        self._gemm = lambda: Q.T @ Q[:, : p // 2]
        self._trig = lambda: (np.cos(a, out=o), np.sin(a, out=o))
        self._solve = lambda: scipy.linalg.cho_solve(
            scipy.linalg.cho_factor(G, lower=False, check_finite=False), B,
            check_finite=False)
        self.sample()  # warm-up

    def sample(self) -> dict[str, float]:
        t = {k: _timed(f)[2] for k, f in (("syrk", self._syrk), ("gemm", self._gemm),
                                           ("trig", self._trig), ("solve", self._solve))}
        p, r = self.p, self.rows
        return {"syrk_flops_per_s": r * p * p / t["syrk"],
                "gemm_flops_per_s": 2.0 * (r // 2) * p * (p // 2) / t["gemm"],
                "trig32_values_per_s": 2.0 * (1 << 20) / t["trig"],
                "solve_seconds": t["solve"]}


def _bound(rates: dict[str, float], rows: dict[str, int], p: int, d_in: int,
           d: int) -> dict[str, float]:
    """Lower bound on one DaD iteration's CPU time from the rates: the work no
    implementation can skip. Features of every start, every pair's input and every
    evaluation step (trig); the syrk of the new pairs; the thin products (projection of
    the featurized rows, prediction of every pair's input and evaluation step, Phi^T Y);
    one Cholesky solve."""
    m = (p - 1) // 2
    featurized = rows["rollout_starts"] + rows["new_pairs"] + rows["evaluation_predict"]
    predicted = rows["new_pairs"] + rows["evaluation_predict"]
    return {
        "trig": featurized * 2 * m / rates["trig32_values_per_s"],
        "gram_syrk": rows["new_pairs"] * p * p / rates["syrk_flops_per_s"],
        "thin_products": 2.0 * (d_in * m * featurized + p * d * (predicted + rows["new_pairs"]))
        / rates["gemm_flops_per_s"],
        "solve": rates["solve_seconds"],
    }


def figure_a(task, *, K: int, N: int, repeats: int, cache, n_features=None,
             rate_repeats: int = 5) -> dict[str, Any]:
    """Time per DaD iteration (default configuration) against a roofline bound."""
    from dadbench.learners.dad import dad_pairs, dad_terms
    from dadbench.model.regressors import GRAM_CHUNK
    from dadbench.model.rollout import make_targets

    train, val = _dataset(task, K, cache)
    params = _params(train, val, n_features)
    est = _dad(0, params).fit(train, val)
    model, reg = est.model_, est.model_.regressor
    cfg = {k: getattr(est, k) for k in ("starts", "stride", "horizon")}
    p, d = reg.n_outputs_features_, train.shape[2]
    d_in = len(reg.mean_)
    _, _, _, n_new, info = dad_terms(model, train, **cfg)
    T = train.shape[1]
    rows = {"evaluation_predict": int((len(train) + len(val)) * (T - 1)),
            "new_pairs": int(n_new), "rollout_starts": int(info["starts"])}

    # actual: CPU time between consecutive iterations of a real DaD.fit (rollout, Gram
    # update, solve, train / validation error), sigma / alpha fixed so that no tuning runs.
    # A rate probe runs at every iteration boundary, outside the timed span; iteration i is
    # compared with the mean of the probes on either side of it. Median over iterations,
    # best of `repeats` fits.
    probe = _RateProbe(p, GRAM_CHUNK)
    keys = ("syrk_flops_per_s", "gemm_flops_per_s", "trig32_values_per_s", "solve_seconds")
    per_iter, per_iter_wall, paired, samples = np.inf, np.inf, np.inf, []
    for _ in range(max(1, repeats)):
        spans: list[tuple[tuple[float, float], tuple[float, float]]] = []
        probes: list[dict[str, float]] = []

        def hook(it, model, spans=spans, probes=probes):
            before = _clock()
            probes.append(probe.sample())
            spans.append((before, _clock()))

        _dad(N, params).fit(train, val, on_iteration=hook)
        cpu = np.array([spans[i][0][1] - spans[i - 1][1][1] for i in range(1, len(spans))])
        wall = np.array([spans[i][0][0] - spans[i - 1][1][0] for i in range(1, len(spans))])
        ratios = []
        for i in range(1, len(spans)):
            r = {k: 0.5 * (probes[i - 1][k] + probes[i][k]) for k in keys}
            ratios.append(cpu[i - 1] / sum(_bound(r, rows, p, d_in, d).values()))
        samples += probes
        per_iter = min(per_iter, float(np.median(cpu)))
        per_iter_wall = min(per_iter_wall, float(np.median(wall)))
        paired = min(paired, float(np.median(ratios)))

    # one iteration, stage by stage, on iterate 0 (the same work DaD.fit does), and the
    # unfused path (rollout, then pairs, then features and Gram) for comparison
    Xh, Xn, _ = dad_pairs(model, train, **cfg)
    Yh = make_targets(Xh, Xn, est.target)
    blocks = [np.hstack([reg.raw_features(Xh[s : s + GRAM_CHUNK]), reg.gain * Yh[s : s + GRAM_CHUNK]])
              for s in range(0, len(Xh), GRAM_CHUNK)]

    def gram_only():
        A = None
        for b in blocks:
            A = reg.gram_block(b, A)

    # the fused iteration against the unfused one (rollout, pairs, features and Gram),
    # alternated so that both see the same machine; median of the paired ratios
    def unfused():
        X1, N1, _ = dad_pairs(model, train, **cfg)
        reg.accumulate(X1, make_targets(X1, N1, est.target))

    fused_t, unfused_t = [], []
    for r in range(3 * max(1, repeats)):
        order = ((fused_t, lambda: dad_terms(model, train, **cfg)), (unfused_t, unfused))
        for out, fn in (order if r % 2 == 0 else order[::-1]):
            out.append(_timed(fn)[2])
    fusion = {"fused_cpu_s": float(np.median(fused_t)),
              "unfused_cpu_s": float(np.median(unfused_t)),
              "unfused_over_fused": float(np.median(np.array(unfused_t) / np.array(fused_t))),
              "pairs": len(fused_t)}
    stages = {
        "rollout_and_gram (fused, the default; median of the pairs)": fusion["fused_cpu_s"],
        "unfused: rollout, pairs, features and Gram (median of the pairs)":
            fusion["unfused_cpu_s"],
        "solve": _best(lambda: reg.solve(reg.gram_, reg.moment_, reg.n_samples_),
                       repeats)["cpu"],
        "validation_and_train_error": _best(lambda: (model.simulate(train),
                                                     model.simulate(val)), repeats)["cpu"],
        "gram_only (syrk of prebuilt blocks)": _best(gram_only, repeats)["cpu"],
    }
    blocks.clear()  # about 100 MB at the full size
    rates = measure_rates(p, repeats=rate_repeats)
    bound_parts = _bound(rates, rows, p, d_in, d)
    bound = sum(bound_parts.values())
    spread = {k: [float(min(x[k] for x in samples)), float(max(x[k] for x in samples))]
              for k in keys}
    return {
        "task": task.id, "trajectories": int(K), "iterations_timed": int(N),
        "dad_config": cfg, "features": int(p), "state_dim": int(d), "rows": rows,
        "per_iteration_cpu_s": per_iter, "per_iteration_wall_s": per_iter_wall,
        "stages_cpu_s": stages, "fusion": fusion, "rates": rates,
        "bound_parts_s": bound_parts,
        "bound_s": bound, "ratio_unpaired": per_iter / bound,
        "ratio": paired, "probe_rate_range": spread, "probes": len(samples),
        "target": TARGETS["a"], "met": bool(paired <= 1.3),
    }


# -- (b) memory --------------------------------------------------------------------------
def _child_rss(task_ref: str, K: int, N: int, cache, n_features) -> dict[str, Any]:
    """Run in a fresh process: fit DaD for N iterations, report peak RSS."""
    from dadbench.tasks.task import get_task

    task = get_task(task_ref)
    train, val = _dataset(task, K, cache)
    import tracemalloc

    rss_data = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    params = _params(train, val, n_features)
    tracemalloc.start()  # numpy reports its buffers to tracemalloc: DaD's own peak
    est = _dad(N, params).fit(train, val)
    traced_peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    agg = int(est.model_.regressor.n_samples_) if hasattr(est.model_.regressor,
                                                          "n_samples_") else None
    return {"N": int(N), "ru_maxrss_kib": int(resource.getrusage(
        resource.RUSAGE_SELF).ru_maxrss), "ru_maxrss_after_data_kib": int(rss_data),
        "fit_traced_peak_kib": int(traced_peak // 1024),
        "aggregate_rows_final_model": agg,
        "aggregate_rows_total": int(sum(h.get("added", 0) for h in est.history_))}


def _subprocess_env(threads: int, cache) -> dict[str, str]:
    env = dict(os.environ)
    for k in _BLAS_ENV:
        env[k] = str(threads)
    if cache is not None:
        env["DADBENCH_CACHE"] = str(cache)
    env.setdefault("MUJOCO_GL", "disable")
    return env


def figure_b(task, *, K: int, Ns, threads: int, cache, n_features=None) -> dict[str, Any]:
    """Peak RSS at two iteration counts, each fit in its own fresh process."""
    _dataset(task, K, cache)  # generate once, so both children read the cache
    runs = []
    for N in Ns:
        cmd = [sys.executable, "-m", "dadbench.bench", "--child-rss",
               json.dumps({"task": task.id, "K": int(K), "N": int(N),
                           "cache": None if cache is None else str(cache),
                           "n_features": n_features})]
        res = subprocess.run(cmd, capture_output=True, text=True,
                             env=_subprocess_env(threads, cache), check=False)
        if res.returncode != 0:
            raise RuntimeError(f"RSS child failed: {res.stderr.strip()[-2000:]}")
        runs.append(json.loads(res.stdout.strip().splitlines()[-1]))
    lo, hi = runs[0]["ru_maxrss_kib"], runs[-1]["ru_maxrss_kib"]
    growth = hi / lo - 1.0
    # the process RSS includes ~300 MB of imported libraries; the traced peak of the fit
    # alone (numpy buffers) is the sensitive measure of growth with N
    fit_growth = runs[-1]["fit_traced_peak_kib"] / runs[0]["fit_traced_peak_kib"] - 1.0
    return {"task": task.id, "trajectories": int(K), "runs": runs,
            "rss_growth": growth, "fit_traced_peak_growth": fit_growth,
            "target": TARGETS["b"],
            "met": bool(abs(growth) <= 0.10 and abs(fit_growth) <= 0.10)}


# -- (c) incremental vs refit ------------------------------------------------------------
def refit_dad(train, val, params: dict[str, Any], iterations: int, *, starts="every",
              stride=1, horizon=5, truncate=None, target="next", cap: int | None = None,
              random_state: int = 0, on_iteration=None):
    """DaD that rebuilds features and Gram from the whole aggregate every iteration (the
    reference code's approach), with the same feature map as iterate 0 so that its iterates
    equal the incremental learner's up to rounding. ``cap`` subsamples the aggregate to at
    most that many rows, as the reference code does (``None``: keep everything).

    Returns the list of fitted coefficient matrices, one per iterate.
    """
    import copy

    from dadbench.learners.dad import dad_pairs
    from dadbench.model.metrics import normalized_error_pct
    from dadbench.model.regressors import RFFRidge
    from dadbench.model.rollout import DynamicsModel, data_bounds, make_targets, one_step_pairs

    rng = np.random.default_rng(random_state)
    bounds = data_bounds(train)
    X0, Xn0 = one_step_pairs(train)
    aggX, aggY = [X0], [make_targets(X0, Xn0, target)]
    reg = RFFRidge(**{"random_state": random_state, **params}).fit(aggX[0], aggY[0])
    coefs = [reg.coef_.copy()]
    model = DynamicsModel(reg, target=target, bounds=bounds)

    def evaluate(it):  # the same per-iterate work as DaD.fit: train and val error
        normalized_error_pct(model.simulate(train).states, train)
        normalized_error_pct(model.simulate(val).states, val)
        if on_iteration is not None:
            on_iteration(it, model)

    evaluate(0)
    for it in range(1, int(iterations) + 1):
        Xh, Xn, _ = dad_pairs(model, train, starts=starts, stride=stride, horizon=horizon,
                              truncate=truncate)
        aggX.append(Xh)
        aggY.append(make_targets(Xh, Xn, target))
        AX, AY = np.concatenate(aggX), np.concatenate(aggY)
        if cap is not None and len(AX) > cap:
            keep = np.sort(rng.choice(len(AX), size=int(cap), replace=False))
            AX, AY = AX[keep], AY[keep]
        new = copy.copy(reg)  # same standardization and frequencies, nothing accumulated
        G, B, _ = new.accumulate(AX, AY)
        new.gram_, new.moment_, new.n_samples_ = G, B, len(AX)
        new.coef_ = new.solve(G, B, len(AX))
        reg = new
        model = DynamicsModel(reg, target=target, bounds=bounds)
        coefs.append(reg.coef_.copy())
        evaluate(it)
    return coefs


def figure_c(task, *, K: int, N: int, cache, n_features=None) -> dict[str, Any]:
    """Cumulative CPU time against N: incremental DaD and refit-everything DaD."""
    train, val = _dataset(task, K, cache)
    params = _params(train, val, n_features)

    def curve(run):
        marks: list[float] = []
        coefs: list[np.ndarray] = []

        def hook(it, model):
            marks.append(time.process_time() - c0)
            coefs.append(np.array(model.regressor.coef_))

        c0 = time.process_time()
        out = run(hook)
        return marks, coefs, out

    cfg = {k: getattr(_dad(N, params), k) for k in ("starts", "stride", "horizon",
                                                     "truncate", "target")}
    inc_marks, inc_coefs, inc = curve(
        lambda hook: _dad(N, params).fit(train, val, on_iteration=hook))
    ref_marks, ref_coefs, _ = curve(
        lambda hook: refit_dad(train, val, params, N, on_iteration=hook, **cfg))
    # both hooks fire after iterate 0 and after each iteration: time of iterations 1..n
    inc_iter = np.array(inc_marks[1:]) - inc_marks[0]
    ref_iter = np.array(ref_marks[1:]) - ref_marks[0]
    ratios = (ref_iter / inc_iter).tolist()
    # same iterates up to rounding (same feature map, same aggregate)
    rel = float(max(np.linalg.norm(a - b) / np.linalg.norm(a)
                    for a, b in zip(inc_coefs, ref_coefs, strict=True)))
    rows_inc = [int(h["aggregate_size"]) for h in inc.history_]
    return {
        "task": task.id, "trajectories": int(K), "iterations": int(N), "dad_config": cfg,
        "aggregate_rows": rows_inc,
        "refit_rows_processed_total": int(sum(rows_inc[1:])),
        "incremental_rows_processed_total": int(rows_inc[-1] - rows_inc[0]),
        "incremental_cum_cpu_s": inc_iter.tolist(), "refit_cum_cpu_s": ref_iter.tolist(),
        "ratio_vs_N": ratios, "ratio_at_N": ratios[-1] if ratios else None,
        "final_coef_rel_diff": rel,
        "target": TARGETS["c"],
        "met": bool(ratios and ratios[-1] >= 10.0 and ratios[-1] >= ratios[0]),
    }


# -- (d) generation ----------------------------------------------------------------------
def _physics_steps(task, ds_meta, K: int) -> dict[str, int]:
    """Physics steps a generation of K trajectories simulates, and how many it records."""
    T = task.spec.simulation.steps
    ctrl = task.controller
    if getattr(ctrl, "closed_loop", False):
        nsub = int(ctrl.nsub)
        nrec = (T - 1) * int(ctrl.record_every)
        ncheck = max(nrec, int(np.ceil(ctrl.spec.check_horizon / ctrl.spec.period)))
        drawn = int(ds_meta.get("controller", {}).get("starts", {}).get("drawn", K))
        sim = drawn * ncheck * nsub
        if task.spec.noise.process > 0:
            sim += K * nrec * nsub
        return {"simulated": int(sim), "recorded": int(K * nrec * nsub)}
    return {"simulated": int(K * (T - 1) * task.substeps),
            "recorded": int(K * (T - 1) * task.substeps)}


def _raw_step_loop(model, init, nstep: int, threads: int) -> None:
    """Raw ``mj_step`` in a Python loop, trajectories split over ``threads`` threads (the
    bindings release the GIL inside ``mj_step``)."""
    import mujoco

    from dadbench.sim.simulate import STATE_SPEC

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


def _generation_row(task, init, *, threads: int, repeats: int, raw_traj: int):
    """Throughputs of one task at one thread count (physics steps/s, wall time)."""
    import mujoco
    from mujoco import rollout as mj_rollout

    from dadbench.sim.simulate import generate

    m, K = task.model, len(init)
    T = task.spec.simulation.steps
    ctrl = task.controller
    closed = bool(getattr(ctrl, "closed_loop", False))
    nstep = ((T - 1) * int(ctrl.record_every) * int(ctrl.nsub) if closed
             else (T - 1) * task.substeps)
    ds = generate(task, seed=0, trajectories=K, threads=threads)  # warm-up
    steps = _physics_steps(task, ds.meta, K)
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
        "raw_mj_step_loop": (lambda: _raw_step_loop(m, sub, nstep, threads),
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
            _, w, c = _timed(fn)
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


def figure_d(tasks, *, K: int, repeats: int, raw_traj: int) -> dict[str, Any]:
    """Generation throughput (physics steps/s) against raw stepping of the same model."""
    from dadbench.sim.simulate import sample_initial_state, streams

    out = {}
    for task in tasks:
        init = sample_initial_state(task, streams(0)[0], int(K))
        res: dict[str, Any] = {"trajectories": int(K),
                               "closed_loop": bool(task.controller.closed_loop)}
        for threads in (1, 2):
            res[f"threads_{threads}"] = _generation_row(task, init, threads=threads,
                                                        repeats=repeats, raw_traj=raw_traj)
        res["ratio_2_threads"] = res["threads_2"]["generate_vs_best_raw"]
        res["ratio_2_threads_cpu"] = res["threads_2"]["generate_vs_best_raw_cpu"]
        res["met"] = bool(res["ratio_2_threads"] >= 0.7)
        out[task.id] = res
    return {"tasks": out, "target": TARGETS["d"],
            "met": bool(all(v["met"] for v in out.values()))}


# -- (e) end to end ----------------------------------------------------------------------
def figure_e(task_ref: str, *, threads: int, K: int | None = None) -> dict[str, Any]:
    """Wall time of the CLI run, default configuration (``K``: fewer trajectories, for the
    smoke run): first with a fresh dataset cache (a user's first run, which generates the
    dataset; this one is held to the target), then again with that cache warm."""
    runs = []
    with tempfile.TemporaryDirectory(prefix="dadbench-bench-") as tmp:
        env = _subprocess_env(threads, Path(tmp) / "cache")
        for i in range(2):
            cmd = [sys.executable, "-m", "dadbench.cli", "run", "--task", task_ref,
                   "--learner", "dad", "--json", "-o", str(Path(tmp) / f"runs{i}")]
            if K is not None:
                cmd += ["-k", str(int(K))]
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            res = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
            wall = time.perf_counter() - t0
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            if res.returncode != 0:
                raise RuntimeError(f"dadbench run failed: {res.stderr.strip()[-2000:]}")
            row = json.loads(res.stdout.strip().splitlines()[-1])
            rec = json.loads(Path(row["record"]).read_text())
            cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
            runs.append({"wall_s": wall, "cpu_s": cpu, "record_timings": rec.get("timings"),
                         "test_nrmse_pct": row["test_nrmse_pct"],
                         "single_step_nrmse_pct": row["single_step_nrmse_pct"]})
    first, warm = runs
    shown = ["dadbench", *cmd[3:8], *cmd[11:]]
    return {"task": task_ref, "command": " ".join(shown), "trajectories": K,
            "blas_threads": int(threads), **first, "cached_dataset_run": warm,
            "loadavg_after": _loadavg(), "target": TARGETS["e"],
            # the target is about the default configuration; a smoke run (K given) never
            # counts as meeting it
            "met": bool(K is None and first["wall_s"] <= 60.0)}


# -- (f) scaling in K --------------------------------------------------------------------
def figure_f(task, *, Ks, N: int, cache, n_features=None) -> dict[str, Any]:
    """DaD fit time (fixed sigma / alpha, N iterations) against K; linear fit."""
    params = None
    rows = []
    for K in Ks:
        train, val = _dataset(task, K, cache)
        if params is None:
            params = _params(train, val, n_features)
        _, _, t0 = _timed(lambda: _dad(0, params).fit(train, val))  # noqa: B023
        est, _, t = _timed(lambda: _dad(N, params).fit(train, val))  # noqa: B023
        rows.append({"K": int(K), "train_trajectories": int(len(train)),
                     "fit_cpu_s": t, "iterate0_cpu_s": t0,
                     "per_iteration_cpu_s": (t - t0) / max(N, 1),
                     "rows_per_iteration": int(np.mean([h["added"] for h in
                                                        est.history_[1:]])) if N else 0})
    Kv = np.array([r["train_trajectories"] for r in rows], dtype=float)
    tv = np.array([r["per_iteration_cpu_s"] if N else r["fit_cpu_s"] for r in rows])
    slope, icpt = np.polyfit(Kv, tv, 1)
    pred = slope * Kv + icpt
    r2 = 1.0 - np.sum((tv - pred) ** 2) / max(np.sum((tv - tv.mean()) ** 2), 1e-300)
    per_traj = (tv / Kv).tolist()
    exponent = float(np.polyfit(np.log(Kv), np.log(tv), 1)[0])
    # Linear means t = a + b K: a K-independent part (the (p, p) solve) is allowed, and
    # makes the log-log exponent of t itself < 1 at small K. What would not be linear is
    # a growing marginal cost: the quadratic term of a quadratic fit, as a share of the
    # time at the largest K, measures it.
    curv = None
    if len(Kv) >= 3:
        c2 = float(np.polyfit(Kv, tv, 2)[0])
        curv = c2 * Kv[-1] ** 2 / tv[-1]
    marginal = (np.diff(tv) / np.diff(Kv)).tolist()
    met = bool(r2 >= 0.98 and (curv is None or abs(curv) <= 0.10))
    return {"task": task.id, "iterations": int(N), "runs": rows,
            "linear_fit": {"slope_s_per_traj": float(slope), "intercept_s": float(icpt),
                           "r2": float(r2)},
            "per_trajectory_s": per_traj, "marginal_s_per_traj": marginal,
            "quadratic_share_at_max_K": curv, "loglog_exponent": exponent,
            "target": TARGETS["f"], "met": met}


# -- report ------------------------------------------------------------------------------
def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:+.1f} %"


def _fmt(x, spec=".3g"):
    return "-" if x is None else format(x, spec)


def markdown(res: dict[str, Any]) -> str:
    m = res["machine"]
    lines = [
        "# dadbench performance figures", "",
        f"`{res['command']}` ({res['mode']} mode), {res['created']}, "
        f"git {res.get('git_commit') or '?'}", "",
        f"Machine: {m.get('cpu_model')}, {m.get('cpus')} CPUs, {m.get('platform')}; "
        f"numpy {m.get('numpy')}, mujoco {m.get('mujoco')}; BLAS "
        + ", ".join(f"{t['internal_api']} {t['version']} ({t.get('architecture')})"
                    for t in m.get("threadpools", []) if t.get("user_api") == "blas")
        + f", pinned to **{m['blas_pinned_threads']} thread(s)** (threadpoolctl); "
        f"load average {m.get('loadavg_start')} at start, {res.get('loadavg_end')} at end.",
        "",
        *([f"Figures {', '.join(res['merged_from']['figures'])} are kept from the run of "
           f"{res['merged_from']['created']} (git {res['merged_from']['git_commit']}); each "
           "figure records when it was measured.", ""] if res.get("merged_from") else []),
        "Every figure is a ratio of two timings from one run. Single-threaded compute "
        "is timed in process CPU time; generation and the end-to-end run in wall time.", "",
        "| # | measurement | result | target | met |", "|---|---|---|---|---|",
    ]
    F = res["figures"]

    def row(k, what, result):
        f = F.get(k)
        if f is None:
            lines.append(f"| {k} | {what} | not run | {TARGETS[k]} | - |")
        elif "error" in f:
            lines.append(f"| {k} | {what} | error: {f['error']} | {TARGETS[k]} | no |")
        else:
            lines.append(f"| {k} | {what} | {result(f)} | {TARGETS[k]} | "
                         f"{'yes' if f['met'] else '**no**'} |")

    row("a", "DaD iteration vs roofline", lambda f: (
        f"**{f['ratio']:.2f}x** the bound from rates probed beside each iteration "
        f"(median; {f['per_iteration_cpu_s']:.3f} s per iteration; against rates measured "
        f"once at their best, bound {f['bound_s']:.3f} s: {f['ratio_unpaired']:.2f}x; "
        f"{f['task']}, K={f['trajectories']})"))
    row("b", "peak RSS, N=5 vs N=50", lambda f: (
        " vs ".join(f"N={r['N']}: {r['ru_maxrss_kib'] / 1024:.0f} MiB" for r in f["runs"])
        + f" = **{100 * f['rss_growth']:+.1f} %**; the fit's own traced peak "
        + " vs ".join(f"{r['fit_traced_peak_kib'] / 1024:.0f} MiB" for r in f["runs"])
        + f" = **{100 * f['fit_traced_peak_growth']:+.1f} %**"))
    row("c", "incremental vs refit-everything", lambda f: (
        f"**{_fmt(f['ratio_at_N'], '.1f')}x** at N={f['iterations']} "
        f"({f['incremental_cum_cpu_s'][-1]:.2f} s vs {f['refit_cum_cpu_s'][-1]:.2f} s; "
        f"ratio at N=1: {f['ratio_vs_N'][0]:.1f}x)"))
    row("d", "generation vs raw stepping (2 threads)", lambda f: "; ".join(
        f"{tid}: **{100 * v['ratio_2_threads']:.0f} %** (per CPU second: "
        f"{100 * v['ratio_2_threads_cpu']:.0f} %)" for tid, v in f["tasks"].items()))
    row("e", "end-to-end `dadbench run --learner dad`", lambda f: (
        f"**{f['wall_s']:.1f} s** wall, {f['cpu_s']:.1f} s CPU, generating the dataset "
        + (f"(again with the dataset cached: {f['cached_dataset_run']['wall_s']:.1f} s) "
           if f.get("cached_dataset_run") else "")
        + f"({f['task']}, {f['blas_threads']} BLAS thread(s))"))
    row("f", "DaD time vs K", lambda f: (
        f"R2 of the linear fit **{f['linear_fit']['r2']:.3f}**, quadratic term "
        f"**{_pct(f.get('quadratic_share_at_max_K'))}** of the time at the largest K; "
        f"log-log exponent {f['loglog_exponent']:.2f} (a {f['linear_fit']['intercept_s']:.3f}"
        " s constant)"))
    lines.append("")
    if "a" in F and "error" not in F["a"]:
        f = F["a"]
        r = f["rates"]
        lines += ["## (a) Roofline", "",
                  f"Measured rates: syrk `P.T @ P` {r['syrk_flops_per_s'] / 1e9:.1f} GFLOP/s, "
                  f"GEMM {r['gemm_flops_per_s'] / 1e9:.1f} GFLOP/s, float32 trig "
                  f"{r['trig32_values_per_s'] / 1e6:.0f} M values/s (float64: "
                  f"{r['trig64_values_per_s'] / 1e6:.0f} M/s), Cholesky solve ({f['features']}"
                  f" features) {1e3 * r['solve_seconds']:.1f} ms.", "",
                  "Rates probed at the iteration boundaries ({} probes), min to max: ".format(
                      f["probes"]) + ", ".join(
                      f"{k.replace('_per_s', '/s').replace('_', ' ')} "
                      + (f"{lo * 1e3:.1f}-{hi * 1e3:.1f} ms" if k == "solve_seconds" else
                         f"{lo / 1e9:.1f}-{hi / 1e9:.1f} G")
                      for k, (lo, hi) in f["probe_rate_range"].items()) + ".", "",
                  f"Rows per iteration: {f['rows']}.", "",
                  "| part | bound at the best rates (s) |", "|---|---|"]
        lines += [f"| {k} | {v:.4f} |" for k, v in f["bound_parts_s"].items()]
        lines += ["", "| stage (measured separately) | CPU s |", "|---|---|"]
        lines += [f"| {k} | {v:.4f} |" for k, v in f["stages_cpu_s"].items()]
        lines.append("")
    if "c" in F and "error" not in F["c"]:
        f = F["c"]
        lines += ["## (c) Cumulative DaD time against N", "",
                  "| N | incremental CPU s | refit CPU s | ratio |", "|---|---|---|---|"]
        for i, (a, b) in enumerate(zip(f["incremental_cum_cpu_s"], f["refit_cum_cpu_s"],
                                       strict=False)):
            lines.append(f"| {i + 1} | {a:.3f} | {b:.3f} | {b / a:.1f} |")
        lines.append("")
    if "d" in F and "error" not in F["d"]:
        lines += ["## (d) Generation throughput (physics steps/s, wall time)", "",
                  "| task | threads | generate | raw mujoco.rollout | raw mj_step loop | "
                  "raw mujoco.batch | generate / best raw | same, per CPU second |",
                  "|---|---|---|---|---|---|---|---|"]
        for tid, v in F["d"]["tasks"].items():
            for th in (1, 2):
                x = v[f"threads_{th}"]
                lines.append(
                    f"| {tid} | {th} | {x['generate_steps_per_s']:.3g} | "
                    f"{x['raw_rollout_steps_per_s']:.3g} | "
                    f"{x['raw_mj_step_loop_steps_per_s']:.3g} | "
                    f"{_fmt(x.get('raw_batch_steps_per_s'))} | "
                    f"{100 * x['generate_vs_best_raw']:.0f} % | "
                    f"{100 * x['generate_vs_best_raw_cpu']:.0f} % |")
        lines.append("")
    if "f" in F and "error" not in F["f"]:
        f = F["f"]
        lines += ["## (f) DaD time against K", "",
                  "| K | train trajectories | rows / iteration | CPU s / iteration | "
                  "per train trajectory (ms) | marginal, from the previous K (ms) |",
                  "|---|---|---|---|---|---|"]
        marg = [None, *f.get("marginal_s_per_traj", [None] * (len(f["runs"]) - 1))]
        for r, pt, mg in zip(f["runs"], f["per_trajectory_s"], marg, strict=True):
            lines.append(f"| {r['K']} | {r['train_trajectories']} | {r['rows_per_iteration']}"
                         f" | {r['per_iteration_cpu_s']:.3f} | {1e3 * pt:.2f} | "
                         f"{'-' if mg is None else f'{1e3 * mg:.2f}'} |")
        lines.append("")
    if res.get("notes"):
        lines += ["## Notes", ""] + [f"- {n}" for n in res["notes"]] + [""]
    lines += ["Profile of one default run: `results/bench/profile.txt` "
              "(`sh benchmarks/profile.sh helicopter`).", ""]
    return "\n".join(lines)


def _c_ceiling(c: dict[str, Any]) -> str:
    """Why (c) stays below the row ratio. The refit's cost per row g is the slope of its
    per-iteration time between its first and last iteration (robust to an intercept); the
    incremental iteration's time minus g times its new rows m is its fixed cost f
    (rollout, evaluation, solve). With f = 0 the ratio would equal the row ratio R; 10x at
    N needs f <= (R - 10) / 9 * g * m."""
    ref = np.diff(np.concatenate([[0.0], c["refit_cum_cpu_s"]]))
    inc = np.diff(np.concatenate([[0.0], c["incremental_cum_cpu_s"]]))
    rows = np.array(c["aggregate_rows"][1:], dtype=float)
    if len(ref) < 3 or rows[-1] <= rows[0]:
        return ""
    g = (ref[-1] - ref[0]) / (rows[-1] - rows[0])
    m = (rows[-1] - c["aggregate_rows"][0]) / len(rows)
    f = float(np.median(inc)) - g * m
    r_rows = c["refit_rows_processed_total"] / max(1, c["incremental_rows_processed_total"])
    need = (r_rows - 10.0) / 9.0
    return (f" The refit costs {1e6 * g:.1f} us per aggregate row (the slope of its time "
            f"per iteration), so an incremental iteration ({float(np.median(inc)):.3f} s, "
            f"median) spends {g * m:.3f} s on its {m:.0f} new rows and {f:.3f} s on the "
            f"rest: {f / (g * m):.2f}x the new rows' cost, where 10x at N={c['iterations']}"
            f" needs at most {need:.3f}x.")


def explain(F: dict[str, Any]) -> list[str]:
    """Why each figure came out as it did, computed from the measured numbers."""
    notes = []
    a = F.get("a")
    if a and "error" not in a:
        st, bp = a["stages_cpu_s"], a["bound_parts_s"]
        fu = a.get("fusion") or {}
        lo, hi = a["probe_rate_range"]["syrk_flops_per_s"]
        notes.append(
            f"(a) Per iteration {a['per_iteration_cpu_s']:.3f} s CPU, {a['ratio']:.2f}x the "
            "bound computed from rates probed just before and after each iteration (median "
            "over iterations). Against rates measured once, at their best, the bound is "
            f"{a['bound_s']:.3f} s ({a['ratio_unpaired']:.2f}x): the syrk rate moved between "
            f"{lo / 1e9:.1f} and {hi / 1e9:.1f} GFLOP/s across the probes, and the "
            "iterations are not all timed at the best level. "
            + (f"The fused rollout and Gram update takes {fu['fused_cpu_s']:.3f} s against "
               f"{fu['unfused_cpu_s']:.3f} s for the unfused rollout, pairs, features and "
               f"Gram (median of {fu['pairs']} alternated pairs: the unfused path is "
               f"{fu['unfused_over_fused']:.2f}x slower). " if fu else "")
            + "Stage by stage (best of a few runs each, so from different moments): the "
            f"syrk alone {st['gram_only (syrk of prebuilt blocks)']:.3f} s against its "
            f"bound {bp['gram_syrk']:.3f} s; the train / validation error "
            f"{st['validation_and_train_error']:.3f} s; the solve {st['solve']:.3f} s. "
            "What is left beyond the bound is the float64 feature blocks (each written once "
            "and read by syrk and the prediction), the projection and standardization, and "
            "the per-iteration training-set error, a diagnostic the selection does not use.")
    c = F.get("c")
    if c and "error" not in c:
        inc = np.array(c["incremental_cum_cpu_s"])
        rows = c["aggregate_rows"]
        scale = 1000.0 / c["trajectories"]
        per_it = (rows[-1] - rows[0]) / max(1, len(rows) - 1) * scale
        cap_it = int(np.ceil((200_000 - rows[0] * scale) / max(per_it, 1.0)))
        if len(inc) > 1:
            slope, icpt = np.polyfit(np.arange(1, len(inc) + 1), np.array(c["ratio_vs_N"]), 1)
            n10 = (10.0 - icpt) / slope if slope > 0 else float("inf")
            notes.append(
                f"(c) The ratio grows linearly with N, by {slope:.2f} per iteration: refitting "
                "processes the whole aggregate (iterate 0 plus every iteration's pairs) each "
                f"time, {c['refit_rows_processed_total']} rows over N={c['iterations']} "
                f"against {c['incremental_rows_processed_total']} incrementally. Both pay the "
                "same rollout, evaluation and solve every iteration, which caps the ratio "
                "below the row ratio "
                f"({c['refit_rows_processed_total'] / max(1, c['incremental_rows_processed_total']):.1f}x);"
                f" on the fitted line the ratio reaches 10x at N = {n10:.0f}.{_c_ceiling(c)}"
                f" Iterates agree to {c['final_coef_rel_diff']:.1e} (relative, weights). The "
                "reference code's 200k-row cap is not reached at this size "
                f"({c['aggregate_rows'][-1]} rows at N={c['iterations']}); at the default "
                f"K=1000 the aggregate passes it after {cap_it} iterations, and refitting "
                "then discards data.")
    e = F.get("e")
    if e and "error" not in e:
        rt = e.get("record_timings") or {}
        split = ""
        if "fit_seconds" in rt:
            split = (f" Of the wall time, {rt.get('dataset_seconds', 0.0):.1f} s generate the "
                     f"dataset (a fresh cache, two MuJoCo threads) and {rt['fit_seconds']:.1f} s"
                     " fit DaD (one BLAS thread); the rest is start-up and scoring.")
            if a and "error" not in a:
                lo, hi = a["probe_rate_range"]["syrk_flops_per_s"]
                hi = max(hi, a["rates"]["syrk_flops_per_s"])
                split += (f" The fit's DaD iterations run at {a['ratio']:.2f}x their "
                          "roofline (a), and most of their work is syrk, whose rate (a) "
                          f"measured anywhere between {lo / 1e9:.0f} and {hi / 1e9:.0f} "
                          "GFLOP/s on this machine: the same run is faster or slower by "
                          "that much depending on when it runs.")
        notes.append(
            f"(e) {e['wall_s']:.1f} s wall for {e['cpu_s']:.1f} s of CPU time, load average "
            f"{e.get('loadavg_after')} on {os.cpu_count()} cores.{split}")
    f = F.get("f")
    if f and "error" not in f:
        lf = f["linear_fit"]
        big = f["runs"][-1]
        verdict = "is" if f["met"] else "is not shown to be"
        notes.append(
            f"(f) Per-iteration time {verdict} linear in K: rows per iteration are "
            "proportional to the training trajectories (every start of every trajectory is "
            f"rolled out); the linear fit has R2 {lf['r2']:.3f}, and the quadratic term of a "
            f"quadratic fit is {_pct(f.get('quadratic_share_at_max_K'))} of the time at "
            f"K={big['K']} (criterion: R2 >= 0.98 and at most 10 %). The constant part (the "
            f"(p, p) Cholesky solve, per-call overhead) is {lf['intercept_s']:.3f} s, "
            f"{100 * lf['intercept_s'] / big['per_iteration_cpu_s']:.1f} % of an iteration at "
            f"K={big['K']}; it is why the log-log exponent of the total, "
            f"{f['loglog_exponent']:.2f}, is below 1, and it is not a departure from "
            "linearity.")
    return notes


def run_bench(*, mode: str = "full", out: str | Path = "results/bench", threads: int = 1,
              only: str = "abcdef", task_ref: str | None = None, cache=None,
              e_threads: int | None = None, merge: bool = False,
              progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run the figures in ``only`` and write ``bench.json`` / ``bench.md`` under ``out``."""
    from threadpoolctl import threadpool_limits

    from dadbench.results.records import git_commit, now_iso
    from dadbench.tasks.task import discover_tasks, get_task

    S = SIZES[mode]
    nf = S.get("n_features")
    known = set(discover_tasks())
    heli = next((t for t in sorted(known) if t.rsplit("-v", 1)[0] == "helicopter"), None)
    main_ref = task_ref or (heli or "cartpole")
    say = progress or (lambda s: None)
    prior = None
    if merge and (Path(out) / "bench.json").is_file():
        prior = json.loads((Path(out) / "bench.json").read_text())
    res: dict[str, Any] = {"mode": mode, "created": now_iso(), "git_commit": git_commit(),
                           "command": "python -m dadbench.bench" + (
                               f" --{mode}" if mode != "full" else ""),
                           "sizes": {k: v for k, v in S.items()}, "figures": {}, "notes": []}
    if prior is not None:  # keep the other figures of an earlier run, each with its stamp
        res["figures"] = {k: v for k, v in prior.get("figures", {}).items() if k not in only}
        res["merged_from"] = {"created": prior.get("created"),
                              "git_commit": prior.get("git_commit"),
                              "figures": sorted(res["figures"])}
    if heli is None:
        res["notes"].append("no helicopter task found: figures use cartpole")
    with threadpool_limits(limits=int(threads)):
        res["machine"] = machine(threads)
        main_task = get_task(main_ref)
        jobs = {
            "a": lambda: figure_a(main_task, K=S["a_K"], N=S["a_N"], repeats=S["a_repeats"],
                                  cache=cache, n_features=nf, rate_repeats=S["rate_repeats"]),
            "b": lambda: figure_b(main_task, K=S["b_K"], Ns=S["b_N"], threads=threads,
                                  cache=cache, n_features=nf),
            "c": lambda: figure_c(main_task, K=S["c_K"], N=S["c_N"], cache=cache,
                                  n_features=nf),
            "d": lambda: figure_d([get_task(t) for t in S.get("d_tasks", ("cartpole", heli))
                                   if t],
                                  K=S["d_K"], repeats=S["d_repeats"],
                                  raw_traj=S["d_raw_traj"]),
            "e": lambda: figure_e(main_ref, threads=int(e_threads or threads), K=S.get("e_K")),
            "f": lambda: figure_f(main_task, Ks=S["f_K"], N=S["f_N"], cache=cache,
                                  n_features=nf),
        }
        for key in "abcdef":
            if key not in only or (key == "e" and not S["e"]):
                continue
            say(f"figure ({key}) ...")
            t0 = time.perf_counter()
            stamp = {"measured_at": now_iso(), "git_commit": res["git_commit"],
                     "loadavg_before": _loadavg()}
            try:
                res["figures"][key] = jobs[key]()
            except Exception as exc:  # a failing figure is reported, the others still run
                res["figures"][key] = {"error": f"{type(exc).__name__}: {exc}", "met": False}
            res["figures"][key]["bench_seconds"] = time.perf_counter() - t0
            res["figures"][key].update(stamp)
            say(f"figure ({key}) done in {time.perf_counter() - t0:.1f} s")
            write(res, out)  # partial results survive an interrupted run
    res["loadavg_end"] = _loadavg()
    res["notes"] += explain(res["figures"])
    write(res, out)
    return res


def write(res: dict[str, Any], out: str | Path) -> tuple[Path, Path]:
    from dadbench.fileio import atomic_write_json, atomic_write_text

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    pj, pm = out / "bench.json", out / "bench.md"
    atomic_write_json(pj, res)
    atomic_write_text(pm, markdown(res))
    return pj, pm


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m dadbench.bench", description=__doc__.split(
        "\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", help="smoke run on small sizes")
    g.add_argument("--tiny", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--out", default="results/bench", help="output folder")
    ap.add_argument("--threads", type=int, default=1, help="BLAS threads (pinned)")
    ap.add_argument("--only", default="abcdef", help="figures to run, e.g. 'acf'")
    ap.add_argument("--task", default=None, help="task for (a), (b), (c), (e), (f)")
    ap.add_argument("--cache", default=None, help="dataset cache folder")
    ap.add_argument("--e-threads", type=int, default=None,
                    help="BLAS threads of the end-to-end run (e); default --threads")
    ap.add_argument("--child-rss", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--merge", action="store_true",
                    help="keep the figures not in --only from the existing bench.json")
    ap.add_argument("--render", default=None, metavar="BENCH_JSON",
                    help="re-render bench.md (and its notes) from an existing bench.json")
    args = ap.parse_args(argv)
    if args.render:
        res = json.loads(Path(args.render).read_text())
        ours = {f"({k}) " for k in "abcdef"}
        res["notes"] = [n for n in res.get("notes", []) if n[:4] not in ours]
        res["notes"] += explain(res["figures"])
        write(res, Path(args.render).parent)
        print(markdown(res))
        return 0
    if args.child_rss:
        spec = json.loads(args.child_rss)
        print(json.dumps(_child_rss(spec["task"], spec["K"], spec["N"], spec["cache"],
                                    spec["n_features"])))
        return 0
    mode = "quick" if args.quick else "tiny" if args.tiny else "full"
    res = run_bench(mode=mode, out=args.out, threads=args.threads, only=args.only,
                    task_ref=args.task, cache=args.cache, e_threads=args.e_threads,
                    merge=args.merge,
                    progress=lambda s: print(s, file=sys.stderr, flush=True))
    print(markdown(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
