"""The catalogue of bad input (issue 7), run through the real CLI entry point.

Every case checks that the user gets ONE line ``dadbench: error: ...`` naming the problem
and the fix, the right exit code (2 for usage errors), no traceback, and that nothing was
written: no record, no dataset, no cache file, no new folder. The cases that must fail
before any long work (a bad ``--base-param``, say) prove it by the missing cache file:
the dataset was never generated.

``dadbench.cli.main`` runs in-process for speed; ``test_real_entry_point_*`` repeat a
case through ``python -m dadbench.cli`` in a subprocess, with and without ``--debug``.
Surfaces added later (sweep, record, helicopter) extend :data:`CASES` with their own
argv lists; :func:`_check_error` is the one assertion they should reuse.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _cli_helper import run_cli as _cli

from dadbench.data import load_dataset
from dadbench.paths import models_dir

PENDULUM_XML = models_dir() / "pendulum.xml"

# A self-contained task file (so edits of the bundled tasks cannot break these tests).
GOOD_TOML = f"""\
id = "probe-v0"
model = "{PENDULUM_XML}"
description = "pendulum copy for the bad-input catalogue"

[simulation]
dt = 0.1
trajectories = 12
steps = 10

[split]
train = 0.5
val = 0.25
test = 0.25

[initial_state]
qpos = {{ hinge = [-3.0, 3.0] }}
qvel = {{ hinge = [-1.0, 1.0] }}

[[observation]]
kind = "cos_sin"
joint = "hinge"

[[observation]]
kind = "joint_vel"
joint = "hinge"
"""

FAST = ["-k", "12", "-n", "1", "--base", "linear", "--quiet"]


def _replace(old: str, new: str, text: str = GOOD_TOML) -> str:
    assert text.count(old) == 1, old
    return text.replace(old, new)


def _files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}




def _check_error(code, out, err, words, *, exit_code=2):
    """One line on stderr, starting ``dadbench: error:``, containing every word."""
    assert code == exit_code, (code, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith("dadbench: error: "), line
    assert "Traceback" not in err and "internal error" not in err
    for w in words:
        assert w in line, (w, line)
    # every message names a fix after the problem: "<problem>: <fix>"
    assert line.count(":") >= 3, line
    assert out == ""


@pytest.fixture
def ws(tmp_path, monkeypatch):
    """A workspace: inputs/ (files the case writes first), out/ and cache/ (must stay empty)."""
    inputs = tmp_path / "inputs"
    inputs.mkdir()
    monkeypatch.setenv("DADBENCH_CACHE", str(tmp_path / "cache"))
    return tmp_path


def _write(ws: Path, name: str, text: str) -> Path:
    p = ws / "inputs" / name
    p.write_text(text)
    return p


def _run_argv(task, ws, *extra, fast=FAST):
    return ["run", "--task", task, "--learner", "dad", *fast, "--out", ws / "out",
            "--cache-dir", ws / "cache", *extra]


def _gen_argv(task, ws, *extra):
    return ["generate", "--task", task, "-k", "12", "--out", ws / "out" / "d.npz", *extra]


# --------------------------------------------------------------------------------------
# the catalogue: (case id, builder(ws) -> argv, words the message must contain, exit code)
# --------------------------------------------------------------------------------------
def _toml_case(text, name="task.toml", cmd="generate"):
    def build(ws):
        p = _write(ws, name, text)
        return _gen_argv(p, ws) if cmd == "generate" else _run_argv(p, ws)
    return build


def _xml_case(xml_text):
    def build(ws):
        x = _write(ws, "model.xml", xml_text)
        p = _write(ws, "task.toml", _replace(f'model = "{PENDULUM_XML}"', f'model = "{x}"'))
        return _gen_argv(p, ws)
    return build


def _run_case(*extra, task="pendulum", fast=FAST):
    return lambda ws: _run_argv(task, ws, *extra, fast=fast)


CASES = [
    # unknown names, with close matches
    ("unknown-task", _run_case(task="pendulm"), ["unknown task 'pendulm'", "did you mean",
                                                  "'pendulum-v0'"], 2),
    ("unknown-learner", lambda ws: ["run", "-t", "pendulum", "-l", "dadd", "-k", "12",
                                    "--out", ws / "out"],
     ["unknown learner 'dadd'", "did you mean 'dad'"], 2),
    ("unknown-base", _run_case("--base", "rf", fast=["-k", "12", "-q"]),
     ["unknown base regressor 'rf'", "did you mean 'rff'"], 2),
    ("unknown-channel-kind", _toml_case(_replace('kind = "cos_sin"', 'kind = "cos_sine"')),
     ["observation[0]", "unknown channel kind 'cos_sine'", "did you mean 'cos_sin'"], 2),
    # TOML problems
    ("toml-malformed", _toml_case('id = "x-v0"\nmodel = [\n'),
     ["not valid TOML", "fix the syntax"], 2),
    ("toml-unknown-key-top", _toml_case("bogus = 1\n" + GOOD_TOML),
     ["unknown key 'bogus'", "remove it or check its spelling"], 2),
    ("toml-unknown-key-nested", _toml_case(_replace("steps = 10", "steps = 10\nstepz = 3")),
     ["unknown key 'simulation.stepz'", "remove it"], 2),
    ("toml-wrong-type", _toml_case(_replace("steps = 10", 'steps = "ten"')),
     ["key 'simulation.steps'", "valid integer", "'ten'", "fix the value"], 2),
    ("toml-wrong-type-float-for-int", _toml_case(_replace("trajectories = 12",
                                                          "trajectories = 12.5")),
     ["key 'simulation.trajectories'", "valid integer"], 2),
    ("toml-missing-required", _toml_case(_replace("dt = 0.1\n", "")),
     ["missing required key 'simulation.dt'", "add it"], 2),
    ("toml-missing-observation", _toml_case(GOOD_TOML.split("[[observation]]")[0]),
     ["missing required key 'observation'", "add it"], 2),
    ("task-file-missing", lambda ws: _gen_argv(ws / "inputs" / "nope.toml", ws),
     ["does not exist", "check the path"], 2),
    # the model XML
    ("model-xml-missing", _toml_case(_replace(f'model = "{PENDULUM_XML}"',
                                              'model = "no_such_model.xml"')),
     ["key 'model'", "'no_such_model.xml' not found", "fix the path"], 2),
    ("model-xml-malformed", _xml_case("<mujoco><worldbody><body></mujoco>"),
     ["not valid MJCF", "XML parse error", "fix the XML file"], 2),
    ("model-xml-bad-attribute", _xml_case(
        '<mujoco><worldbody><body><joint name="hinge"/><geom size="a"/></body>'
        "</worldbody></mujoco>"),
     ["not valid MJCF", "bad format in attribute 'size'", "fix the XML file"], 2),
    ("model-xml-empty", _xml_case(""), ["not valid MJCF", "fix the XML file"], 2),
    # channels and joints the model lacks
    ("channel-joint-missing", _toml_case(_replace('kind = "cos_sin"\njoint = "hinge"',
                                                  'kind = "cos_sin"\njoint = "elbow"')),
     ["observation[0]", "joint 'elbow' is not in the model", "hinge"], 2),
    ("channel-needs-joint", _toml_case(_replace('kind = "cos_sin"\njoint = "hinge"\n',
                                                'kind = "cos_sin"\n')),
     ["observation[0]", "needs a 'joint' key"], 2),
    ("initial-state-joint-missing", _toml_case(_replace("qvel = { hinge", "qvel = { elbow")),
     ["initial_state.qvel.elbow", "no joint 'elbow'", "use one of hinge"], 2),
    # values that must be positive
    ("trajectories-zero-toml", _toml_case(_replace("trajectories = 12", "trajectories = 0"),
                                          cmd="run"),
     ["simulation.trajectories", "greater than 0", "fix the value"], 2),
    ("trajectories-negative-toml", _toml_case(_replace("trajectories = 12",
                                                       "trajectories = -5"), cmd="run"),
     ["simulation.trajectories", "greater than 0"], 2),
    ("trajectories-zero-cli", _run_case(fast=["-k", "0", "-q"]),
     ["'--trajectories'", "0 is not in the range x>=4", "dadbench run --help"], 2),
    ("trajectories-negative-cli", _run_case(fast=["-k", "-4", "-q"]),
     ["'--trajectories'", "-4 is not in the range x>=4"], 2),
    ("steps-zero", _toml_case(_replace("steps = 10", "steps = 0")),
     ["simulation.steps", "greater than or equal to 3"], 2),
    ("steps-negative", _toml_case(_replace("steps = 10", "steps = -3")),
     ["simulation.steps", "greater than or equal to 3"], 2),
    ("dt-zero", _toml_case(_replace("dt = 0.1", "dt = 0")),
     ["simulation.dt", "greater than 0"], 2),
    ("dt-negative", _toml_case(_replace("dt = 0.1", "dt = -0.1")),
     ["simulation.dt", "greater than 0"], 2),
    ("dt-not-multiple-of-timestep", _toml_case(_replace("dt = 0.1", "dt = 0.1234567")),
     ["simulation.dt", "not a whole multiple", "choose a multiple"], 2),
    ("iterations-negative-cli", _run_case(fast=["-k", "12", "-n", "-1", "-q"]),
     ["'--iterations'", "-1 is not in the range x>=0"], 2),
    ("iterations-negative-param", _run_case("--param", "iterations=-2",
                                            fast=["-k", "12", "-b", "linear", "-q"]),
     ["iterations must be >= 0"], 2),
    ("n-features-zero", _run_case("--base-param", "n_features=0",
                                  fast=["-k", "12", "-n", "1", "-q"]),
     ["base regressor 'rff'", "n_features must be positive", "check the --base-param"], 2),
    ("n-features-negative", _run_case("--base-param", "n_features=-5",
                                      fast=["-k", "12", "-n", "1", "-q"]),
     ["n_features must be positive, got -5"], 2),
    ("n-features-not-a-number", _run_case("--base-param", "n_features=abc",
                                          fast=["-k", "12", "-n", "1", "-q"]),
     ["base regressor 'rff'", "fails a trial fit", "invalid literal", "--base-param"], 2),
    ("sigma-zero", _run_case("--base-param", "sigma=0", fast=["-k", "12", "-n", "1", "-q"]),
     ["sigma must be positive"], 2),
    # a simulation that blows up (MuJoCo would silently reset it: auto-reset is off)
    ("simulation-unstable", _toml_case(GOOD_TOML + "\n[noise]\nprocess = 1e15\n"),
     ["simulation became unstable", "in 12 of 12 trajectories",
      "lower the initial-state ranges"], 1),
    # the split
    ("split-not-one", _toml_case(_replace("train = 0.5", "train = 0.4")),
     ["key 'split'", "must sum to 1, got 0.9", "adjust the fractions"], 2),
    ("split-fraction-out-of-range", _toml_case(_replace("train = 0.5", "train = 1.5")),
     ["key 'split.train'", "less than 1"], 2),
    # import paths
    ("import-module-missing", _run_case("--base", "nosuchpkg.mod:Reg",
                                        fast=["-k", "12", "-q"]),
     ["cannot import module 'nosuchpkg.mod'", "install the package"], 2),
    ("import-attr-missing", _run_case("--base", "sklearn.linear_model:NoSuchRidge",
                                      fast=["-k", "12", "-q"]),
     ["has no attribute 'NoSuchRidge'", "check the class name"], 2),
    ("import-not-a-class", _run_case("--base", "math:pi", fast=["-k", "12", "-q"]),
     ["'math:pi' is not a class", "name a regressor class"], 2),
    ("import-not-a-regressor", _run_case("--base", "collections:OrderedDict",
                                         fast=["-k", "12", "-q"]),
     ["has no fit/predict methods", "name a regressor class"], 2),
    ("import-transformer-not-regressor", _run_case(
        "--base", "sklearn.preprocessing:StandardScaler", fast=["-k", "12", "-q"]),
     ["has no fit/predict methods"], 2),
    # --base-param / --param the regressor or learner does not accept
    ("base-param-unknown-rff", _run_case("--base-param", "bogus=1",
                                         fast=["-k", "12", "-n", "1", "-q"]),
     ["base regressor 'rff' does not accept", "bogus", "check the --base-param names"], 2),
    ("base-param-unknown-linear", _run_case("--base-param", "bogus=1"),
     ["base regressor 'linear' does not accept", "bogus"], 2),
    ("base-param-unknown-sklearn", _run_case(
        "--base", "sklearn.linear_model:Ridge", "--base-param", "bogus=1",
        fast=["-k", "12", "-n", "1", "-q"]),
     ["does not accept", "bogus"], 2),
    ("base-param-invalid-sklearn", _run_case(
        "--base", "sklearn.ensemble:ExtraTreesRegressor", "--base-param", "n_estimators=0",
        fast=["-k", "12", "-n", "1", "-q"]),
     ["fails a trial fit", "n_estimators", "check --base and the --base-param values"], 2),
    ("base-param-no-equals", _run_case("--base-param", "n_features"),
     ["--base-param 'n_features' must look like name=value"], 2),
    ("learner-param-unknown", _run_case("--param", "bogus=3"),
     ["learner 'dad' has no parameter 'bogus'", "its parameters are"], 2),
    ("learner-param-invalid", _run_case("--param", "horizon=0"),
     ["horizon must be a positive integer"], 2),
    ("learner-param-not-a-number", _run_case("--param", "horizon=abc"),
     ["learner 'dad'", "invalid literal", "check the --param"], 2),
    ("learner-param-read-only-in-fit", _run_case("--param", "starts=foo"),
     ["learner 'dad'", "starts must be 'first' or 'every'", "check the --param values"], 2),
    ("learner-needs-another-base", lambda ws: ["run", "-t", "pendulum", "-l", "bptt", "-k",
                                               "12", "-b", "linear", "-q", "--out", ws / "out",
                                               "--cache-dir", ws / "cache"],
     ["learner 'bptt'", "needs the RFF base", "use --base rff"], 2),
    # --seed
    ("seed-not-integer", _run_case("--seed", "abc"),
     ["'--seed'", "'abc' is not a valid integer"], 2),
    ("seed-float", _run_case("--seed", "1.5"), ["'--seed'", "'1.5' is not a valid integer"], 2),
    ("seed-negative", _run_case("--seed", "-1"), ["'--seed'", "-1 is not in the range x>=0"],
     2),
    ("seed-not-integer-generate", lambda ws: _gen_argv("pendulum", ws, "--seed", "x1"),
     ["'--seed'", "'x1' is not a valid integer", "dadbench generate --help"], 2),
    # output folders that cannot be written (root ignores chmod: use a file and /proc)
    ("out-under-a-file", lambda ws: ["run", "-t", "pendulum", "-l", "dad", *FAST, "--out",
                                     _plain_file(ws) / "sub", "--cache-dir", ws / "cache"],
     ["cannot create output folder", "choose a writable folder with --out"], 2),
    ("out-in-proc", lambda ws: ["run", "-t", "pendulum", "-l", "dad", *FAST, "--out",
                                "/proc/dadbench-test", "--cache-dir", ws / "cache"],
     ["cannot create output folder '/proc/dadbench-test'", "choose a writable folder"], 2),
    ("out-is-proc", lambda ws: ["run", "-t", "pendulum", "-l", "dad", *FAST, "--out",
                                "/proc", "--cache-dir", ws / "cache"],
     ["output folder '/proc' is not writable", "choose a writable folder"], 2),
    ("generate-out-under-a-file", lambda ws: ["generate", "-t", "pendulum", "-k", "12",
                                              "--out", _plain_file(ws) / "d.npz"],
     ["cannot create output folder", "choose a writable folder"], 2),
    ("generate-out-in-proc", lambda ws: ["generate", "-t", "pendulum", "-k", "12",
                                         "--out", "/proc/d.npz"],
     ["'/proc' is not writable"], 2),
]


def _sweep(*extra, tasks="pendulum", learners="dad", bases="linear", seeds="1"):
    def build(ws):
        return ["sweep", "--tasks", tasks, "--learners", learners, "--bases", bases, "--seeds",
                seeds, "-k", "12", "-n", "1", "-q", "--jobs", "1", "--out", ws / "out",
                "--cache-dir", ws / "cache", *extra]
    return build


def _record(*extra, learners="dad", out="rec.rrd"):
    def build(ws):
        o = out if str(out).startswith("/") else ws / "out" / out
        return ["record", "-t", "pendulum", "-l", learners, "-k", "12", "-n", "1", "-b",
                "linear", "-q", "--cache-dir", ws / "cache", "-o", o, *extra]
    return build


# the surfaces added later: sweep (issue 4) and rerun recordings (issue 5)
CASES += [
    ("sweep-unknown-task", _sweep(tasks="pendulm"), ["unknown task 'pendulm'",
                                                     "did you mean"], 2),
    ("sweep-unknown-learner", _sweep(learners="dad,dadd"), ["unknown learner 'dadd'",
                                                            "did you mean 'dad'"], 2),
    ("sweep-unknown-base", _sweep(bases="linear,rf"), ["unknown base regressor 'rf'",
                                                       "did you mean 'rff'"], 2),
    ("sweep-base-param-invalid", _sweep("--base-param", "n_features=0", learners="dad,single-step",
                                        bases="rff", seeds="3"),
     ["n_features must be positive", "check the --base-param values"], 2),
    ("sweep-base-param-unknown", _sweep("--base-param", "bogus=1"),
     ["does not accept", "bogus"], 2),
    ("sweep-learner-param-invalid", _sweep("--param", "horizon=0"),
     ["horizon must be a positive integer"], 2),
    ("sweep-learner-param-unknown", _sweep("--param", "bogus=1"),
     ["no learner in the sweep has a parameter 'bogus'"], 2),
    ("sweep-seeds-not-integer", _sweep(seeds="abc"), ["--seeds 'abc'", "give a count"], 2),
    ("sweep-trajectories-zero", lambda ws: ["sweep", "--tasks", "pendulum", "-k", "0"],
     ["'--trajectories'", "0 is not in the range x>=4"], 2),
    ("sweep-jobs-zero", _sweep("--jobs", "0"), ["'--jobs'", "0 is not in the range x>=1"], 2),
    ("sweep-out-unwritable", lambda ws: [*_sweep()(ws)[:-4], "--out", "/proc",
                                         "--cache-dir", ws / "cache"],
     ["output folder '/proc' is not writable", "choose a writable folder"], 2),
    ("record-not-rrd", _record(out="rec.txt"), ["must end in .rrd", "--out run.rrd"], 2),
    ("record-unknown-learner", _record(learners="single-step,dadd"),
     ["unknown learner 'dadd'"], 2),
    ("record-out-unwritable", _record(out="/proc/x.rrd"), ["'/proc' is not writable"], 2),
    ("record-trajectory-not-integer", _record("-i", "abc"),
     ["--trajectory 'abc' is not an integer", "e.g. 0,3"], 2),
    ("run-rerun-not-rrd", _run_case("--rerun", "x.txt"), ["must end in .rrd"], 2),
    ("leaderboard-runs-missing", lambda ws: ["leaderboard", "--runs", ws / "inputs" / "nope",
                                             "--out", ws / "out", "-q"],
     ["runs folder", "does not exist", "pass --runs"], 2),
    ("leaderboard-out-unwritable", lambda ws: ["leaderboard", "--runs", ws / "inputs",
                                               "--out", "/proc", "-q", "--no-figures"],
     ["output folder '/proc' is not writable"], 2),
]


def _heli(pattern: str, repl: str):
    """A copy of the bundled helicopter task with one controller line changed."""
    import re

    from dadbench.paths import tasks_dir

    def build(ws):
        text = (tasks_dir() / "helicopter.toml").read_text()
        text = re.sub(r'(?m)^model = .*$', f'model = "{models_dir() / "helicopter.xml"}"', text)
        new, n = re.subn(pattern, repl, text, count=1, flags=re.M)
        assert n == 1, pattern
        return _gen_argv(_write(ws, "heli.toml", new), ws)[:3] + [
            "-k", "4", "--out", ws / "out" / "d.npz"]
    return build


# the helicopter's LQR controller table (issue 3)
CASES += [
    ("lqr-unknown-controller-type", _heli(r'^type = "lqr"', 'type = "lqrr"'),
     ["unknown controller type 'lqrr'", "did you mean 'lqr'"], 2),
    ("lqr-unknown-key", _heli(r"^(period = .*)$", r"\1\nbogus = 3"),
     ["unknown key 'controller.bogus'", "remove it"], 2),
    ("lqr-R-wrong-length", _heli(r"^R = \[.*\]", "R = [10.0, 10.0]"),
     ["key 'controller.R'", "one per actuator", "got 2"], 2),
    ("lqr-R-wrong-type", _heli(r"^R = \[.*\]", 'R = "ten"'),
     ["key 'controller.R'", "valid list", "fix the value"], 2),
    ("lqr-R-negative", _heli(r"^R = \[[^,]*,", "R = [-1.0,"),
     ["key 'controller.R'", "finite and > 0"], 2),
    ("lqr-Q-nan", _heli(r"^Q = \[[^,]*,", "Q = [nan,"),
     ["key 'controller.Q'", "finite and >= 0", "fix them"], 2),
    ("lqr-actuator-missing", _heli(r'"collective"\]', '"collectiv"]'),
     ["key 'controller.actuators'", "no actuator 'collectiv'", "use one of"], 2),
    ("lqr-period-zero", _heli(r"^period = .*$", "period = 0.0"),
     ["key 'controller.period'", "greater than 0"], 2),
]


def _plain_file(ws: Path) -> Path:
    p = ws / "inputs" / "a_plain_file"
    p.write_text("not a folder")
    return p


@pytest.mark.parametrize("case, build, words, exit_code", CASES, ids=[c[0] for c in CASES])
def test_catalogue(case, build, words, exit_code, ws, capsys):
    argv = build(ws)
    before = _files(ws)
    code, out, err = _cli(argv, capsys)
    _check_error(code, out, err, words, exit_code=exit_code)
    assert _files(ws) == before, f"{case} left files: {_files(ws) - before}"


def test_catalogue_cases_are_unique():
    ids = [c[0] for c in CASES]
    assert len(ids) == len(set(ids)) and len(ids) >= 80


# --------------------------------------------------------------------------------------
# user-supplied datasets (dadbench run --dataset)
# --------------------------------------------------------------------------------------
@pytest.fixture
def pendulum_npz(ws, capsys):
    """A small pendulum dataset written by 'dadbench generate' (then the outputs reset)."""
    code, _, err = _cli(["generate", "-t", "pendulum", "-k", "12", "--out",
                         ws / "inputs" / "pend.npz"], capsys)
    assert code == 0, err
    return ws / "inputs" / "pend.npz"


def _save_npz(path: Path, **arrays):
    np.savez(path, **arrays)
    return path


def _dataset_arrays(npz: Path) -> dict:
    with np.load(npz, allow_pickle=False) as z:
        return {k: z[k].copy() for k in z.files}


def _run_dataset(ws, npz, task="pendulum", *extra):
    return ["run", "-t", task, "-l", "dad", "-n", "1", "-b", "linear", "-q", "--out",
            ws / "out", "--cache-dir", ws / "cache", "--dataset", npz, *extra]


def test_supplied_dataset_runs_and_is_recorded(ws, pendulum_npz, capsys):
    code, out, err = _cli(_run_dataset(ws, pendulum_npz), capsys)
    assert code == 0, err
    (rec_path,) = (ws / "out").glob("*.json")
    rec = json.loads(rec_path.read_text())
    ds = load_dataset(pendulum_npz)
    assert rec["config"]["dataset_hash"] == ds.hash == rec["dataset"]["hash"]
    assert rec["dataset"]["supplied"] == str(pendulum_npz)
    assert rec["config"]["trajectories"] == 12
    assert not (ws / "cache").exists()  # nothing generated


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf"])
def test_supplied_dataset_with_nonfinite_values(ws, pendulum_npz, bad, capsys):
    a = _dataset_arrays(pendulum_npz)
    a["obs"][1, 3, 0] = float(bad)
    npz = _save_npz(ws / "inputs" / "bad.npz", **a)  # no sidecar: a user's own file
    before = _files(ws)
    code, out, err = _cli(_run_dataset(ws, npz), capsys)
    _check_error(code, out, err, ["bad.npz", "array 'obs' contains NaN or inf",
                                  "remove or repair those trajectories"])
    assert _files(ws) == before


def test_supplied_dataset_shape_mismatch_task(ws, pendulum_npz, capsys):
    before = _files(ws)
    code, out, err = _cli(_run_dataset(ws, pendulum_npz, "cartpole"), capsys)
    _check_error(code, out, err, ["state dimension 3 does not match the task's 5",
                                  "use the dataset with its own task"])
    assert _files(ws) == before


def test_supplied_dataset_channels_mismatch_task(ws, pendulum_npz, capsys):
    side = pendulum_npz.with_suffix(".json")
    meta = json.loads(side.read_text())
    meta["channels"] = ["a", "b", "c"]
    del meta["meta_sha256"]  # a hand-edited sidecar without its checksum: used unchecked
    side.write_text(json.dumps(meta))
    before = _files(ws)
    code, out, err = _cli(_run_dataset(ws, pendulum_npz), capsys)
    _check_error(code, out, err, ["channels ['a', 'b', 'c'] differ from task pendulum-v0",
                                  "use the dataset with its own task"])
    assert _files(ws) == before


@pytest.mark.parametrize("mutate, words", [
    (lambda a: a.update(states=a["states"][0], obs=a["obs"][0]),
     ["array 'states' has shape (", "expected (K, T, d)", "fix the file"]),
    (lambda a: a.update(states=a["states"][:, :2], obs=a["obs"][:, :2]),
     ["trajectories have 2 states, need at least 3"]),
    (lambda a: a.update(obs=a["obs"][:, :-1]), ["differ in shape"]),
    (lambda a: a.pop("split_val"), ["missing arrays ['split_val']"]),
    (lambda a: a.update(split_test=np.array([0, 99])), ["split 'test' is empty or out of range"]),
    (lambda a: a.update(split_test=a["split_train"][:1]),
     ["shares them with another split", "make the splits disjoint"]),
    (lambda a: a.update(split_test=a["split_test"].astype(float)),
     ["'split_test' has dtype float64", "save them as integers"]),
    (lambda a: a.update(states=a["states"].astype(str)), ["not real numbers"]),
], ids=["2d", "too-short", "obs-shape", "missing-array", "split-range", "split-overlap",
        "split-float", "strings"])
def test_supplied_dataset_malformed(ws, pendulum_npz, mutate, words, capsys):
    a = _dataset_arrays(pendulum_npz)
    mutate(a)
    npz = _save_npz(ws / "inputs" / "bad.npz", **a)
    before = _files(ws)
    code, out, err = _cli(_run_dataset(ws, npz), capsys)
    _check_error(code, out, err, words)
    assert _files(ws) == before


def test_supplied_dataset_with_pickled_objects_is_refused(ws, pendulum_npz, capsys):
    a = _dataset_arrays(pendulum_npz)
    a["extra"] = np.array([{"code": "would run on load"}], dtype=object)
    npz = _save_npz(ws / "inputs" / "pickled.npz", **a)  # np.savez pickles object arrays
    before = _files(ws)
    code, out, err = _cli(_run_dataset(ws, npz), capsys)
    _check_error(code, out, err, ["object arrays, which need pickle", "never loads pickle"])
    assert _files(ws) == before


def test_supplied_dataset_failing_its_checksum(ws, pendulum_npz, capsys):
    raw = bytearray(pendulum_npz.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    pendulum_npz.write_bytes(bytes(raw))
    before = _files(ws)
    code, out, err = _cli(_run_dataset(ws, pendulum_npz), capsys)
    _check_error(code, out, err, ["checksum does not match", "truncated or altered",
                                  "regenerate it with 'dadbench generate'"])
    assert _files(ws) == before


def test_supplied_dataset_not_npz(ws, capsys):
    npz = _write(ws, "junk.npz", "this is not a zip file")
    code, out, err = _cli(_run_dataset(ws, npz), capsys)
    _check_error(code, out, err, ["is not an .npz (zip) archive", "numpy.savez"])


def test_supplied_dataset_missing(ws, capsys):
    before = _files(ws)
    code, out, err = _cli(_run_dataset(ws, ws / "inputs" / "nope.npz"), capsys)
    _check_error(code, out, err, ["does not exist", "check the path"])
    assert _files(ws) == before


def test_supplied_dataset_with_trajectories_flag(ws, pendulum_npz, capsys):
    code, out, err = _cli(_run_dataset(ws, pendulum_npz, "pendulum", "-k", "12"), capsys)
    _check_error(code, out, err, ["--trajectories cannot be combined with --dataset",
                                  "drop one of them"])


# --------------------------------------------------------------------------------------
# the dataset cache: corrupt files are detected by checksum and regenerated with a warning
# --------------------------------------------------------------------------------------
def _cached_run(ws, capsys):
    code, out, err = _cli(["run", "-t", "pendulum", "-l", "single-step", "-k", "12", "-b",
                           "linear", "-q", "--json", "--out", ws / "out", "--cache-dir",
                           ws / "cache"], capsys)
    assert code == 0, err
    (rec_path,) = (ws / "out").glob("*.json")
    return json.loads(rec_path.read_text()), err


def _truncate(npz: Path, side: Path):
    npz.write_bytes(npz.read_bytes()[: npz.stat().st_size // 2])


def _flip_byte(npz: Path, side: Path):
    raw = bytearray(npz.read_bytes())
    raw[-200] ^= 0x01  # inside the last array's data: the zip still opens
    npz.write_bytes(bytes(raw))


def _garble_sidecar(npz: Path, side: Path):
    side.write_text(side.read_text()[:40])


def _drop_sidecar(npz: Path, side: Path):
    side.unlink()


def _empty_npz(npz: Path, side: Path):
    npz.write_bytes(b"")


@pytest.mark.parametrize("damage, words", [
    (_truncate, "checksum does not match"),
    (_flip_byte, "checksum does not match"),
    (_garble_sidecar, "metadata is not valid JSON"),
    (_drop_sidecar, "sidecar"),
    (_empty_npz, "checksum does not match"),
], ids=["truncated", "altered-byte", "sidecar-garbled", "sidecar-missing", "emptied"])
def test_corrupt_cache_is_regenerated_with_a_warning(ws, damage, words, capsys):
    rec1, _ = _cached_run(ws, capsys)
    npz = Path(rec1["dataset"]["cache_path"])
    assert rec1["dataset"]["cache_hit"] is False and npz.is_file()
    good_bytes = npz.read_bytes()
    damage(npz, npz.with_suffix(".json"))
    for p in (ws / "out").glob("*.json"):
        p.unlink()
    rec2, err = _cached_run(ws, capsys)
    warn = [ln for ln in err.splitlines() if ln.startswith("dadbench: warning:")]
    assert len(warn) == 1 and "dataset cache file is corrupt" in warn[0], err
    assert words in warn[0] and "regenerating it" in warn[0]
    assert "Traceback" not in err
    assert rec2["dataset"]["cache_regenerated"] is True
    assert rec2["dataset"]["hash"] == rec1["dataset"]["hash"]
    assert rec2["metrics"]["test"] == rec1["metrics"]["test"]
    assert npz.read_bytes() == good_bytes  # rewritten, byte for byte (fixed zip timestamps)
    load_dataset(npz, require_sidecar=True)  # and verifies again
    # the third run is a clean hit
    for p in (ws / "out").glob("*.json"):
        p.unlink()
    rec3, err3 = _cached_run(ws, capsys)
    assert rec3["dataset"]["cache_hit"] is True and "warning" not in err3


# --------------------------------------------------------------------------------------
# the real entry point, in a subprocess
# --------------------------------------------------------------------------------------
def _subprocess(argv, tmp_path):
    env = dict(os.environ, DADBENCH_CACHE=str(tmp_path / "cache"), OMP_NUM_THREADS="1",
               OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1", MUJOCO_GL="disable")
    return subprocess.run([sys.executable, "-m", "dadbench.cli", *map(str, argv)],
                          capture_output=True, text=True, env=env, timeout=120, check=False)


def test_real_entry_point_one_line_no_traceback(tmp_path):
    res = _subprocess(["run", "-t", "pendulum", "-l", "dad", "-k", "12", "--base-param",
                       "n_features=0", "--out", tmp_path / "out"], tmp_path)
    assert res.returncode == 2
    assert res.stderr.strip().splitlines() == [
        "dadbench: error: base regressor 'rff': n_features must be positive, got 0: check "
        "the --base-param values"]
    assert res.stdout == "" and not (tmp_path / "out").exists()
    assert not (tmp_path / "cache").exists()


def test_real_entry_point_debug_shows_traceback(tmp_path):
    res = _subprocess(["--debug", "run", "-t", "pendulm", "-l", "dad", "--out",
                       tmp_path / "out"], tmp_path)
    assert res.returncode != 0
    assert "Traceback" in res.stderr and "DadbenchError" in res.stderr
    assert "unknown task 'pendulm'" in res.stderr


def test_real_entry_point_usage_error(tmp_path):
    res = _subprocess(["run", "-t", "pendulum", "-l", "dad", "--seed", "abc"], tmp_path)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert res.stderr.strip().splitlines() == [
        "dadbench: error: Invalid value for '--seed' / '-s': 'abc' is not a valid integer "
        "range. (see 'dadbench run --help')"]


def test_unwritable_explicit_cache_is_an_error(ws, capsys):
    """A cache folder the user named (--cache-dir) that cannot be written is an error that
    names the flag, before any work; nothing is left behind."""
    blocker = _plain_file(ws)
    before = _files(ws)
    code, out, err = _cli(["run", "-t", "pendulum", "-l", "single-step", "-k", "12", "-b",
                           "linear", "-q", "--out", ws / "out", "--cache-dir",
                           blocker / "cache"], capsys)
    _check_error(code, out, err, ["cannot create output folder", "--cache-dir (or "
                                  "DADBENCH_CACHE)"])
    assert _files(ws) == before


def test_unwritable_default_cache_is_a_warning_not_a_failure(ws, capsys, monkeypatch):
    """The default cache (the user cache dir) is an optimisation: if it cannot be written
    the run goes on, and says so once."""
    blocker = _plain_file(ws)
    monkeypatch.delenv("DADBENCH_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    code, out, err = _cli(["run", "-t", "pendulum", "-l", "single-step", "-k", "12", "-b",
                           "linear", "-q", "--json", "--out", ws / "out"], capsys)
    assert code == 0, err
    warn = [ln for ln in err.splitlines() if ln.startswith("dadbench: warning:")]
    assert len(warn) == 1 and "could not write the dataset cache" in warn[0], err
    assert json.loads(out)["test_nrmse_pct"] > 0 and len(list((ws / "out").glob("*.json"))) == 1
