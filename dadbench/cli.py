"""The ``dadbench`` command line. It only parses arguments and calls the stages.

Every user error ends as one line ``dadbench: error: ...`` on stderr with exit code 2
(1 for a failed simulation), without a traceback unless ``--debug`` is given.
"""

from __future__ import annotations

import json
import shlex
import sys
import warnings
from pathlib import Path

import click

from dadbench.errors import DadbenchError


def _parse_value(text: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        low = text.lower()
        if low in ("true", "false"):
            return low == "true"
        if low in ("none", "null"):
            return None
        return text


def _parse_kv(pairs, option: str) -> dict:
    out = {}
    for p in pairs:
        if "=" not in p:
            raise DadbenchError(f"{option} {p!r} must look like name=value: write e.g. "
                                f"{option} alpha=0.01")
        k, v = p.split("=", 1)
        if not k.strip():
            raise DadbenchError(f"{option} {p!r} has no name before '=': write name=value")
        out[k.strip()] = _parse_value(v.strip())
    return out


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--debug", is_flag=True, help="Show full tracebacks on errors.")
@click.version_option(package_name="dadbench")
def cli(debug):
    """dadbench: benchmark multi-step prediction of learned dynamics models, with DaD."""


@cli.command("list")
@click.option("--json", "as_json", is_flag=True, help="Print as JSON.")
def list_cmd(as_json):
    """List tasks, learners and base regressors."""
    from dadbench.learners import available_learners
    from dadbench.model.regressors import BUILTIN_REGRESSORS
    from dadbench.tasks.task import discover_tasks, load_task

    tasks = {}
    for tid, path in discover_tasks().items():
        try:
            t = load_task(path).validate()
            tasks[tid] = {"description": t.spec.description, "state_dim": t.state_dim,
                          "channels": t.channel_names, "n_inputs": t.n_inputs,
                          "inputs": t.input_names, "source": t.source_text,
                          "policy": t.policy.type}
        except DadbenchError as exc:
            tasks[tid] = {"description": f"(invalid: {exc})", "state_dim": None,
                          "channels": [], "n_inputs": None, "inputs": [], "source": None,
                          "policy": None}
    learners = {n: c.description for n, c in available_learners().items()}
    bases = {n: d for n, (_, d) in BUILTIN_REGRESSORS.items()}
    bases["module:Class"] = "any scikit-learn regressor by import path"
    if as_json:
        click.echo(json.dumps({"tasks": tasks, "learners": learners, "bases": bases}, indent=2))
        return
    click.echo("Tasks:")
    for tid, t in tasks.items():
        click.echo(f"  {tid:<28} d={t['state_dim']!s:<3} {t['description']}")
        if t["channels"]:
            click.echo(f"  {'':<28}       channels: {', '.join(t['channels'])}")
        if t["n_inputs"]:
            click.echo(f"  {'':<28}       inputs (n_u={t['n_inputs']}, policy "
                       f"{t['policy']}): {', '.join(t['inputs'])}; source {t['source']}")
    click.echo("Learners:")
    for n, d in learners.items():
        click.echo(f"  {n:<28} {d}")
    click.echo("Base regressors (--base):")
    for n, d in bases.items():
        click.echo(f"  {n:<28} {d}")


_task_opt = click.option("--task", "-t", required=True,
                         help="Task id (pendulum-v0), name (pendulum) or path to a TOML file.")
_seed_opt = click.option("--seed", "-s", type=click.IntRange(min=0), default=0,
                         show_default=True, help="Seeds the dataset and the learner.")
_traj_opt = click.option("--trajectories", "-k", type=click.IntRange(min=3), default=None,
                         help="Override the task's trajectory count (quick runs).")
_iter_opt = click.option("--iterations", "-n", type=click.IntRange(min=0), default=None,
                         help="DaD iterations (learners that iterate).")
_base_opt = click.option("--base", "-b", default="rff", show_default=True,
                         help="Base regressor: rff, linear, or module:Class.")
_base_param_opt = click.option("--base-param", "base_param", multiple=True, metavar="NAME=VALUE",
                               help="Base regressor keyword argument (repeatable).")
_quiet_opt = click.option("--quiet", "-q", is_flag=True, help="No progress bars.")
#: One BLAS thread by default, as every sweep worker: faster on the 2-core development
#: machine (benchmarks/blas_speed.py; numbers in the README's Performance section).
_blas_opt = click.option("--blas-threads", type=click.IntRange(min=1), default=1,
                         show_default=True,
                         help="BLAS threads for each fit (1 is fastest on 2 cores, measured).")
_cache_opt = click.option("--cache-dir", type=click.Path(file_okay=False), default=None,
                          help="Dataset cache folder (default: $DADBENCH_CACHE or the user "
                               "cache dir).")


@cli.command()
@_task_opt
@_seed_opt
@_traj_opt
@click.option("--out", "-o", required=True, type=click.Path(dir_okay=False),
              help="Output .npz file; metadata goes to the .json beside it.")
def generate(task, seed, trajectories, out):
    """Generate a task's dataset (train/val/test, clean states and observations)."""
    from dadbench.data.dataset import save_dataset
    from dadbench.fileio import output_dir
    from dadbench.sim.simulate import generate as gen
    from dadbench.tasks.task import get_task

    t = get_task(task)
    with output_dir(Path(out).parent):  # fails before the long work; no empty folder left
        ds = gen(t, seed=seed, trajectories=trajectories)
        npz, side = save_dataset(ds, out)
    click.echo(f"wrote {npz} and {side}: {ds.shape[0]} trajectories x {ds.shape[1]} states x "
               f"{ds.shape[2]} channels, hash {ds.hash}")


def _fmt_table(rows: list[dict], cols: list[tuple[str, str, str]]) -> str:
    head = [c[1] for c in cols]
    body = [[format(r[k], f) if f else str(r[k]) for k, _, f in cols] for r in rows]
    widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
    line = "  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True))
    out = [line, "  ".join("-" * w for w in widths)]
    out += ["  ".join(v.ljust(w) for v, w in zip(b, widths, strict=True)) for b in body]
    return "\n".join(out)


RUN_COLUMNS = [("task", "task", ""), ("learner", "learner", ""), ("base", "base", ""),
               ("seed", "seed", ""), ("test_nrmse_pct", "test err %", ".3f"),
               ("single_step_nrmse_pct", "single-step %", ".3f"),
               ("relative_change_pct", "change %", "+.1f"),
               ("diverged_fraction", "diverged", ".2f"), ("wall_seconds", "wall s", ".1f")]


@cli.command()
@_task_opt
@click.option("--learner", "-l", required=True, help="Learner name (see 'dadbench list').")
@_seed_opt
@_traj_opt
@_iter_opt
@_base_opt
@_base_param_opt
@click.option("--param", "learner_param", multiple=True, metavar="NAME=VALUE",
              help="Learner keyword argument, e.g. horizon=3 (repeatable).")
@click.option("--out", "-o", "out_dir", type=click.Path(file_okay=False),
              default="results/runs", show_default=True, help="Folder for the run record.")
@_cache_opt
@click.option("--dataset", "dataset_path", type=click.Path(dir_okay=False), default=None,
              help="Run on this .npz dataset (as written by 'dadbench generate') instead of "
                   "generating one; it must match the task's channels.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as one JSON object.")
@_quiet_opt
@click.option("--rerun", "rerun_path", type=click.Path(dir_okay=False), default=None,
              metavar="PATH.rrd", help="Also write a rerun recording of the first test "
                                       "rollouts (learner, single-step baseline, DaD iterates).")
@_blas_opt
def run(task, learner, seed, trajectories, iterations, base, base_param, learner_param,
        out_dir, cache_dir, dataset_path, as_json, quiet, rerun_path, blas_threads):
    """Fit LEARNER on TASK and score multi-step prediction on held-out trajectories."""
    from dadbench.progress import TqdmProgress
    from dadbench.results.runner import run_experiment, summary_row

    # run_experiment checks every option and the --out folder before the long work
    rerun_hooks = _rerun_hooks(rerun_path)
    dataset = None
    if dataset_path is not None:
        from dadbench.data.dataset import load_dataset

        if trajectories is not None:
            raise DadbenchError("--trajectories cannot be combined with --dataset (the "
                                "dataset fixes the trajectories): drop one of them")
        dataset = load_dataset(dataset_path)
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=blas_threads):
        rec = run_experiment(
            task, learner, seed=seed, trajectories=trajectories, iterations=iterations,
            base=base, base_params=_parse_kv(base_param, "--base-param"),
            learner_params=_parse_kv(learner_param, "--param"), out_dir=out_dir,
            cache=cache_dir, progress=TqdmProgress(enabled=not quiet and not as_json),
            dataset=dataset, dataset_source=dataset_path, **rerun_hooks,
            command="dadbench " + " ".join(shlex.quote(a) for a in sys.argv[1:]))
    if rerun_path:
        click.echo(_rerun_finish(rerun_path, learner, rerun_hooks), err=as_json)
    row = summary_row(rec)
    if as_json:
        click.echo(json.dumps(row))
        return
    click.echo(_fmt_table([row], RUN_COLUMNS))
    click.echo(f"normalized multi-step RMSE on {rec['metrics']['test']['n_trajectories']} test "
               f"trajectories, scored against {rec['metrics']['scored_against']}")
    click.echo(f"record: {row['record']}")


def _preflight_cells(cells) -> None:
    """Check every distinct configuration of a sweep's cells (seeds aside) before any data
    is generated: a bad base or parameter fails the whole sweep at once, with exit 2."""
    from dadbench.results.runner import preflight
    from dadbench.tasks.task import get_task

    tasks, seen = {}, set()
    for c in cells:
        if c.task_ref not in tasks:
            tasks[c.task_ref] = get_task(c.task_ref)
        t = tasks[c.task_ref]
        key = (t.state_dim, c.learner, c.base, c.iterations, c.trajectories,
               json.dumps(c.base_params, sort_keys=True, default=str),
               json.dumps(c.learner_params, sort_keys=True, default=str))
        if key not in seen:
            seen.add(key)
            preflight(t, c.learner, seed=c.seed, trajectories=c.trajectories,
                      iterations=c.iterations, base=c.base, base_params=c.base_params,
                      learner_params=c.learner_params)


def _csv_list(text: str | None) -> list[str] | None:
    if text is None or text.strip().lower() in ("", "all"):
        return None
    return [p.strip() for p in text.split(",") if p.strip()]


@cli.command()
@click.option("--tasks", default=None, metavar="A,B",
              help="Comma-separated task ids/names/paths (default: every default task).")
@click.option("--learners", default=None, metavar="A,B",
              help="Comma-separated learners (default: every registered learner).")
@click.option("--bases", default=None, metavar="A,B",
              help="Comma-separated base regressors. Default: rff for every learner, plus "
                   "single-step and dad over ExtraTreesRegressor.")
@click.option("--seeds", default="5", show_default=True,
              help="Number of seeds (5 -> 0..4), a list (0,3,7) or a range (2-5).")
@_traj_opt
@click.option("--iterations", "-n", type=click.IntRange(min=0), default=None,
              help="Iterations of the learners that iterate.")
@click.option("--base-param", "base_param", multiple=True, metavar="NAME=VALUE",
              help="Base regressor keyword argument (repeatable; needs --bases).")
@click.option("--param", "learner_param", multiple=True, metavar="NAME=VALUE",
              help="Learner keyword argument, given to the learners that take it.")
@click.option("--executor", type=click.Choice(["local", "ray"]), default="local",
              show_default=True, help="Process pool here, or Ray tasks.")
@click.option("--address", default=None,
              help="Ray cluster address (default: start a local Ray instance).")
@click.option("--jobs", "-j", type=click.IntRange(min=1), default=None,
              help="Parallel cells (default: the number of CPUs).")
@_blas_opt
@click.option("--out", "-o", "out_dir", type=click.Path(file_okay=False),
              default="results/runs", show_default=True, help="Folder for the run records.")
@_cache_opt
@click.option("--dry-run", is_flag=True, help="List the cells and whether each is done.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@_quiet_opt
def sweep(tasks, learners, bases, seeds, trajectories, iterations, base_param, learner_param,
          executor, address, jobs, blas_threads, out_dir, cache_dir, dry_run, as_json, quiet):
    """Run a grid of task x learner x base x seed cells; finished cells are skipped."""
    from dadbench.progress import TqdmProgress
    from dadbench.results.sweep import (
        Grid,
        check_learner_params,
        default_grids,
        is_done,
        parse_seeds,
        plan,
        registered_learners,
        run_sweep,
    )

    seed_list = parse_seeds(seeds)
    task_list, learner_list = _csv_list(tasks), _csv_list(learners)
    bp, lp = _parse_kv(base_param, "--base-param"), _parse_kv(learner_param, "--param")
    if bp and bases is None:
        raise DadbenchError("--base-param needs --bases (the default sweep has several "
                            "base regressors): name the base, e.g. --bases rff")
    if lp:
        check_learner_params(learner_list or registered_learners(), lp)
    if bases is None:
        grids = default_grids(tasks=task_list, seeds=seed_list, trajectories=trajectories,
                              iterations=iterations, learners=learner_list)
        for g in grids:
            g.learner_params.update(lp)
    else:
        grids = [Grid(tasks=task_list, learners=learner_list, bases=_csv_list(bases) or ["rff"],
                      seeds=seed_list, trajectories=trajectories, iterations=iterations,
                      base_params=bp, learner_params=lp)]
    cells = plan(grids)
    if dry_run:
        rows = [{"cell": c.label, "hash": c.config_hash, "done": is_done(c, out_dir)}
                for c in cells]
        if as_json:
            click.echo(json.dumps(rows))
        else:
            for r in rows:
                click.echo(f"{'done' if r['done'] else 'todo'}  {r['cell']}  {r['hash']}")
            click.echo(f"{len(rows)} cells, {sum(r['done'] for r in rows)} done")
        return
    _preflight_cells(cells)  # a bad base / parameter is a usage error, before any work
    prog = TqdmProgress(enabled=not quiet and not as_json)
    res = run_sweep(cells, out_dir=out_dir, executor=executor, jobs=jobs,
                    blas_threads=blas_threads, address=address, cache=cache_dir,
                    command="dadbench " + " ".join(shlex.quote(a) for a in sys.argv[1:]),
                    progress=prog)
    if as_json:
        click.echo(json.dumps(res.as_dict()))
    else:
        click.echo(f"{res.cells} cells: {res.skipped} already done, {res.done} ran, "
                   f"{len(res.failed)} failed, in {res.seconds:.1f} s (datasets "
                   f"{res.datasets_seconds:.1f} s); records in {out_dir}")
        for f in res.failed:
            click.echo(f"failed: {f['cell']}: {f['error']}", err=True)
    if res.failed:
        sys.exit(1)


@cli.command()
@click.option("--runs", "runs_dir", type=click.Path(file_okay=False), default="results/runs",
              show_default=True, help="Folder with the run records.")
@click.option("--out", "-o", "out_dir", type=click.Path(file_okay=False), default="results",
              show_default=True, help="Folder for leaderboard.md, leaderboard.csv, figures/.")
@click.option("--no-figures", is_flag=True, help="Skip the PNG figures.")
@_quiet_opt
def leaderboard(runs_dir, out_dir, no_figures, quiet):
    """Aggregate run records into results/leaderboard.md, .csv and figures."""
    from dadbench.progress import TqdmProgress
    from dadbench.results.leaderboard import write_leaderboard

    if not Path(runs_dir).is_dir():
        raise DadbenchError(f"runs folder {runs_dir!r} does not exist: run 'dadbench sweep' "
                            "first or pass --runs")
    res = write_leaderboard(runs_dir, out_dir, figures=not no_figures,
                            command="dadbench " + " ".join(shlex.quote(a) for a in sys.argv[1:]),
                            progress=TqdmProgress(enabled=not quiet))
    click.echo(f"{res['records']} records -> {len(res['rows'])} rows: wrote {res['markdown']}, "
               f"{res['csv']} and {len(res['figures'])} figures")
    if res["dropped"]:
        click.echo(f"ignored {res['dropped']} record(s) of an older task spec", err=True)


def _check_rrd_path(path: str) -> Path:
    from dadbench.fileio import writable_dir

    p = Path(path)
    if p.suffix != ".rrd":
        raise DadbenchError(f"recording path {path!r} must end in .rrd: e.g. --out run.rrd")
    writable_dir(p.parent if str(p.parent) else Path("."))  # fail before the long work
    return p


def _rerun_hooks(rerun_path: str | None) -> dict:
    """``run_experiment`` hooks that keep what a recording needs (empty without --rerun)."""
    if not rerun_path:
        return {}
    from dadbench.viz.recording import FitCollector, IterationRecorder

    _check_rrd_path(rerun_path)
    return {"on_iteration": IterationRecorder(), "on_fitted": FitCollector()}


def _rerun_finish(path: str, label: str, hooks: dict, *, trajectories=None,
                  spawn: bool = False) -> str:
    from dadbench import viz

    got = hooks["on_fitted"].got
    fitted = viz.fitted_from_run(label, got["learner"], got["baseline"], hooks["on_iteration"])
    info = viz.record_models(path, got["task"], got["dataset"], fitted,
                             trajectories=trajectories, spawn=spawn)
    return _recording_line(info, "rerun recording:")


def _recording_line(info, lead: str) -> str:
    return (f"{lead} {info.path} ({info.bytes / 1e6:.2f} MB, test trajectories "
            f"{', '.join(map(str, info.trajectories))}; {', '.join(info.learners)}; "
            f"{info.seconds:.2f} s); open it with: rerun {info.path}")


def _int_list(values, option: str) -> list[int] | None:
    out = []
    for v in values:
        for part in str(v).split(","):
            if part.strip():
                try:
                    out.append(int(part))
                except ValueError:
                    raise DadbenchError(f"{option} {part!r} is not an integer: give test "
                                        "trajectory indices, e.g. 0,3") from None
    return out or None


@cli.command()
@_task_opt
@click.option("--learner", "-l", "learners", required=True, metavar="L[,L2...]",
              help="Learner name(s), comma-separated, e.g. single-step,dad.")
@_seed_opt
@_traj_opt
@_iter_opt
@_base_opt
@_base_param_opt
@click.option("--param", "learner_param", multiple=True, metavar="NAME=VALUE",
              help="Learner keyword argument for every learner (repeatable).")
@click.option("--trajectory", "-i", "trajectory", multiple=True, metavar="I[,J...]",
              help="Test trajectory index to record (repeatable; default: the first 3).")
@click.option("--out", "-o", required=True, type=click.Path(dir_okay=False),
              metavar="PATH.rrd", help="Recording file to write.")
@click.option("--spawn", is_flag=True, help="Open the rerun viewer on it (needs a display).")
@_cache_opt
@_quiet_opt
@_blas_opt
def record(task, learners, seed, trajectories, iterations, base, base_param, learner_param,
           trajectory, out, spawn, cache_dir, quiet, blas_threads):
    """Record true and predicted test rollouts of one or more learners to a rerun file."""
    from dadbench import viz
    from dadbench.progress import TqdmProgress
    from dadbench.results.runner import preflight, run_experiment
    from dadbench.tasks.task import get_task

    if Path(out).suffix != ".rrd":
        _check_rrd_path(out)  # the one-line error
    names = [n.strip() for n in learners.split(",") if n.strip()]
    if not names:
        raise DadbenchError("--learner is empty: name at least one learner, e.g. -l dad")
    chosen = _int_list(trajectory, "--trajectory")
    for name in names:  # every learner's options, before the first one is fit
        preflight(get_task(task), name, seed=seed, trajectories=trajectories,
                  iterations=iterations, base=base,
                  base_params=_parse_kv(base_param, "--base-param"),
                  learner_params=_parse_kv(learner_param, "--param"))
    if chosen:  # fail before the long work: the split's size follows from K alone
        import numpy as np

        from dadbench.data.dataset import make_splits

        t = get_task(task)
        K = int(trajectories or t.spec.simulation.trajectories)
        viz.pick_trajectories(len(make_splits(K, t.spec.split, np.random.default_rng(0))
                                  ["test"]), chosen)
    _check_rrd_path(out)  # creates the folder: after every other check
    from threadpoolctl import threadpool_limits

    fitted, got = [], viz.FitCollector()
    for name in names:
        recorder = viz.IterationRecorder()
        with threadpool_limits(limits=blas_threads):
            run_experiment(task, name, seed=seed, trajectories=trajectories,
                           iterations=iterations, base=base,
                           base_params=_parse_kv(base_param, "--base-param"),
                           learner_params=_parse_kv(learner_param, "--param"), out_dir=None,
                           cache=cache_dir, progress=TqdmProgress(enabled=not quiet),
                           on_iteration=recorder, on_fitted=got)
        est = got.got["learner"]
        fitted.append(viz.Fitted(name, est, recorder, getattr(est, "best_iteration_", None),
                                 list(getattr(est, "history_", []))))
    info = viz.record_models(out, got.got["task"], got.got["dataset"], fitted,
                             trajectories=chosen, spawn=spawn)
    click.echo(_recording_line(info, "wrote"))


def _showwarning(message, category, filename, lineno, file=None, line=None):
    print(f"dadbench: warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    warnings.showwarning = _showwarning
    try:
        cli.main(args=argv, prog_name="dadbench", standalone_mode=False)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except click.ClickException as exc:
        if debug:
            raise
        ctx = getattr(exc, "ctx", None)
        where = f" (see '{ctx.command_path} --help')" if ctx is not None else ""
        print(f"dadbench: error: {exc.format_message()}{where}", file=sys.stderr)
        sys.exit(exc.exit_code)
    except (click.exceptions.Abort, KeyboardInterrupt):
        print("dadbench: interrupted; finished records are kept", file=sys.stderr)
        sys.exit(130)
    except DadbenchError as exc:
        if debug:
            raise
        print(f"dadbench: error: {exc}", file=sys.stderr)
        sys.exit(exc.exit_code)
    except Exception as exc:
        if debug:
            raise
        print(f"dadbench: internal error: {type(exc).__name__}: {exc} (rerun with --debug "
              "for the traceback, and please report it)", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
