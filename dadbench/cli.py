"""The ``dadbench`` command line: each command parses its options and calls the library.

Every user error ends as one line ``dadbench: error: ...`` on stderr with exit code 2
(1 for a failed simulation), without a traceback unless ``--debug`` is given. Commands
import their stage when they run, so ``dadbench --help`` and ``dadbench list`` start fast.
"""

from __future__ import annotations

import json
import shlex
import sys
import warnings
from functools import reduce
from pathlib import Path

import click

from dadbench import cli_types as ct
from dadbench.errors import DadbenchError
from dadbench.paths import RESULTS_DIR, SCRATCH_RUNS_DIR


def _command_line() -> str:
    """The invocation as a shell command (for records and the leaderboard's header)."""
    return "dadbench " + " ".join(shlex.quote(a) for a in sys.argv[1:])


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--debug", is_flag=True, help="Show full tracebacks on errors.")
@click.version_option(package_name="dadbench")
def cli(debug):
    """dadbench: benchmark multi-step prediction of learned dynamics models, with DaD."""


@cli.command("list")
@click.option("--json", "as_json", is_flag=True, help="Print as JSON.")
@click.option("--task", "-t", "task_files", multiple=True, metavar="FILE.toml",
              help="Also list this task file (repeatable), with its sampling and spec hash.")
@click.option("--hash", "dataset_hash", is_flag=True,
              help="With --task: also generate each file's seed-0 dataset (or read it from "
                   "the cache) and print its split sizes and content hash (can take minutes).")
def list_cmd(as_json, task_files, dataset_hash):
    """List tasks, learners and base regressors."""
    from dadbench.results.reporting.catalogue import catalogue, format_catalogue

    if dataset_hash and not task_files:
        raise click.UsageError("--hash needs --task FILE.toml: name the task file whose "
                               "seed-0 dataset to hash")
    cat = catalogue(task_files, dataset_hash=dataset_hash)
    click.echo(json.dumps(cat, indent=2) if as_json else format_catalogue(cat))


def _fit_options(learner_option, param_help: str):
    """The options ``run`` and ``record`` share (task to learner parameters), in order."""
    stack = (ct.task_option, learner_option, ct.seed_option, ct.trajectories_option,
             ct.iterations_option(), ct.base_option,
             ct.kv_option("--base-param", "base_param",
                          "Base regressor keyword argument (repeatable)."),
             ct.kv_option("--param", "learner_param", param_help))
    return lambda f: reduce(lambda g, opt: opt(g), reversed(stack), f)


@cli.command()
@ct.task_option
@ct.seed_option
@ct.trajectories_option
@click.option("--out", "-o", required=True, type=click.Path(),
              help="Output .npz file (metadata goes to the .json beside it), or with "
                   "--format minari the Minari datasets folder.")
@click.option("--format", "fmt", type=click.Choice(["npz", "minari"]), default="npz",
              show_default=True, help="npz + JSON, or a Minari dataset (needs "
                                      "dadbench[minari]).")
@ct.memory_option
def generate(task, seed, trajectories, out, fmt):
    """Generate a task's dataset (train/val/test, clean states and observations)."""
    from dadbench.data.dataset import check_dataset_path, save_dataset
    from dadbench.data.generate import generate as gen
    from dadbench.fileio import output_dir
    from dadbench.tasks.task import get_task

    t = get_task(task)
    if fmt == "minari":
        from dadbench.data.minari_export import generate_minari

        click.echo(generate_minari(t, out, seed=seed, trajectories=trajectories))
        return
    if Path(out).is_dir():
        raise DadbenchError(f"--out {out} is a folder: name the .npz file to write")
    check_dataset_path(Path(out).with_suffix(".npz"))  # a folder at the sidecar: fail now
    with output_dir(Path(out).parent):  # fails before the long work; no empty folder left
        ds = gen(t, seed=seed, trajectories=trajectories)
        npz, side = save_dataset(ds, out)
    click.echo(f"wrote {npz} and {side}: {ds.shape[0]} trajectories x {ds.shape[1]} states x "
               f"{ds.shape[2]} channels, hash {ds.hash}")


@cli.command()
@_fit_options(click.option("--learner", "-l", required=True,
                           help="Learner name (see 'dadbench list')."),
              "Learner keyword argument, e.g. horizon=3 (repeatable).")
@ct.folder_option("--out", "-o", "out_dir", default=SCRATCH_RUNS_DIR,
                  help="Folder for the run record (gitignored by default; use --out "
                       "results/runs to add it to the leaderboard's records).")
@ct.memory_option
@ct.cache_option
@click.option("--dataset", "dataset_path", type=click.Path(dir_okay=False), default=None,
              help="Run on this .npz dataset (as written by 'dadbench generate') instead of "
                   "generating one; it must match the task's channels.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as one JSON object.")
@ct.quiet_option
@click.option("--rerun", "rerun_path", type=ct.RrdPath(), default=None,
              metavar="PATH.rrd", help="Also write a rerun recording of the first test "
                                       "rollouts (learner, single-step baseline, DaD iterates).")
@click.option("--control", is_flag=True, help="Also score the model as a controller: MPC "
              "in the true simulator against an oracle and a zero-input floor.")
@ct.blas_option
def run(task, learner, seed, trajectories, iterations, base, base_param, learner_param,
        out_dir, cache_dir, dataset_path, as_json, quiet, rerun_path, control, blas_threads):
    """Fit LEARNER on TASK and score multi-step prediction on held-out trajectories."""
    from dadbench.progress import TqdmProgress
    from dadbench.results.reporting.report import run_summary, summary_row
    from dadbench.results.running import runner
    from dadbench.threads import pin_blas

    # run_experiment checks every option and the --out folder before the long work
    hooks = _recording_hooks(rerun_path) if rerun_path else {}
    dataset = runner.load_supplied_dataset(dataset_path, trajectories=trajectories)
    with pin_blas(blas_threads):
        rec = runner.run_experiment(
            task, learner, seed=seed, trajectories=trajectories, iterations=iterations,
            base=base, base_params=dict(base_param), learner_params=dict(learner_param),
            out_dir=out_dir, cache=cache_dir, dataset=dataset, dataset_source=dataset_path,
            progress=TqdmProgress(enabled=not quiet and not as_json), **hooks,
            command=_command_line(), control=control)
    if rerun_path:
        click.echo(_write_recording(rerun_path, [(learner, hooks)], "rerun recording:",
                                    baseline=True), err=as_json)
    click.echo(json.dumps(summary_row(rec)) if as_json else run_summary(rec))


@cli.command()
@click.option("--tasks", default=None, metavar="A,B", type=ct.CommaList(all_value=None),
              help="Comma-separated task ids/names/paths (default, or 'all': every default "
                   "task). An empty list ('') is an error, as for every list option.")
@click.option("--learners", default=None, metavar="A,B", type=ct.CommaList(all_value=None),
              help="Comma-separated learners (default, or 'all': every registered learner).")
@click.option("--bases", default=None, metavar="A,B", type=ct.CommaList(all_value=None),
              help="Comma-separated base regressors. Default (or 'all'): rff for every "
                   "learner, plus single-step and dad over ExtraTreesRegressor.")
@click.option("--seeds", default="5", show_default=True, metavar="TEXT", type=ct.Seeds(),
              help="Number of seeds (5 -> 0..4), a list (0,3,7) or a range (2-5); seeds "
                   "are 0 to 2**32 - 1; an empty list is an error.")
@ct.trajectories_option
@ct.iterations_option("Iterations of the learners that iterate.")
@ct.kv_option("--base-param", "base_param",
           "Base regressor keyword argument (repeatable; needs --bases).")
@ct.kv_option("--param", "learner_param",
           "Learner keyword argument, given to the learners that take it.")
@click.option("--executor", type=click.Choice(["local", "ray"]), default="local",
              show_default=True, help="Process pool here, or Ray tasks.")
@click.option("--address", default=None,
              help="Ray cluster address (default: start a local Ray instance).")
@click.option("--jobs", "-j", type=click.IntRange(min=1), default=None,
              help="Parallel cells (default: the number of CPUs).")
@ct.blas_option
@ct.folder_option("--out", "-o", "out_dir", help="Folder for the run records.")
@ct.cache_option
@ct.memory_option
@click.option("--dry-run", is_flag=True, help="List the cells and whether each is done.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@ct.quiet_option
def sweep(tasks, learners, bases, seeds, trajectories, iterations, base_param, learner_param,
          executor, address, jobs, blas_threads, out_dir, cache_dir, dry_run, as_json, quiet):
    """Run a grid of task x learner x base x seed cells; finished cells are skipped."""
    from dadbench.progress import TqdmProgress
    from dadbench.results.running import sweep as sw

    cells = sw.plan(sw.make_grids(
        tasks=tasks, learners=learners, bases=bases, seeds=seeds, trajectories=trajectories,
        iterations=iterations, base_params=dict(base_param),
        learner_params=dict(learner_param)))
    if dry_run:
        rows = sw.status(cells, out_dir)
        click.echo(json.dumps(rows) if as_json else sw.format_status(rows))
        return
    if executor == "ray":
        from dadbench.results.running.executors import require_ray

        require_ray()  # before any dataset is generated
    sw.preflight(cells)  # a bad base / parameter is a usage error, before any work
    res = sw.run_sweep(cells, out_dir=out_dir, executor=executor, jobs=jobs,
                       blas_threads=blas_threads, address=address, cache=cache_dir,
                       command=_command_line(),
                       progress=TqdmProgress(enabled=not quiet and not as_json))
    click.echo(json.dumps(res.as_dict()) if as_json else res.summary(out_dir))
    for f in [] if as_json else res.failed:
        click.echo(f"failed: {f['cell']}: {f['error']}", err=True)
    if res.failed:
        sys.exit(1)


@cli.command()
@ct.folder_option("--runs", "runs_dir", help="Folder with the run records.")
@ct.folder_option("--out", "-o", "out_dir", default=RESULTS_DIR,
                  help="Folder for leaderboard.md, leaderboard.csv, figures/.")
@click.option("--no-figures", is_flag=True, help="Skip the PNG figures.")
@ct.quiet_option
def leaderboard(runs_dir, out_dir, no_figures, quiet):
    """Aggregate run records into results/leaderboard.md, .csv, .html and figures."""
    from dadbench.progress import TqdmProgress
    from dadbench.results.reporting.report import write_leaderboard

    res = write_leaderboard(runs_dir, out_dir, figures=not no_figures, command=_command_line(),
                            progress=TqdmProgress(enabled=not quiet))
    click.echo(f"{res['records']} records -> {len(res['rows'])} rows: wrote {res['markdown']}, "
               f"{res['csv']}, {res['html']} and {len(res['figures'])} figures")
    if res["dropped"]:
        click.echo(f"ignored {res['dropped']} record(s) of an older task spec", err=True)


@cli.command()
@click.argument("record_path", metavar="RECORD.json", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print the whole record as JSON.")
def show(record_path, as_json):
    """Print the summary of one run record."""
    from dadbench.results.reporting.show import format_record, load_shown_record

    rec = load_shown_record(record_path)
    click.echo(json.dumps(rec, indent=1) if as_json else format_record(rec))


def _check_rrd_folder(path: str) -> None:
    from dadbench.fileio import writable_dir

    writable_dir(Path(path).parent)  # fail before the long work (creates the folder)


def _recording_hooks(path: str | None = None) -> dict:
    """``run_experiment`` hooks that keep what a recording needs (checks ``path`` first)."""
    from dadbench.viz import FitCollector, IterationRecorder

    if path is not None:
        _check_rrd_folder(path)
    return {"on_iteration": IterationRecorder(), "on_fitted": FitCollector()}


def _write_recording(path: str, runs: list[tuple[str, dict]], lead: str, *,
                     baseline: bool = False, **kw) -> str:
    """Record the learners of ``runs`` (name, hooks of its run) on the last run's data."""
    from dadbench import viz

    fitted = [f for name, h in runs for f in viz.fitted_from_run(
        name, h["on_fitted"].got["learner"], h["on_fitted"].got["baseline"],
        h["on_iteration"], include_baseline=baseline)]
    got = runs[-1][1]["on_fitted"].got
    info = viz.record_models(path, got["task"], got["dataset"], fitted, **kw)
    return (f"{lead} {info.path} ({info.bytes / 1e6:.2f} MB, test trajectories "
            f"{', '.join(map(str, info.trajectories))}; {', '.join(info.learners)}; "
            f"{info.seconds:.2f} s); open it with: rerun {info.path}")


@cli.command()
@_fit_options(click.option("--learner", "-l", "learners", required=True, metavar="L[,L2...]",
                           type=ct.CommaList(),
                           help="Learner name(s), comma-separated, e.g. single-step,dad."),
              "Learner keyword argument for every learner (repeatable).")
@click.option("--trajectory", "-i", "trajectory", multiple=True, metavar="I[,J...]",
              type=ct.IndexList("--trajectory"),
              help="Test trajectory index to record (repeatable; default: the first 3).")
@click.option("--out", "-o", required=True, type=ct.RrdPath(), metavar="PATH.rrd",
              help="Recording file to write.")
@click.option("--spawn", is_flag=True, help="Open the rerun viewer on it (needs a display).")
@click.option("--mpc", "mpc", type=click.IntRange(1, 10), default=None, metavar="E",
              help="Instead of test rollouts, record E MPC episodes of each learner's model "
                   "(and the oracle's) in the true simulator, each step's plan as ghosts.")
@ct.memory_option
@ct.cache_option
@ct.quiet_option
@ct.blas_option
def record(task, learners, seed, trajectories, iterations, base, base_param, learner_param,
           trajectory, out, spawn, mpc, cache_dir, quiet, blas_threads):
    """Record true and predicted test rollouts of one or more learners to a rerun file.

    With --mpc, record MPC episodes in the true simulator instead (an MPC task).
    """
    from dadbench import viz
    from dadbench.progress import TqdmProgress
    from dadbench.results.running.runner import n_test_trajectories, run_many
    from dadbench.threads import pin_blas

    if not learners:
        raise DadbenchError("--learner is empty: name at least one learner, e.g. -l dad")
    chosen = [i for part in trajectory for i in part] or None
    runs = [(name, _recording_hooks()) for name in learners]

    def ready(t):  # once every learner's options passed, before the long work
        if mpc is not None:
            from dadbench.control import check_mpc_task

            check_mpc_task(t)  # an LQR task, or one without inputs or [cost], fails here
        if chosen:
            viz.pick_trajectories(n_test_trajectories(t, trajectories), chosen)
        _check_rrd_folder(out)  # creates the folder: after every other check

    with pin_blas(blas_threads):
        run_many(task, learners, seed=seed, trajectories=trajectories, iterations=iterations,
                 base=base, base_params=dict(base_param), learner_params=dict(learner_param),
                 hooks=[h for _, h in runs], ready=ready, out_dir=None, cache=cache_dir,
                 progress=TqdmProgress(enabled=not quiet))
    if mpc is not None:
        click.echo(_write_mpc(out, runs, mpc, seed=seed, spawn=spawn, quiet=quiet))
        return
    click.echo(_write_recording(out, runs, "wrote", trajectories=chosen, spawn=spawn))


def _write_mpc(out: str, runs: list[tuple[str, dict]], episodes: int, *, seed: int,
               spawn: bool, quiet: bool) -> str:
    """MPC episodes of the oracle and each run's fitted model, recorded to ``out``."""
    from dadbench.control import mpc_episodes, task_cost
    from dadbench.progress import TqdmProgress
    from dadbench.viz.mpc_recording import write_mpc_recording

    task = runs[-1][1]["on_fitted"].got["task"]
    planners = [("oracle", None)] + [(n, h["on_fitted"].got["learner"]) for n, h in runs]
    bar = TqdmProgress(enabled=not quiet).task("MPC episodes", len(planners) * episodes)
    got = {}
    for name, model in planners:
        got[name] = mpc_episodes(task, model, seed=seed, episodes=episodes)
        bar.advance(episodes)
    bar.close()
    info = write_mpc_recording(out, task, got, cost=task_cost(task), spawn=spawn)
    costs = ", ".join(f"{n} {float(e['costs'].mean()):.4g}" for n, e in got.items())
    return (f"wrote {info.path} ({info.bytes / 1e6:.2f} MB, {episodes} MPC episode(s) per "
            f"planner; summed cost: {costs}; {info.seconds:.2f} s); open it with: rerun "
            f"{info.path}")


def _error_line(exc: Exception) -> tuple[str, int]:
    """The one line a failed command prints, and its exit code."""
    if isinstance(exc, click.ClickException):
        ctx = getattr(exc, "ctx", None)
        where = f" (see '{ctx.command_path} --help')" if ctx is not None else ""
        return f"dadbench: error: {exc.format_message()}{where}", exc.exit_code
    if isinstance(exc, DadbenchError):
        return f"dadbench: error: {exc}", exc.exit_code
    return (f"dadbench: internal error: {type(exc).__name__}: {exc} (rerun with --debug for "
            "the traceback, and please report it)", 1)


def main(argv: list[str] | None = None) -> None:
    """The ``dadbench`` entry point: run the command line, every error as one line.

    Parameters
    ----------
    argv : list of str or None
        The arguments (default: ``sys.argv[1:]``).
    """
    argv = ct.hoist_debug(list(sys.argv[1:] if argv is None else argv))
    warnings.showwarning = lambda message, *a, **k: print(f"dadbench: warning: {message}",
                                                          file=sys.stderr)
    old_term = ct.treat_sigterm_as_sigint()
    try:
        cli.main(args=argv, prog_name="dadbench", standalone_mode=False)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except (click.exceptions.Abort, KeyboardInterrupt) as exc:
        code = ct.interrupt_exit_code(exc)
        how = "terminated (SIGTERM)" if code == ct.SIGTERM_EXIT else "interrupted"
        print(f"dadbench: {how}; finished records are kept", file=sys.stderr)
        sys.exit(code)
    except Exception as exc:
        if "--debug" in argv:
            raise
        line, code = _error_line(exc)
        print(line, file=sys.stderr)
        sys.exit(code)
    finally:
        ct.restore_sigterm(old_term)


if __name__ == "__main__":
    main()
