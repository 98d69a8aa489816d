"""Video at paper scale: the five video scenes' test error against their data volume.

    nice python -m benchmarks.video_scale --estimate           # the study's CPU time first
    nice python -m benchmarks.video_scale [--seeds 3] [-j 1] [--cells GLOB ...]
        [--out results/video_scale.md] [--cache DIR | --no-cache]
    python -m benchmarks.video_scale --quick --out /tmp/vs/video_scale.md   # smoke scale

The axes (issue 27): 20 and 60 episodes of every scene; on the flag and the pumpjack
also 120 episodes, 64 x 64 frames and a PCA keeping a 0.95 share of the training frames'
variance (against the bundled 16 components), as the full product of those axes. The
pumpjack is the periodic scene: its task file calls it "the most periodic scene" (one
crank at a slowly drifting speed), while the windfarm's three rotors turn at different
rates ("nearly periodic"). A cell is (scene, episodes, resolution, PCA) and runs for
seeds 0..n-1.

Learners: ``dad`` with RFF ridge and its default tuning; the single-step error is its
iterate 0, the same tuned fit as the ``single-step`` learner run alone (tested equal), so
it is not fit twice. The change is ``100 (dad - single-step) / single-step`` per seed,
with a 95 % Student-t interval over seeds.

Each dataset (scene, episodes, resolution, seed) is rendered once, through the dataset
cache; its PCA variants reuse its frames (:func:`dadbench.data.video.dataset_from_frames`)
and both learners fit the same data. Finished (cell, seed) runs are appended to
``<out>.jsonl``, so a rerun resumes; the Markdown (:mod:`benchmarks.video_scale_report`)
and the figure are rewritten after every dataset.
"""

from __future__ import annotations

import argparse
import fnmatch
import hashlib
import json
import os
import shlex
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, replace
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from benchmarks.video_calibrate import write_variant
from benchmarks.video_scale_report import estimate_table, figure, render
from dadbench.data.cache import load_or_generate
from dadbench.data.dataset import split_sizes
from dadbench.data.video import dataset_from_frames, fit_pca
from dadbench.errors import DadbenchError
from dadbench.results.records import git_commit
from dadbench.results.running.runner import run_experiment
from dadbench.sim.render import physics_episode, render_qpos
from dadbench.tasks.task import load_task
from dadbench.threads import pin_blas

SCENES = ("flag", "chain", "fire", "pumpjack", "windfarm")
#: the scenes with every axis: the flag and the most periodic scene (see the docstring)
DEEP = ("flag", "pumpjack")


@dataclass(frozen=True)
class Scale:
    """The study's axes and settings; :data:`FULL` is the study, :data:`QUICK` a smoke run."""

    name: str
    scenes: tuple[str, ...]
    deep: tuple[str, ...]
    episodes: tuple[int, ...]       # on every scene
    deep_episodes: tuple[int, ...]  # on the deep scenes as well
    resolutions: tuple[int, ...]    # the first on every scene, the others on the deep ones
    components: int                 # the bundled PCA
    variance: float                 # the other PCA: this share ...
    most: int                       # ... with at most this many components
    overrides: str = ""             # task-file overrides of every cell (video_calibrate)
    iterations: int | None = None   # dad's (None: its default)
    n_features: int | None = None   # RFF features (None: the default)
    probe_episodes: int = 8         # --estimate: the dataset its fit timing comes from
    probe_frames: int = 40          # --estimate: kept frames of its render slice
    seeds: int = 3                  # the study's seeds (the default of --seeds)

    @property
    def pcas(self) -> tuple[str, str]:
        return f"k{self.components}", f"v{self.variance:g}"

    @property
    def fingerprint(self) -> str:
        text = json.dumps(asdict(self), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:10]

    @property
    def base_params(self) -> dict | None:
        return None if self.n_features is None else {"n_features": self.n_features}


FULL = Scale("full", SCENES, DEEP, (20, 60), (120,), (32, 64), 16, 0.95, 128)
QUICK = Scale("quick", ("flag", "pumpjack"), ("flag",), (4,), (6,), (8, 16), 4, 0.95, 24,
              overrides="episodes.seconds=4;episodes.warmup=0.2;windows.steps=5",
              iterations=1, n_features=50, probe_episodes=4, probe_frames=10, seeds=1)
SCALES = {"full": FULL, "quick": QUICK}


@dataclass(frozen=True)
class Cell:
    scene: str
    episodes: int
    resolution: int
    pca: str

    @property
    def label(self) -> str:
        return f"{self.scene}/e{self.episodes}/{self.resolution}px/{self.pca}"

    @property
    def dataset(self) -> tuple[str, int, int]:
        return self.scene, self.episodes, self.resolution


def cells(scale: Scale) -> list[Cell]:
    """Every cell, the bundled-like ones (every scene, first resolution and PCA) first."""
    r0, p0 = scale.resolutions[0], scale.pcas[0]
    out = [Cell(s, e, r0, p0) for e in scale.episodes for s in scale.scenes]
    for s in scale.deep:
        for e in scale.episodes + scale.deep_episodes:
            for r in scale.resolutions:
                out += [Cell(s, e, r, p) for p in scale.pcas]
    seen = set()
    return [c for c in out if not (c in seen or seen.add(c))]


def select(scale: Scale, patterns: list[str] | None) -> list[Cell]:
    """The cells whose label matches one of the glob ``patterns`` (all without any)."""
    every = cells(scale)
    if not patterns:
        return every
    out = [c for c in every if any(fnmatch.fnmatchcase(c.label, p) for p in patterns)]
    if not out:
        raise DadbenchError(f"--cells {' '.join(patterns)} matches none of the "
                            f"{len(every)} cells (e.g. {every[0].label}): use "
                            "scene/eEPISODES/RESpx/PCA globs such as 'flag/e60/*'")
    return out


def overrides(scale: Scale, cell: Cell) -> str:
    """The task-file overrides (:func:`benchmarks.video_calibrate.apply`) of ``cell``."""
    r = cell.resolution
    parts = [scale.overrides, f"episodes.count={cell.episodes}", f"render.width={r}",
             f"render.height={r}"]
    if cell.pca == scale.pcas[0]:
        parts.append(f"pca.components={scale.components}")
    else:
        parts += [f"pca.components={scale.most}", f"pca.variance={scale.variance}"]
    return ";".join(p for p in parts if p)


def cell_task(scale: Scale, cell: Cell, folder: Path):
    """``cell``'s task, its file written into ``folder``."""
    slug = cell.label.replace("/", "_").replace(".", "")
    path = write_variant(cell.scene, overrides(scale, cell), Path(folder) / f"{slug}.toml",
                         id=f"{cell.scene}-scale-v0")
    return load_task(path).validate()


def run_dataset(scale: Scale, group: list[Cell], seed: int, folder: str,
                cache: str | None, use_cache: bool = True,
                commit: str | None = None) -> list[dict]:
    """Render one dataset (the cells of ``group`` share scene, episodes and resolution),
    derive its PCA variants from its frames and fit ``dad`` on each: one row per cell.
    ``commit``: the checkout's commit when the command started (before it wrote its
    results, which would make it look dirty)."""
    with pin_blas(1):
        base = cell_task(scale, replace(group[0], pca=scale.pcas[0]), Path(folder))
        t0, w0 = time.process_time(), time.perf_counter()
        ds, info = load_or_generate(base, seed=seed, cache=cache, use_cache=use_cache)
        data_cpu, data_wall = time.process_time() - t0, time.perf_counter() - w0
        path = info.get("cache_path")
        cache_mb = (os.path.getsize(path) / 1e6) if path and os.path.isfile(path) else None
        rows = []
        for cell in group:
            t0 = time.process_time()
            if cell.pca == scale.pcas[0]:
                task, data = base, ds
            else:
                task = cell_task(scale, cell, Path(folder))
                data = dataset_from_frames(task, ds.extra["video_frames"],
                                           ds.extra["video_qpos"], seed=seed)
            pca_cpu = time.process_time() - t0
            t0, w0 = time.process_time(), time.perf_counter()
            rec = run_experiment(task, "dad", seed=seed, dataset=data, out_dir=None,
                                 iterations=scale.iterations, base_params=scale.base_params)
            fit_cpu, fit_wall = time.process_time() - t0, time.perf_counter() - w0
            rows.append(row(scale, cell, seed, data, rec, cpu={
                "dataset": data_cpu, "pca": pca_cpu, "fit": fit_cpu},
                wall={"dataset": data_wall, "fit": fit_wall}, rendered=not info["cache_hit"],
                cache_mb=cache_mb, commit=commit))
    return rows


def row(scale: Scale, cell: Cell, seed: int, data, rec: dict, **extra) -> dict:
    """The JSONL line of one finished (cell, seed)."""
    m, video = rec["metrics"], rec.get("video", {})
    meta = data.meta
    return {"scale": scale.name, "fingerprint": scale.fingerprint, "cell": cell.label,
            **asdict(cell), "seed": int(seed),
            "kept_frames": int(meta["episodes"] * meta["frames_per_episode"]),
            "frames_per_episode": int(meta["frames_per_episode"]),
            "split_episodes": {n: len(v) for n, v in meta["episode_split"].items()},
            "windows": {n: int(len(v)) for n, v in data.splits.items()},
            "state_dim": int(data.states.shape[2]),
            "explained_variance": float(meta["explained_variance"]),
            "single-step": float(m["baseline"]["test"]["nrmse_pct"]),
            "dad": float(m["test"]["nrmse_pct"]), "baseline_source": m["baseline"]["source"],
            "dad_best_iteration": rec["learner"].get("best_iteration"),
            "dad_variant": rec["learner"].get("variant"),
            "pixel_rmse": {"single-step": video.get("baseline_pixel_rmse"),
                           "dad": video.get("pixel_rmse")},
            "mean_distance": video.get("mean_distance"),
            **extra}


# --- resuming --------------------------------------------------------------------------
def key(scale: Scale, label: str, seed: int) -> tuple[str, str, int]:
    return scale.fingerprint, label, int(seed)


def read_log(log: Path) -> dict:
    """The finished runs of ``log`` (JSONL), by :func:`key`."""
    done = {}
    if log.is_file():
        for line in log.read_text().splitlines():
            if line.strip():
                r = json.loads(line)
                done[(r["fingerprint"], r["cell"], int(r["seed"]))] = r
    return done


def append_log(log: Path, rows: list[dict]) -> None:
    with log.open("a") as f:
        for r in rows:
            f.write(json.dumps(r) + "\n")


def groups(todo: list[tuple[Cell, int]]) -> list[tuple[list[Cell], int]]:
    """``todo`` (cell, seed) pairs grouped by dataset (scene, episodes, resolution, seed)."""
    out: dict[tuple, list[Cell]] = {}
    for c, seed in todo:
        out.setdefault((c.dataset, seed), []).append(c)
    return [(cs, k[1]) for k, cs in out.items()]


# --- the CPU-time estimate -------------------------------------------------------------
def measure(scale: Scale, folder: Path, done: dict, cache: str | None,
            use_cache: bool = True) -> dict:
    """Measured rates: per scene MuJoCo steps and rendered frames per CPU second (one
    small render slice at each resolution it needs), SVD seconds per training row at each
    resolution, and ``dad``'s fit CPU seconds per window (from finished runs, else from
    one small dataset)."""
    with pin_blas(1):
        rates = {}
        for scene in scale.scenes:
            res = scale.resolutions if scene in scale.deep else scale.resolutions[:1]
            entry = {"frames_per_cpu_s": {}}
            qpos = None
            for r in res:
                t = cell_task(scale, Cell(scene, min(scale.episodes), r, scale.pcas[0]),
                              folder)
                if qpos is None:
                    s, n = t.spec, scale.probe_frames
                    steps = (round(s.episodes.warmup * s.frames.fps) + n * s.frames.keep) \
                        * t.substeps
                    t0 = time.process_time()
                    qpos = physics_episode(t, t.model, 0, n, seed=0)
                    entry["steps_per_cpu_s"] = steps / (time.process_time() - t0)
                    entry["nq"], entry["substeps"] = int(t.model.nq), int(t.substeps)
                render_qpos(t, qpos[:2])  # the GL context and scene, made once per dataset
                t0 = time.process_time()
                render_qpos(t, qpos)
                entry["frames_per_cpu_s"][str(r)] = len(qpos) / (time.process_time() - t0)
            rates[scene] = entry
        svd = {}
        for r in scale.resolutions:
            n = r * r  # rows: the cost per row holds for n >= pixels
            X = np.random.default_rng(0).random((n, r * r))
            t0 = time.process_time()
            fit_pca(X, min(scale.most, r * r))
            svd[str(r)] = (time.process_time() - t0) / n
        fits = [d["cpu"]["fit"] / sum(d["windows"].values()) for d in done.values()
                if d["fingerprint"] == scale.fingerprint]
        if fits:
            fit = {"source": f"median of {len(fits)} finished runs",
                   "cpu_s_per_window": float(np.median(fits))}
        else:
            probe = Cell(scale.scenes[0], scale.probe_episodes, scale.resolutions[0],
                         scale.pcas[0])
            t = cell_task(scale, probe, folder)
            ds, _ = load_or_generate(t, seed=0, cache=cache, use_cache=use_cache)
            t0 = time.process_time()
            run_experiment(t, "dad", seed=0, dataset=ds, out_dir=None,
                           iterations=scale.iterations, base_params=scale.base_params)
            fit = {"source": f"one {probe.label} dataset (seed 0, {ds.shape[0]} windows)",
                   "cpu_s_per_window": (time.process_time() - t0) / ds.shape[0]}
    return {"scenes": rates, "svd_cpu_s_per_row": svd, "fit": fit}


def estimate(scale: Scale, selected: list[Cell], seeds: int, rates: dict,
             folder: Path) -> dict:
    """The CPU seconds of ``selected`` x ``seeds`` from the measured ``rates``: per
    dataset its render (steps + frames), PCA (SVD of the training frames) and fits."""
    out = []
    by: dict[tuple, list[Cell]] = {}
    for c in selected:
        by.setdefault(c.dataset, []).append(c)
    for (scene, E, r), cs in by.items():
        t = cell_task(scale, cs[0], folder)
        s, sc = t.spec, rates["scenes"][scene]
        N, w = s.frames_per_episode, s.windows_per_episode
        steps = E * (round(s.episodes.warmup * s.frames.fps) + N * s.frames.keep) \
            * sc["substeps"]
        render = steps / sc["steps_per_cpu_s"] + E * N / sc["frames_per_cpu_s"][str(r)]
        n_train = split_sizes(E, s.split)["train"] * N
        pca = rates["svd_cpu_s_per_row"][str(r)] * n_train
        fit = rates["fit"]["cpu_s_per_window"] * E * w
        px = r * r * (3 if s.render.color == "rgb" else 1)
        cache_mb = E * N * (px + 8 * sc["nq"]) / 1e6
        per_seed = render + len(cs) * (pca + fit)
        out.append({"scene": scene, "episodes": E, "resolution": r, "cells": len(cs),
                    "kept_frames": E * N, "render_cpu_s": render, "pca_cpu_s": pca,
                    "fit_cpu_s": fit, "cache_mb": cache_mb, "seeds": seeds,
                    "cpu_s": per_seed * seeds})
    total = sum(d["cpu_s"] for d in out)
    return {"datasets": out, "total_cpu_s": total, "cells": len(selected), "seeds": seeds}


def print_estimate(est: dict, rates: dict, file=None) -> None:
    file = file or sys.stdout
    print("\n".join(estimate_table(est)), file=file)
    for scene, sc in rates["scenes"].items():
        fr = ", ".join(f"{k} px {v:.0f}" for k, v in sc["frames_per_cpu_s"].items())
        print(f"rates {scene}: {sc['steps_per_cpu_s']:.0f} MuJoCo steps / CPU s; frames / "
              f"CPU s: {fr}", file=file)
    print(f"fit: {rates['fit']['cpu_s_per_window']:.3f} CPU s per window "
          f"({rates['fit']['source']})", file=file)
    t = est["total_cpu_s"]
    print(f"total: {t:.0f} CPU s = {t / 3600:.1f} CPU h for {est['cells']} cells x "
          f"{est['seeds']} seeds (about {t / 7200:.1f} h wall with -j 2 on 2 free cores)",
          file=file)


# --- the command -----------------------------------------------------------------------
def publish(scale: Scale, done: dict, selected: list[Cell], args, out: Path) -> None:
    order = {c.label: i for i, c in enumerate(cells(scale))}
    rows = sorted((r for r in done.values() if r["fingerprint"] == scale.fingerprint
                   and r["cell"] in order), key=lambda r: (order[r["cell"]], r["seed"]))
    missing = [(c.label, s) for c in selected for s in range(args.seeds)
               if key(scale, c.label, s) not in done]
    est_path = out.with_suffix(".estimate.json")
    est = json.loads(est_path.read_text()) if est_path.is_file() else None
    if est is not None and est.get("fingerprint") != scale.fingerprint:
        est = None
    fig = out.parent / "figures" / "video_scale.png"
    fig.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(render(rows, scale, command=args.command, seeds=args.seeds,
                          missing=missing, total=len(cells(scale)) * scale.seeds,
                          estimate=est, figure_path=os.path.relpath(fig, out.parent)))
    figure(rows, scale, fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=None,
                    help="seeds 0..N-1 (default: the study's 3; --quick: 1)")
    ap.add_argument("-j", "--jobs", type=int, default=1, help="datasets run in parallel")
    ap.add_argument("--cells", nargs="+", metavar="GLOB",
                    help="only these cells, e.g. 'flag/e60/32px/k16' or 'pumpjack/*'")
    ap.add_argument("--quick", action="store_true",
                    help="the smoke scale: tiny frames and episodes, dad with 1 iteration")
    ap.add_argument("--estimate", action="store_true",
                    help="print the CPU seconds of the selected cells x seeds, run nothing")
    ap.add_argument("--out", default=None, help="default: results/video_scale.md "
                    "(--quick: video_scale.md in the system's temporary folder)")
    ap.add_argument("--cache", default=None, help="dataset cache folder (default: dadbench's)")
    ap.add_argument("--no-cache", action="store_true", help="render without the cache")
    args = ap.parse_args(argv)
    args.command = "python -m benchmarks.video_scale " + shlex.join(
        sys.argv[1:] if argv is None else list(argv))
    scale = QUICK if args.quick else FULL
    commit = git_commit()  # before this command writes its results
    args.seeds = scale.seeds if args.seeds is None else args.seeds
    try:
        if args.seeds < 1 or args.jobs < 1:
            raise DadbenchError("--seeds and -j must be at least 1: pass e.g. --seeds 3 -j 1")
        selected = select(scale, args.cells)
        out = Path(args.out or (Path(tempfile.gettempdir()) / "video_scale.md" if args.quick
                                else "results/video_scale.md"))
        out.parent.mkdir(parents=True, exist_ok=True)
        log = out.with_suffix(".jsonl")
        done = read_log(log)
        with tempfile.TemporaryDirectory() as tmp:
            if args.estimate:
                rates = measure(scale, Path(tmp), done, args.cache, not args.no_cache)
                est = estimate(scale, selected, args.seeds, rates, Path(tmp))
                print_estimate(est, rates)
                body = {"fingerprint": scale.fingerprint, "scale": scale.name,
                        "command": args.command, "commit": commit,
                        "load_average": os.getloadavg()[0], "rates": rates, **est}
                out.with_suffix(".estimate.json").write_text(json.dumps(body, indent=1) + "\n")
                return 0
            todo = [(c, s) for c in selected for s in range(args.seeds)
                    if key(scale, c.label, s) not in done]
            work = groups(todo)
            print(f"{len(todo)} (cell, seed) runs in {len(work)} datasets; "
                  f"{len(selected) * args.seeds - len(todo)} done already", flush=True)
            jobs = [(scale, g, seed, tmp, args.cache, not args.no_cache, commit)
                    for g, seed in work]

            def finished(rows: list[dict]) -> None:
                append_log(log, rows)
                for r in rows:
                    done[key(scale, r["cell"], r["seed"])] = r
                    print(f"{r['cell']} seed {r['seed']}: single-step {r['single-step']:.1f} "
                          f"dad {r['dad']:.1f} ({r['cpu']['fit']:.0f} CPU s fit)", flush=True)
                publish(scale, done, selected, args, out)

            if args.jobs == 1 or len(jobs) < 2:
                for j in jobs:
                    finished(run_dataset(*j))
            else:
                with ProcessPoolExecutor(min(args.jobs, len(jobs)),
                                         mp_context=get_context("spawn")) as pool:
                    for f in as_completed([pool.submit(run_dataset, *j) for j in jobs]):
                        finished(f.result())
            if not todo:
                publish(scale, done, selected, args, out)
    except DadbenchError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
