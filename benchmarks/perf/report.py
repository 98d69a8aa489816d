"""``bench.md``: the results table, one section per figure, and the prose notes
(:func:`explain`) computed from the measured numbers.

Rendering reads only ``bench.json``'s content, so ``python -m benchmarks.perf --render
results/bench/bench.json`` re-renders any earlier run.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from . import target
from .machine_rates import REFERENCE, REFERENCE_SOURCE, short
from .sweep_records import measures_this_grid
from .sweep_records import note as records_note
from .sweep_records import row_text as records_row
from .sweep_records import section as records_section


def pct(x) -> str:
    return "-" if x is None else f"{100 * x:+.1f} %"


def fmt(x, spec=".3g"):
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
        "Every figure is a ratio of two timings from one run, or a time. Single-threaded "
        "compute is timed in process CPU time; generation and the end-to-end run in wall "
        "time.", "",
        "Beside each figure, the machine's rates measured in the same process just before "
        "and after it (mean of the two; `benchmarks/perf/machine_rates.py`): the Gram "
        "update's syrk at 1001 features, float32 cos and sin, raw `mj_step` of cartpole on "
        "one thread. A time target is judged on the wall time (the headline) and on that "
        "time at the reference rates (wall x rate measured / reference rate): "
        + short({f"{k}_per_s": v for k, v in REFERENCE.items()})
        + f", from {REFERENCE_SOURCE}. A slower machine then shows as slower, not as a "
        "regression. Figure (c), incremental against a home-made refit at K = 100, is "
        "retired in favour of (k), against the authors' own loop (issue 31): at that K its "
        "cost was fixed overheads, not the refit.", "",
        "| # | measurement | result | rates beside it | at the reference rates | target | "
        "met |", "|---|---|---|---|---|---|---|",
    ]
    F = res["figures"]

    def row(k, what, result):
        f = F.get(k)
        if f is None:
            if k != "c":  # retired: no row unless an earlier run measured it
                lines.append(f"| {k} | {what} | not run | - | - | {target(k)} | - |")
            return
        rates = (short(f["machine_rates"]["mean"]) if f.get("machine_rates")
                 else "not probed (measured before issue 31)")
        if "error" in f:
            lines.append(f"| {k} | {what} | error: {f['error']} | {rates} | - | {target(k)} "
                         "| no |")
            return
        met, norm = ("yes" if f["met"] else "**no**"), f.get("normalised") or {}
        if k == "c":
            met = "retired: see (k)"
        if norm.get("kind") == "time" and norm.get("seconds") is not None:
            at_ref = f"**{norm['seconds']:.1f} s** ({norm['how']})"
            met += f" (wall); {'yes' if norm['met'] else '**no**'} at the reference rates"
        else:
            at_ref = norm.get("kind", "-")
        lines.append(f"| {k} | {what} | {result(f)} | {rates} | {at_ref} | {target(k)} | "
                     f"{met} |")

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
        f"**{fmt(f['ratio_at_N'], '.1f')}x** at N={f['iterations']} "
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
        f"**{pct(f.get('quadratic_share_at_max_K'))}** of the time at the largest K; "
        f"log-log exponent {fmt(f['loglog_exponent'], '.2f')} (a {f['linear_fit']['intercept_s']:.3f}"
        " s constant)"))
    if "g" in F:  # video rendering, run on its own (--only g)
        row("g", "video frames vs bare mujoco.Renderer", lambda f: (
            f"**{f['ratio']:.2f}x** the bare loop's rate ({f['ours_frames_per_s']:.0f} against "
            f"{f['bare_frames_per_s']:.0f} frames/s, {f['task']} {f['size']})"))
    if "h" in F:  # run on its own (--only h)
        row("h", "default sweep, projected", lambda f: (
            f"**{f['projected_wall_2_cores_s'] / 60:.1f} min** wall on 2 cores: "
            f"{f['projected_cell_seconds']:.0f} cell-seconds against the committed "
            f"{f['committed_cell_seconds']:.0f} (**{fmt(f['speedup'], '.2f')}x**; from "
            f"{f['task']} seed {f['seed']}'s cells run now)"))
    if "i" in F:  # run on its own (--only i)
        row("i", "BPTT objective, fast vs plain", lambda f: "; ".join(
            f"{tid}: **{v['speedup_median']:.2f}x** (d = {v['state_dim']}, relative "
            f"difference {v['grad_rel_diff']:.1g})" for tid, v in f["tasks"].items()))
    if "j" in F:  # run on its own (--only j)
        row("j", "one control evaluation (`run --control`)", lambda f: "; ".join(
            f"{tid}: **{v['cold']['wall_s']:.1f} s** wall ({v['method']}; "
            f"{v['warm']['wall_s']:.1f} s with the oracle memoised)"
            for tid, v in f["tasks"].items()))
    if "k" in F:  # run on its own (--only k)
        row("k", "the authors' released loop vs dadbench", lambda f: (
            f"released {f['arms']['released']['cpu_s']:.1f} s CPU, test "
            f"{f['arms']['released']['test_nrmse_pct']:.2f} %; dad-paper "
            f"**{f['arms']['dad-paper']['released_cpu_over_this']:.2f}x** faster, test "
            f"{f['arms']['dad-paper']['test_nrmse_pct']:.2f} %; dad "
            f"{f['arms']['dad']['released_cpu_over_this']:.2f}x, test "
            f"{f['arms']['dad']['test_nrmse_pct']:.2f} % ({f['task']}, K={f['trajectories']}"
            f", N={f['iterations']})"))
    if "l" in F:  # run on its own (--only l)
        row("l", "default sweep, measured", lambda f: (
            f"**{f['wall_s'] / 60:.1f} min** wall on 2 workers for {f['cells']} cells "
            f"(cells' span {fmt((f.get('cells_seconds') or 0) / 60 or None, '.1f')} min, "
            f"datasets {f['datasets_seconds']:.0f} s); {f['cell_seconds']:.0f} cell-seconds "
            f"against the issue's {f['issue_cell_seconds']:.0f} "
            f"(**{fmt(f['speedup_vs_issue'], '.2f')}x**); metrics identical to the committed "
            f"record in {f['compared_with_committed'] - len(f['metrics_differing'])} of "
            f"{f['compared_with_committed']} cells"))
    if "n" in F:  # run on its own (--only n)
        row("n", "Ray, 2 workers vs 1", lambda f: (
            f"**{f['ray2_cells_speedup_vs_ray1']:.3f}x** over the cells' span, "
            f"{f['ray2_speedup_vs_ray1']:.3f}x end to end; Ray(2) "
            f"{f['ray2_cells_vs_local2']:.2f}x the local pool over the span "
            f"({f['ray2_vs_local2']:.2f}x end to end); fixed cost per sweep "
            f"{f['fixed_cost_s']['ray-2']:.1f} s against the pool's "
            f"{f['fixed_cost_s']['local-2']:.1f} s ({f['cells']} cells, records identical: "
            f"{f['records_identical']})"))
    if "o" in F:  # read from the committed records; (l), when run, is the headline
        row("o", "default sweep, from the records", lambda f: (
            (f"(l)'s measured {F['l']['wall_s'] / 60:.1f} min is the headline; "
             if "l" in F and "error" not in F["l"] and measures_this_grid(F["l"], f)
             else "") + records_row(f)))
    if "m" in F:  # run on its own (--only m)
        row("m", "where a sweep cell's time goes", lambda f: "; ".join(
            f"{c['cell'].split('/', 1)[1].rsplit('/', 1)[0]} {c['cpu_s']:.0f} s: "
            f"**{100 * c['top'][0]['share']:.0f} %** in `{c['top'][0]['function']}`"
            for c in f["cells"]))
    lines.append("")
    if "k" in F and "error" not in F["k"]:
        f = F["k"]
        lines += [f"## (k) The authors' released loop against dadbench ({f['task']}, "
                  f"K={f['trajectories']}, N={f['iterations']}, base {f['base_params']})", "",
                  "| fit | CPU s | wall s | released CPU / this | test % | single-step test % "
                  "| best iterate (run) | rows of the last refit | pairs seen |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for name, a in f["arms"].items():
            lines.append(
                f"| {name}{' (' + a['variant'] + ')' if a.get('variant') else ''} | "
                f"{a['cpu_s']:.1f} | {a['wall_s']:.1f} | "
                f"{fmt(a.get('released_cpu_over_this'), '.2f')} | {a['test_nrmse_pct']:.3f} | "
                f"{a['single_step_test_nrmse_pct']:.3f} | {a['best_iteration']} "
                f"({a['iterations_run']}) | {a['refit_rows'][-1]} | {a['pairs_seen']} |")
        lines.append("")
    if "l" in F and "error" not in F["l"]:
        f = F["l"]
        lines += [f"## (l) The default sweep, measured ({', '.join(f['tasks'])}; "
                  f"{f['source']})", "",
                  f"Wall {f['wall_s']:.0f} s; {f['cell_seconds']:.0f} cell-seconds, "
                  f"{fmt(f['parallel_efficiency'], '.2f')} of 2 workers' time busy. "
                  "Committed cell-seconds were timed under other loads of the shared "
                  "machine.", "",
                  "| learner (base) | cells | cell-seconds now | committed | ratio |",
                  "|---|---|---|---|---|"]
        for name, r in f["per_learner"].items():
            c = r["committed_cell_seconds"]
            lines.append(f"| {name} | {r['cells']} | {r['cell_seconds']:.0f} | {c:.0f} | "
                         f"{fmt(c / r['cell_seconds'] if r['cell_seconds'] else None, '.2f')}"
                         " |")
        if f["metrics_differing"]:
            lines += ["", "Metrics differing from the committed record: "
                      + ", ".join(f["metrics_differing"])]
        lines.append("")
    if "o" in F and "error" not in F["o"]:
        lines += records_section(F["o"])
    if "m" in F and "error" not in F["m"]:
        f = F["m"]
        lines += [f"## (m) Where a sweep cell's time goes ({f['task']}, seed {f['seed']}; "
                  "cProfile, own time)", "",
                  "| cell | CPU s | function | calls | own s | share |",
                  "|---|---|---|---|---|---|"]
        for c in f["cells"]:
            for i, t in enumerate(c["top"]):
                lines.append(f"| {c['cell'] if i == 0 else ''} | "
                             f"{format(c['cpu_s'], '.1f') if i == 0 else ''} | "
                             f"`{t['function']}` | {t['calls']} | {t['tottime_s']:.1f} | "
                             f"{fmt(None if t['share'] is None else 100 * t['share'], '.0f')} % |")
        lines.append("")
    if "h" in F and "error" not in F["h"]:
        f = F["h"]
        lines += ["## (h) The default sweep's cells of one dataset, run now", "",
                  f"Load average {f['loadavg_start']} at start, {f['loadavg_end']} at end. "
                  "A cell's ratio scales its learner's committed cell-seconds.", "",
                  "| cell | CPU s now | committed wall s | ratio | tuning shared | "
                  "metrics identical |", "|---|---|---|---|---|---|"]
        for r in f["cells"]:
            cw = r["committed_wall_s"]
            lines.append(f"| {r['cell']} | {r['cpu_s']:.1f} | {fmt(cw, '.1f')} | "
                         f"{fmt(r['cpu_s'] / cw if cw else None, '.2f')} | "
                         f"{r['tuning_shared']} | {r['metrics_identical']} |")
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
        lines += ["## (c) Cumulative DaD time against N (retired in favour of (k))", "",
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
                    f"{fmt(x.get('raw_batch_steps_per_s'))} | "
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


def incremental_ceiling(c: dict[str, Any]) -> str:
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
            row_ratio = (c["refit_rows_processed_total"]
                         / max(1, c["incremental_rows_processed_total"]))
            notes.append(
                "(c) Retired in favour of (k), the authors' own loop (issue 31); kept from "
                f"an earlier run. The ratio grows linearly with N, by {slope:.2f} per iteration: refitting "
                "processes the whole aggregate (iterate 0 plus every iteration's pairs) each "
                f"time, {c['refit_rows_processed_total']} rows over N={c['iterations']} "
                f"against {c['incremental_rows_processed_total']} incrementally. Both pay the "
                "same rollout, evaluation and solve every iteration, which caps the ratio "
                "below the row ratio "
                f"({row_ratio:.1f}x);"
                f" on the fitted line the ratio reaches 10x at N = {n10:.0f}."
                f"{incremental_ceiling(c)}"
                f" Iterates agree to {c['final_coef_rel_diff']:.1e} (relative, weights). The "
                "reference code's 200k-row cap is not reached at this size "
                f"({c['aggregate_rows'][-1]} rows at N={c['iterations']}); at the default "
                f"K=1000 the aggregate passes it after {cap_it} iterations, and refitting "
                "then discards data.")
    k = F.get("k")
    if k and "error" not in k:
        r, p, d = (k["arms"][n] for n in ("released", "dad-paper", "dad"))
        notes.append(
            f"(k) The released loop refits from scratch every iteration on at most "
            f"{k['released_cap']} rows ({r['refit_rows'][-1]} of the {r['pairs_seen']} it "
            f"aggregated by N={k['iterations']}): {r['cpu_s']:.1f} s CPU against "
            f"{p['cpu_s']:.1f} s for dadbench's incremental dad-paper, which keeps all "
            f"{p['pairs_seen']} rows ({p['released_cpu_over_this']:.2f}x), and "
            f"{d['cpu_s']:.1f} s for dad, which also runs its restart variants "
            f"({d['released_cpu_over_this']:.2f}x). Test error {r['test_nrmse_pct']:.2f} % "
            f"(released), {p['test_nrmse_pct']:.2f} % (dad-paper), {d['test_nrmse_pct']:.2f} %"
            f" (dad, variant {d['variant']}); single-step {r['single_step_test_nrmse_pct']:.2f}"
            " %.")
    notes += _sweep_notes(F)
    if F.get("o") and "error" not in F["o"]:
        notes.append(records_note(F["o"], F.get("l")))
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
            f"quadratic fit is {pct(f.get('quadratic_share_at_max_K'))} of the time at "
            f"K={big['K']} (criterion: R2 >= 0.98 and at most 10 %). The constant part (the "
            f"(p, p) Cholesky solve, per-call overhead) is {lf['intercept_s']:.3f} s, "
            f"{100 * lf['intercept_s'] / big['per_iteration_cpu_s']:.1f} % of an iteration at "
            f"K={big['K']}; it is why the log-log exponent of the total, "
            f"{fmt(f['loglog_exponent'], '.2f')}, is below 1, and it is not a departure from "
            "linearity.")
    return notes


def _sweep_notes(F: dict[str, Any]) -> list[str]:
    """(l) why the sweep takes what it takes, with (m)'s profile and the rejected levers."""
    sw, pr = F.get("l"), F.get("m")
    if not sw or "error" in sw:
        return []
    per = sw["per_learner"]
    total = sw["cell_seconds"] or 1.0
    head = ", ".join(f"{k} {v['cell_seconds']:.0f} ({100 * v['cell_seconds'] / total:.0f} %)"
                     for k, v in list(per.items())[:4])
    note = (f"(l) {sw['cells']} cells took {sw['wall_s'] / 60:.1f} min on 2 workers "
            f"({'met' if sw['met'] else 'missed'}: target 20 min): {total:.0f} cell-seconds, "
            f"{sw['issue_cell_seconds'] / total:.2f}x fewer than the issue's "
            f"{sw['issue_cell_seconds']:.0f}, and 2 workers busy "
            f"{100 * (sw['parallel_efficiency'] or 0):.0f} % of the time. Largest: {head}.")
    if pr and "error" not in pr:
        note += " Profile (m): " + "; ".join(
            f"{c['cell'].split('/', 1)[1].rsplit('/', 1)[0]} spends "
            f"{100 * c['top'][0]['share']:.0f} % in `{c['top'][0]['function']}`"
            for c in pr["cells"]) + "."
    rows = sw.get("tree_cap")
    if rows:
        worst = max(rows, key=lambda r: r["change"])
        fast = [r["old_wall_s"] / r["new_wall_s"] for r in rows]
        note += (f" Capping tree DaD's aggregate lower (results/bench/tree_aggregate_cap.md) "
                 f"made its cells {min(fast):.1f}-{max(fast):.1f}x faster but raised test "
                 f"error by up to {worst['change']:+.1f} points ({worst['task']}): rejected.")
    return [note]
