"""(a) One DaD iteration against a roofline built from this machine's own rates."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import TARGETS
from .common import best_of, clock, dataset, make_dad, timed, tuned_params
from .rates import BOUND_KERNELS, BOUND_RATES, RateProbe


def iteration_bound(rates: dict[str, float], rows: dict[str, int], p: int, d_in: int,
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


def roofline_figure(task, *, K: int, N: int, repeats: int, cache, n_features=None,
                    rate_repeats: int = 5) -> dict[str, Any]:
    """Time per DaD iteration (default configuration) against a roofline bound."""
    from dadbench.learners.dad import dad_pairs, dad_terms
    from dadbench.model.dynamics import make_targets
    from dadbench.model.regressors import GRAM_CHUNK

    train, val = dataset(task, K, cache)
    params = tuned_params(train, val, n_features)
    est = make_dad(0, params).fit(train, val)
    model, reg = est.model_, est.model_.regressor
    cfg = {k: getattr(est, k) for k in ("starts", "stride", "horizon")}
    p, d = reg.n_features_out_, train.shape[2]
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
    probe = RateProbe(p, GRAM_CHUNK)
    per_iter, per_iter_wall, paired, samples = np.inf, np.inf, np.inf, []
    for _ in range(max(1, repeats)):
        spans: list[tuple[tuple[float, float], tuple[float, float]]] = []
        probes: list[dict[str, float]] = []

        def hook(it, model, spans=spans, probes=probes):
            before = clock()
            probes.append(probe.sample(kernels=BOUND_KERNELS))
            spans.append((before, clock()))

        make_dad(N, params).fit(train, val, on_iteration=hook)
        cpu = np.array([spans[i][0][1] - spans[i - 1][1][1] for i in range(1, len(spans))])
        wall = np.array([spans[i][0][0] - spans[i - 1][1][0] for i in range(1, len(spans))])
        ratios = []
        for i in range(1, len(spans)):
            r = {k: 0.5 * (probes[i - 1][k] + probes[i][k]) for k in BOUND_RATES}
            ratios.append(cpu[i - 1] / sum(iteration_bound(r, rows, p, d_in, d).values()))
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
            out.append(timed(fn)[2])
    fusion = {"fused_cpu_s": float(np.median(fused_t)),
              "unfused_cpu_s": float(np.median(unfused_t)),
              "unfused_over_fused": float(np.median(np.array(unfused_t) / np.array(fused_t))),
              "pairs": len(fused_t)}
    stages = {
        "rollout_and_gram (fused, the default; median of the pairs)": fusion["fused_cpu_s"],
        "unfused: rollout, pairs, features and Gram (median of the pairs)":
            fusion["unfused_cpu_s"],
        "solve": best_of(lambda: reg.solve(reg.gram_, reg.moment_, reg.n_samples_),
                         repeats)["cpu"],
        "validation_and_train_error": best_of(lambda: (model.simulate(train),
                                                       model.simulate(val)), repeats)["cpu"],
        "gram_only (syrk of prebuilt blocks)": best_of(gram_only, repeats)["cpu"],
    }
    blocks.clear()  # about 100 MB at the full size
    rates = probe.sample(rate_repeats)  # the same kernels, at their best
    bound_parts = iteration_bound(rates, rows, p, d_in, d)
    bound = sum(bound_parts.values())
    spread = {k: [float(min(x[k] for x in samples)), float(max(x[k] for x in samples))]
              for k in BOUND_RATES}
    return {
        "task": task.id, "trajectories": int(K), "iterations_timed": int(N),
        "dad_config": cfg, "features": int(p), "state_dim": int(d), "rows": rows,
        "per_iteration_cpu_s": per_iter, "per_iteration_wall_s": per_iter_wall,
        "stages_cpu_s": stages, "fusion": fusion, "rates": rates,
        "bound_parts_s": bound_parts,
        "bound_s": bound, "ratio_unpaired": per_iter / bound,
        "ratio": paired, "probe_rate_range": spread, "probes": len(samples),
        "target": TARGETS["roofline"], "met": bool(paired <= 1.3),
    }
