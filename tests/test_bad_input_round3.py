"""The hostile catalogue, round 3 (issue 29): unbounded work, readers that assumed the
current schema, late failures, values not validated where they enter, empty lists,
misleading diagnoses, a half-installed extra, versions and signals.

Every catalogue case goes through the real entry point in-process (``dadbench.cli.main``)
and checks the exit code, ONE line ``dadbench: error: <problem>: <fix>``, and that nothing
was left behind. The groups are the causes of the issue (docs/reliability.md counts them,
:func:`test_reliability_doc_counts_match`); the further tests need a file, a second
process or a patched import first.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from _cli_helper import run_cli as _cli
from sklearn.base import BaseEstimator, RegressorMixin
from test_bad_input import GOOD_TOML, _check_error, _files, _replace, _write
from test_bad_input import _run_argv as _run
from test_bad_input_video import GOOD as VIDEO_GOOD

from dadbench.budget import FRAMES_ENV, MEMORY_ENV, STEPS_ENV

ROOT = Path(__file__).resolve().parent.parent
RUNS = ROOT / "results" / "runs"
#: A small video task (the video catalogue's): 5 episodes of 8 s, 16 x 16 frames.
VIDEO = VIDEO_GOOD


@pytest.fixture
def ws(tmp_path, monkeypatch):
    (tmp_path / "inputs").mkdir()
    monkeypatch.setenv("DADBENCH_CACHE", str(tmp_path / "cache"))
    for env in (MEMORY_ENV, STEPS_ENV, FRAMES_ENV):  # the --max-* flags set them in-process
        monkeypatch.setenv(env, "")
    monkeypatch.chdir(tmp_path / "inputs")
    return tmp_path


def _gen(task, ws, *extra, k=("-k", "12")):
    return ["generate", "--task", task, *k, "--out", ws / "out" / "d.npz", *extra]


def video(old=None, new=None, *extra, k=("-k", "8")):
    def build(ws):
        text = VIDEO if old is None else VIDEO.replace(old, new)
        assert old is None or VIDEO.count(old) == 1
        return _gen(_write(ws, "video.toml", text), ws, *extra, k=k)
    return build


def toml(text, cmd="generate", fast=("-k", "12", "-n", "1", "-b", "linear", "-q"), k=None):
    def build(ws):
        p = _write(ws, "task.toml", text)
        if cmd == "generate":
            return _gen(p, ws, k=k or ("-k", "12"))
        return _run(p, ws, fast=list(fast))
    return build


def sweep(*extra, tasks="pendulum", learners="dad", bases="linear", seeds="1"):
    def build(ws):
        return ["sweep", "--tasks", tasks, "--learners", learners, "--bases", bases,
                "--seeds", seeds, "-k", "12", "-n", "1", "-q", "--jobs", "1", "--out",
                ws / "out", "--cache-dir", ws / "cache", *extra]
    return build


def run(*extra, task="pendulum", fast=("-k", "12", "-n", "1", "-b", "linear", "-q")):
    return lambda ws: _run(task, ws, *extra, fast=list(fast))


def _a_record() -> dict:
    """A committed record (a current one, as dadbench writes them)."""
    return json.loads(next(iter(sorted(RUNS.glob("pendulum-v0__dad__rff__seed0__*.json"))))
                      .read_text())


def shown(mutate):
    """``dadbench show`` of a committed record changed by ``mutate`` (or raw text)."""
    def build(ws):
        p = ws / "inputs" / "rec.json"
        if isinstance(mutate, bytes):
            p.write_bytes(mutate)
        elif isinstance(mutate, str):
            p.write_text(mutate)
        else:
            rec = _a_record()
            got = mutate(rec)
            p.write_text(json.dumps(rec if got is None else got))
        return ["show", p]
    return build


def _set(path: str, value):
    def mutate(rec):
        *parents, last = path.split(".")
        d = rec
        for part in parents:
            d = d[part]
        d[last] = value
    return mutate


def _delete(path: str):
    def mutate(rec):
        *parents, last = path.split(".")
        d = rec
        for part in parents:
            d = d[part]
        del d[last]
    return mutate


class FixedRows(RegressorMixin, BaseEstimator):
    """A hostile base: it fits, then predicts 4 rows whatever it is asked."""

    def fit(self, X, Y):
        self.width_ = 1 if np.ndim(Y) == 1 else np.shape(Y)[1]
        return self

    def predict(self, X):
        return np.zeros((4, self.width_))


class Transposed(RegressorMixin, BaseEstimator):
    """A hostile multi-output base: it predicts (d, n), the right size in the wrong shape
    (a reshape would take it silently, scrambling the states)."""

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        return tags

    def fit(self, X, Y):
        self.width_ = 1 if np.ndim(Y) == 1 else np.shape(Y)[1]
        return self

    def predict(self, X):
        return np.zeros((self.width_, len(X)))


CASES: list[tuple[int, str, object, list[str], int]] = []  # (group, id, build, words, code)


def add(group, cid, build, words, code=2):
    CASES.append((group, cid, build, words, code))


# 2. unbounded work ----------------------------------------------------------------------
for val in ("1e9", "1e300", "36000000.0"):
    add(2, f"video-warmup-{val}", video("warmup = 0.4", f"warmup = {val}"),
        ["episodes.warmup", "MuJoCo steps", "--max-steps N", STEPS_ENV])
for val in ("1e9", "1e12"):
    add(2, f"video-seconds-{val}", video("seconds = 8", f"seconds = {val}", k=()),
        ["episodes.seconds", "MuJoCo steps", "--max-steps N"])
for val in ("1000000000", "50000000"):
    add(2, f"video-count-{val}", video("count = 5", f"count = {val}", k=()),
        ["episodes.count", "--max-steps N"])
add(2, "video-rendered-frames", video("count = 5", "count = 300000", k=()),
    ["rendered frames", "--max-frames N", FRAMES_ENV])
add(2, "video-max-steps-flag", video(None, None, "--max-steps", "1000"),
    ["MuJoCo steps", f"{STEPS_ENV}=1000", "--max-steps N"])
add(2, "video-max-frames-flag", video(None, None, "--max-frames", "10"),
    ["rendered frames", f"{FRAMES_ENV}=10"])
add(2, "video-memory", video("count = 5", "count = 3000", "--max-memory", "0.01", k=()),
    ["rendered frames", "GB of memory", "--max-memory GB"])
add(2, "dynamics-substeps-x-trajectories", toml(_replace("dt = 0.1", "dt = 100.0"),
                                                k=("-k", "20000")),
    ["MuJoCo steps", "simulation.dt", "simulation.trajectories (or -k)", "--max-steps N"])
add(2, "dynamics-run-max-steps", run("--max-steps", "100"),
    ["task pendulum-v0 needs about", "MuJoCo steps", "--max-steps N"])
add(2, "dynamics-generate-max-steps", lambda ws: _gen("pendulum", ws, "--max-steps", "500"),
    ["MuJoCo steps", "--max-steps N"])
add(2, "sweep-max-steps", sweep("--max-steps", "10"), ["MuJoCo steps", "--max-steps N"])
for flag in ("--max-steps", "--max-frames"):
    for val in ("0", "-5", "abc", "inf", "nan"):
        add(2, f"{flag}-bad-{val}", run(flag, val), [flag, "not a positive count"])

# 3. readers that assume the current schema ---------------------------------------------
add(3, "show-deeply-nested", shown("[" * 100_000 + "]" * 100_000),
    ["nested too deeply", "pass a run record"])
add(3, "show-metrics-empty", shown(_set("metrics", {})), ["metrics.test is missing"])
add(3, "show-null-validation", shown(_set("metrics.val.nrmse_pct", None)),
    ["metrics.val.nrmse_pct is None", "not a finite number"])
add(3, "show-null-test-score", shown(_set("metrics.test.nrmse_pct", None)),
    ["metrics.test.nrmse_pct is None"])
add(3, "show-string-score", shown(_set("metrics.baseline.test.nrmse_pct", "12")),
    ["metrics.baseline.test.nrmse_pct is '12'"])
add(3, "show-no-timings", shown(_delete("timings")), ["timings is missing"])
add(3, "show-config-not-object", shown(_set("config", [1, 2])),
    ["config is [1, 2], not an object"])
add(3, "show-future-version-other-layout",
    shown(lambda rec: {"record_version": 2, "run": {"task": "pendulum-v0"}}),
    ["record_version is 2", "newer than the 1", "upgrade dadbench"])
add(3, "show-future-version-same-layout", shown(_set("record_version", 7)),
    ["record_version is 7", "upgrade dadbench"])
add(3, "show-version-not-integer", shown(_set("record_version", "1")),
    ["record_version '1' is not a positive integer"])
add(3, "show-no-version", shown(_delete("record_version")), ["has no record_version"])
add(3, "show-json-list", shown("[1, 2, 3]"), ["JSON list, not a dadbench run record"])
add(3, "show-not-json", shown("{nope"), ["is not readable JSON"])
add(3, "show-binary", shown(b"\xff\xfe\x00{"), ["is not readable JSON"])

# 4. late failure after the work is done ---------------------------------------------------
for cls in ("FixedRows", "Transposed"):
    add(4, f"base-predicts-wrong-shape-{cls}",
        run("--base", f"test_bad_input_round3:{cls}", fast=("-k", "12", "-n", "1", "-q")),
        ["base regressor", "predict returned shape", "one row per input"])
add(4, "task-id-253-characters", toml(_replace('id = "probe-v0"',
                                               f'id = "{"p" * 250}-v0"'), cmd="run"),
    ["(253 characters)", "record's file name", "shorten the task's id"])
add(4, "task-id-too-long-sweep", lambda ws: sweep(tasks=str(_write(ws, "t.toml", _replace(
    'id = "probe-v0"', f'id = "{"q" * 230}-v0"'))))(ws), ["record's file name"])

# 5. values validated where they enter ---------------------------------------------------
for key, val, words in (
        ("body.pole.mass", "-1.0", ["'body.pole.mass' = -1.0", "a mass must be > 0"]),
        ("body.pole.mass", "0.0", ["a mass must be > 0"]),
        ("body.pole.inertia", "[0.0, 1.0, 1.0]", ["an inertia must be > 0"]),
        ("joint.hinge.damping", "-0.5", ["a damping must be >= 0"]),
        ("joint.hinge.armature", "-1.0", ["an armature must be >= 0"]),
        ("joint.hinge.frictionloss", "-1e-3", ["a friction loss must be >= 0"]),
        ("joint.hinge.stiffness", "-2.0", ["a stiffness must be >= 0"]),
        ("geom.bob.friction", "[-1.0, 0.005, 0.0001]", ["a friction coefficient"]),
        ("geom.bob.size", "-0.1", ["a size must be >= 0"]),
        ("joint.hinge.range", "[1.0, -1.0]", ["low end is above its high end"]),
        ("geom.bob.rgba", "[2.0, 0.0, 0.0, 1.0]", ["within [0, 1]"]),
        ("body.pole.mass", "nan", ["key 'shift.model.body.pole.mass", "finite"]),
        ("body.pole.mass", "inf", ["key 'shift.model.body.pole.mass", "finite"]),
):
    text = GOOD_TOML + f'\n[shift]\nmodel = {{ "{key}" = {val} }}\n'
    add(5, f"shift-{key}-{val}", toml(text), ["task.toml: key 'shift.model", *words])
    if key == "body.pole.mass" and val == "-1.0":
        add(5, "shift-mass-negative-run", toml(text, cmd="run"),
            ["key 'shift.model'", "body.pole.mass"])

# 6. empty lists -------------------------------------------------------------------------
for flag in ("--tasks", "--learners", "--bases"):
    for val in ("", " "):
        add(6, f"sweep{flag}-{val!r}", lambda ws, flag=flag, val=val: [
            *sweep()(ws), flag, val], [flag, "names nothing", "an empty list is an error"])
for val in ("", "  "):
    add(6, f"sweep-seeds-{val!r}", sweep(seeds=val), ["--seeds", "names no seed"])

# 7. misleading diagnoses ----------------------------------------------------------------
add(7, "task-is-a-folder", lambda ws: _run(ws / "inputs", ws), ["is a folder", "task TOML"])
add(7, "task-is-dev-null", lambda ws: _run("/dev/null", ws),
    ["'/dev/null' is not a regular file"])
add(7, "generate-task-is-a-folder", lambda ws: _gen(ws / "inputs", ws), ["is a folder"])
for val in ("-1", "-7", " -2"):
    add(7, f"sweep-seeds-{val.strip()}", sweep(seeds=val), ["seeds are non-negative"])
add(7, "seed-2**70-tree-base", run("--seed", str(2**70),
                                   fast=("-k", "12", "-n", "1", "-q", "-b",
                                         "sklearn.ensemble:ExtraTreesRegressor")),
    ["--seed 1180591620717411303424", "2**32 - 1", "pass a smaller --seed"])
add(7, "seed-2**32-generate", lambda ws: _gen("pendulum", ws, "--seed", str(2**32)),
    ["--seed 4294967296"])
add(7, "sweep-seed-above-2**32", sweep(seeds=f"0,{2**40}"), ["--seeds", "above 4294967295"])


def _sidecar_folder(ws):
    (ws / "out" / "d.json").mkdir(parents=True)
    return _gen("pendulum", ws)


add(7, "sidecar-is-a-folder", _sidecar_folder,
    ["a folder stands where the file goes", "d.json", "remove it"])

GROUP_NAMES = {
    2: "unbounded work",
    3: "readers that assume the current schema",
    4: "late failure after the work is done",
    5: "values not validated where they enter",
    6: "an empty list means everything",
    7: "misleading diagnoses",
    8: "a half-installed extra",
    9: "unpinned versions",
    10: "signals other than Ctrl-C",
}


@pytest.mark.parametrize("group, case, build, words, code", CASES,
                         ids=[c[1] for c in CASES])
def test_catalogue(group, case, build, words, code, ws, capsys):
    argv = build(ws)
    before = _files(ws)
    got = _cli(argv, capsys)
    _check_error(*got, words, exit_code=code)
    assert "--base-param" not in got[2] or group != 7
    assert _files(ws) == before, f"{case} left files: {_files(ws) - before}"


def test_catalogue_ids_unique():
    ids = [c[1] for c in CASES]
    assert len(ids) == len(set(ids))


def test_reliability_doc_counts_match():
    """docs/reliability.md lists round 3's causes with their catalogue counts: true."""
    import collections
    import re

    doc = (ROOT / "docs" / "reliability.md").read_text()
    section = doc[doc.index("## Round 3"):]
    counts = collections.Counter(g for g, *_ in CASES)
    for g, name in GROUP_NAMES.items():
        m = re.search(rf"^\| {g} \| {re.escape(name)} \| (\d+) \|", section, re.M)
        assert m, f"cause {g} missing from docs/reliability.md's round 3"
        assert int(m.group(1)) == counts.get(g, 0), (g, m.group(1), counts.get(g, 0))
    assert f"Round 3's catalogue holds {len(CASES)} cases" in section


# --------------------------------------------------------------------------------------
# 2. the bounds themselves
# --------------------------------------------------------------------------------------
def test_video_runaway_warmup_fails_when_the_task_loads(ws):
    """Cause 2: warmup = 1e9 ran with no output until killed; now loading refuses it."""
    from dadbench.errors import DadbenchError
    from dadbench.tasks.task import load_task

    p = _write(ws, "v.toml", VIDEO.replace("warmup = 0.4", "warmup = 1e9"))
    t0 = time.perf_counter()
    with pytest.raises(DadbenchError, match="episodes.warmup"):
        load_task(p).validate()
    assert time.perf_counter() - t0 < 30  # it did not start stepping 2.5e10 frames


def test_work_estimate_counts_what_generation_steps(ws, monkeypatch):
    """The estimate is the MuJoCo steps generation takes: counted in mujoco.rollout."""
    import dadbench.sim.simulate as sim
    from dadbench.budget import work_estimate
    from dadbench.data.generate import generate
    from dadbench.tasks.task import load_task

    task = load_task(_write(ws, "t.toml", GOOD_TOML)).validate()
    calls = []
    real = sim.mj_rollout

    class Counting:
        def rollout(self, m, datas, initial_state, *a, nstep, **kw):
            calls.append(np.shape(initial_state)[0] * int(nstep))
            return real.rollout(m, datas, initial_state, *a, nstep=nstep, **kw)
    monkeypatch.setattr(sim, "mj_rollout", Counting())
    generate(task, seed=0, trajectories=6)
    est = work_estimate(task, 6)
    assert est["steps"] == 6 * (task.spec.simulation.steps - 1) * task.substeps
    assert sum(calls) == est["steps"], calls


def test_every_bundled_task_is_within_the_default_bounds():
    """The defaults leave the bundled tasks' datasets far inside: >= 100x the steps, and
    >= 50x the frames (the video scenes' 60 episodes render 12,000 frames, 83x inside)."""
    from dadbench.budget import DEFAULT_MAX_FRAMES, DEFAULT_MAX_STEPS, work_estimate
    from dadbench.tasks.task import get_task

    for p in sorted((ROOT / "tasks").glob("*.toml")):
        try:
            t = get_task(str(p))
        except Exception as exc:  # an optional simulator (dm_control, gymnasium) missing
            if "install" in str(exc):
                continue
            raise
        est = work_estimate(t)
        assert est["steps"] * 100 <= DEFAULT_MAX_STEPS, (p.name, est)
        assert est["frames"] * 50 <= DEFAULT_MAX_FRAMES, (p.name, est)


def test_steps_env_var_is_read(ws, monkeypatch):
    from dadbench.budget import check_dataset_budget
    from dadbench.errors import DadbenchError
    from dadbench.tasks.task import get_task

    task = get_task("pendulum")
    check_dataset_budget(task, 12)
    monkeypatch.setenv(STEPS_ENV, "50")
    with pytest.raises(DadbenchError, match=f"{STEPS_ENV}=50"):
        check_dataset_budget(task, 12)


# --------------------------------------------------------------------------------------
# 3. records: show and the leaderboard
# --------------------------------------------------------------------------------------
def test_every_committed_record_passes_the_reader():
    from dadbench.results.records import record_defect

    recs = sorted(RUNS.glob("*.json"))
    assert recs
    for p in recs:
        assert record_defect(json.loads(p.read_text())) is None, p.name


def test_show_a_good_record(ws, capsys):
    p = next(iter(sorted(RUNS.glob("pendulum-v0__dad__rff__seed0__*.json"))))
    code, out, err = _cli(["show", p], capsys)
    assert code == 0 and "validation:" in out and "pendulum-v0" in out, err


def test_leaderboard_skips_bad_records_with_one_warning_each(ws, capsys):
    """Cause 3: one future record with another layout broke the whole board
    (KeyError: 'task_id'); now every bad file is skipped with one warning naming its
    version or its defect, and the board is written from the rest."""
    runs = ws / "runs"
    runs.mkdir()
    good = sorted(RUNS.glob("pendulum-v0__single-step__rff__seed*.json"))[:2]
    good += sorted(RUNS.glob("pendulum-v0__dad__rff__seed*.json"))[:2]
    for p in good:
        shutil.copy(p, runs / p.name)
    rec = _a_record()
    bad = {
        "future.json": {"record_version": 3, "run": {"id": "pendulum-v0"}, "metrics": {}},
        "corrupt.json": "{\"record_version\": 1, \"config\": ",
        "nullscore.json": dict(rec, metrics=dict(rec["metrics"], test=dict(
            rec["metrics"]["test"], nrmse_pct=None))),
        "nested.json": "[" * 50_000 + "]" * 50_000,
        "emptymetrics.json": dict(rec, metrics={}),
    }
    for name, content in bad.items():
        (runs / name).write_text(content if isinstance(content, str) else json.dumps(content))
    code, out, err = _cli(["leaderboard", "--runs", runs, "--out", ws / "board",
                           "--no-figures", "-q"], capsys)
    assert code == 0, err
    assert f"{len(good)} records" in out
    warns = [ln for ln in err.splitlines() if ln.startswith("dadbench: warning:")]
    for name in bad:
        assert sum(name in w for w in warns) == 1, (name, warns)
    assert len(warns) == len(bad), warns
    line = next(w for w in warns if "future.json" in w)
    assert "record_version is 3" in line
    assert "nrmse_pct is None" in next(w for w in warns if "nullscore.json" in w)
    assert "metrics.test is missing" in next(w for w in warns if "emptymetrics.json" in w)
    assert (ws / "board" / "leaderboard.md").is_file()


# --------------------------------------------------------------------------------------
# 4. late failures: the API and the dataset
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("cls", [FixedRows, Transposed])
def test_wrong_shape_base_through_the_api_fails_before_the_data(ws, cls):
    from dadbench.errors import DadbenchError
    from dadbench.results.running.runner import run_experiment

    with pytest.raises(DadbenchError, match="predict returned shape"):
        run_experiment("pendulum", "dad", trajectories=12, iterations=1, base=cls(),
                       out_dir=ws / "out", cache=ws / "cache")
    assert not (ws / "out").exists() and not (ws / "cache").exists()


def test_learner_prediction_shape_is_checked_after_its_trial_fit():
    """The learner-level check (straight after the trial fit) on its own: a model whose
    predict returns a fixed number of rows is refused naming the learner."""
    from dadbench.errors import DadbenchError
    from dadbench.learners.trial import check_prediction_shape, trial_trajectories

    class Fixed:
        def predict(self, X, U=None):
            return np.zeros((4, X.shape[1]))

    class Good:
        def predict(self, X, U=None):
            return np.asarray(X) * 0.5

    trajs = trial_trajectories(8, 10, 3)
    check_prediction_shape(Good(), "good", trajs)
    with pytest.raises(DadbenchError, match="learner 'fixed' passes its trial fit"):
        check_prediction_shape(Fixed(), "fixed", trajs)


# --------------------------------------------------------------------------------------
# 8. a half-installed extra
# --------------------------------------------------------------------------------------
def test_minari_without_h5py_gives_the_install_hint(ws, capsys, monkeypatch):
    """Cause 8: minari installed without its hdf5 extra ended in an internal ImportError."""
    import types

    fake = types.ModuleType("minari")
    collector = types.ModuleType("minari.data_collector")
    collector.EpisodeBuffer = object
    monkeypatch.setitem(sys.modules, "minari", fake)
    monkeypatch.setitem(sys.modules, "minari.data_collector", collector)
    monkeypatch.setitem(sys.modules, "h5py", None)  # import h5py -> ImportError
    before = _files(ws)
    got = _cli(["generate", "-t", "pendulum", "-k", "12", "--format", "minari", "--out",
                ws / "out"], capsys)
    _check_error(*got, ["h5py is not installed", 'pip install "dadbench[minari]"'])
    assert _files(ws) == before


# --------------------------------------------------------------------------------------
# 9. versions
# --------------------------------------------------------------------------------------
def _with_versions(rec: dict, **versions) -> dict:
    return dict(rec, versions=dict(rec["versions"], **versions))


def test_show_and_leaderboard_warn_once_per_version_pair(ws, capsys):
    from importlib import metadata

    installed = metadata.version("mujoco")
    rec = _a_record()
    runs = ws / "runs"
    runs.mkdir()
    for i, v in enumerate(["0.0.1", "0.0.1", "0.0.2"]):
        r = _with_versions(rec, mujoco=v)
        r["config"] = dict(r["config"], seed=100 + i)
        (runs / f"r{i}.json").write_text(json.dumps(r))
    (runs / "same.json").write_text(json.dumps(_with_versions(rec, mujoco=installed)))
    code, out, err = _cli(["leaderboard", "--runs", runs, "--out", ws / "board",
                           "--no-figures", "-q"], capsys)
    assert code == 0, err
    warns = [ln for ln in err.splitlines() if "were made with mujoco" in ln]
    assert len(warns) == 2, err  # (0.0.1, installed) and (0.0.2, installed)
    assert any("2 record(s) were made with mujoco 0.0.1" in w for w in warns)
    assert all("constraints.txt" in w and installed in w for w in warns)
    code, out, err = _cli(["show", runs / "r2.json"], capsys)
    assert code == 0 and err.count("were made with mujoco 0.0.2") == 1, err
    code, out, err = _cli(["show", runs / "same.json"], capsys)
    assert code == 0 and "were made with" not in err, err


def test_dm_control_version_is_checked_for_its_tasks_only():
    from dadbench.results.record_read import version_mismatches

    rec = _with_versions(_a_record(), **{"dm-control": "0.0.0"})
    assert not any(k[0] == "dm-control" for k in version_mismatches([rec]))  # pendulum
    dmc = dict(rec, task=dict(rec["task"], source="dm_control:cartpole"))
    assert any(k[:2] == ("dm-control", "0.0.0") for k in version_mismatches([dmc]))


def _record_of(task_id: str, seed: int = 0) -> dict:
    p = next(iter(sorted(RUNS.glob(f"{task_id}__*__seed{seed}__*.json"))))
    return json.loads(p.read_text())


#: flag-v0's committed seed-0 dataset (200 windows) takes about 60 CPU seconds to render,
#: too slow for the suite: a smaller one of the same task and seed is regenerated instead.
#: Its hash was made with the versions constraints.txt pins (mujoco 4.1.0) by:
#:   MUJOCO_GL=disable dadbench generate -t flag-v0 -k 8 --seed 0 --out /tmp/flag8.npz
FLAG_SMALL = ("flag-v0", 0, 8, "0f43223bc78273f6")


def test_committed_dynamics_dataset_regenerates_bit_for_bit():
    """Cause 9: pendulum-v0 seed 0 (K = 1000, ~3 s) has the hash its records carry."""
    from dadbench.data.generate import generate
    from dadbench.tasks.task import get_task

    rec = _record_of("pendulum-v0")
    c = rec["config"]
    ds = generate(get_task(c["task_id"]), seed=c["seed"], trajectories=c["trajectories"])
    assert ds.hash == rec["dataset"]["hash"], (
        "pendulum-v0 no longer regenerates its committed dataset: install constraints.txt")


def test_committed_video_task_regenerates_bit_for_bit():
    """Cause 9: flag-v0 is the task whose dataset changed under mujoco 4.2.0; a small
    dataset of the same task and seed has the hash committed above (FLAG_SMALL)."""
    from dadbench.data.generate import generate
    from dadbench.tasks.task import get_task

    tid, seed, k, expected = FLAG_SMALL
    rec = _record_of(tid, seed)
    assert rec["versions"]["mujoco"] == "4.1.0"  # the version FLAG_SMALL was made with
    try:
        ds = generate(get_task(tid), seed=seed, trajectories=k)
    except Exception as exc:  # no offscreen GL on this machine
        if "MUJOCO_GL" in str(exc) or "EGL" in str(exc) or "OpenGL" in str(exc):
            pytest.skip(f"no offscreen rendering here: {exc}")
        raise
    assert ds.hash == expected, "flag-v0 renders differently: install constraints.txt"


# --------------------------------------------------------------------------------------
# 10. signals and a full disk
# --------------------------------------------------------------------------------------
def _child_env(tmp_path):
    return dict(os.environ, PYTHONPATH=str(ROOT), DADBENCH_CACHE=str(tmp_path / "cache"),
                OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MUJOCO_GL="disable")


def test_sigterm_is_treated_as_sigint(tmp_path):
    """Cause 10: SIGTERM left the empty --out folders that SIGINT cleans up; now it takes
    the same path: the new folders are removed, exit 143, one line."""
    out = tmp_path / "new" / "runs"
    proc = subprocess.Popen(
        [sys.executable, "-c", "from dadbench.cli import main; main()", "run", "-t",
         "pendulum", "-l", "dad", "-k", "3000", "-n", "30", "-q", "--out", out,
         "--cache-dir", tmp_path / "newcache"],
        env=_child_env(tmp_path), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while not out.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert out.exists(), proc.communicate()
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert err.strip().splitlines() == ["dadbench: terminated (SIGTERM); finished records "
                                        "are kept"], err
    assert not (tmp_path / "new").exists() and not (tmp_path / "newcache").exists()


def test_interrupt_exit_codes():
    from dadbench.cli_types import SIGINT_EXIT, SIGTERM_EXIT, Terminated, interrupt_exit_code

    assert interrupt_exit_code(KeyboardInterrupt()) == SIGINT_EXIT == 130
    assert interrupt_exit_code(Terminated()) == SIGTERM_EXIT == 143
    try:
        try:
            raise Terminated()
        except KeyboardInterrupt:
            raise RuntimeError("click's Abort") from None
    except RuntimeError as wrapped:
        assert interrupt_exit_code(wrapped) == SIGTERM_EXIT


@pytest.mark.parametrize("fail_at", ["write", "rename"])
def test_full_disk_leaves_no_cache_entry(ws, monkeypatch, fail_at, capsys):
    """Cause 10: a disk that fills while the cache pair is written leaves no entry (not
    even the corrupt one it was to replace) and no new folder; the run goes on."""
    from dadbench import fileio
    from dadbench.data.cache import cache_key, load_or_generate
    from dadbench.tasks.task import get_task

    task = get_task("pendulum")
    folder = ws / "cache" / task.id
    if fail_at == "rename":  # an old, corrupt pair stands there: it is to be replaced
        folder.mkdir(parents=True)
        key = cache_key(task, 0, 12)
        (folder / f"{key}.npz").write_bytes(b"garbage")
        (folder / f"{key}.json").write_text("{}")
    real_replace, real_fsync = os.replace, os.fsync
    seen = []

    def full_fsync(fd):
        seen.append(fd)
        if len(seen) == 2:  # the sidecar, after the npz
            raise OSError(28, "No space left on device")
        return real_fsync(fd)

    def full_replace(src, dst):
        if str(dst).endswith(".json") and ".old." not in str(src):
            raise OSError(28, "No space left on device")
        return real_replace(src, dst)
    if fail_at == "write":
        monkeypatch.setattr(fileio.os, "fsync", full_fsync)
    else:
        monkeypatch.setattr(fileio.os, "replace", full_replace)
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        ds, info = load_or_generate(task, seed=0, trajectories=12, cache=ws / "cache")
    monkeypatch.setattr(fileio.os, "replace", real_replace)
    monkeypatch.setattr(fileio.os, "fsync", real_fsync)
    assert ds.shape[0] == 12 and not info["cache_hit"]
    assert any("could not write the dataset cache" in str(w.message) for w in got)
    left = [p.name for p in folder.iterdir()] if folder.exists() else []
    assert left == [], left
    if fail_at == "write":  # the folders the write made are gone too
        assert not (ws / "cache").exists()
