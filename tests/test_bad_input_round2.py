"""The hostile catalogue, round 2 (issue 18): what a user trying to make dadbench lie, lose
data or run away with the machine still tried after round 1.

Every case goes through the real entry point in-process (``dadbench.cli.main``) and checks
the exit code, ONE line ``dadbench: error: <problem>: <fix>``, and that nothing was left
behind (no record, dataset, cache file or folder). The groups are those of the issue
(docs/reliability.md counts them); :data:`GROUPS` maps each case to its group.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from _cli_helper import run_cli as _cli
from test_bad_input import FAST, GOOD_TOML, PENDULUM_XML, _check_error, _files, _replace, _write
from test_bad_input import _run_argv as _run
from test_bad_input import _run_case as run
from test_bad_input import _xml_case as xml

from dadbench.budget import MEMORY_ENV
from dadbench.paths import models_dir


@pytest.fixture
def ws(tmp_path, monkeypatch):
    (tmp_path / "inputs").mkdir()
    monkeypatch.setenv("DADBENCH_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv(MEMORY_ENV, "")  # --max-memory sets it in-process: restored after
    monkeypatch.chdir(tmp_path / "inputs")  # a stray MUJOCO_LOG.TXT would show up here
    return tmp_path


def _gen(task, ws, *extra, k="12"):
    return ["generate", "--task", task, "-k", k, "--out", ws / "out" / "d.npz", *extra]


def toml(text, cmd="generate", fast=FAST):
    def build(ws):
        p = _write(ws, "task.toml", text)
        return _gen(p, ws) if cmd == "generate" else _run(p, ws, fast=fast)
    return build


def sub(old, new, cmd="generate", fast=FAST):
    return toml(_replace(old, new), cmd, fast)


def sweep(*extra, tasks="pendulum", learners="dad", bases="linear", seeds="1"):
    def build(ws):
        return ["sweep", "--tasks", tasks, "--learners", learners, "--bases", bases,
                "--seeds", seeds, "-k", "12", "-n", "1", "-q", "--jobs", "1", "--out",
                ws / "out", "--cache-dir", ws / "cache", *extra]
    return build


PEND_XML_TEXT = PENDULUM_XML.read_text()
CASES: list[tuple[str, str, object, list[str], int]] = []  # (group, id, build, words, code)


def add(group, cid, build, words, code=2):
    CASES.append((group, cid, build, words, code))


# 1. values that pass validation and crash later, or run away ---------------------------
for val in ("inf", "-inf", "nan", "+inf"):
    add(1, f"dt-{val}", sub("dt = 0.1", f"dt = {val}"), ["simulation.dt", "finite"])
    add(1, f"sensor-noise-{val}", sub("[split]", f"[noise]\nsensor = {val}\n\n[split]"),
        ["noise.sensor"])
    add(1, f"process-noise-{val}", sub("[split]", f"[noise]\nprocess = {val}\n\n[split]"),
        ["noise.process"])
    add(1, f"split-train-{val}", sub("train = 0.5", f"train = {val}"), ["split.train"])
    add(1, f"start-range-{val}", sub("qpos = { hinge = [-3.0, 3.0] }",
                                     f"qpos = {{ hinge = [-3.0, {val}] }}"),
        ["initial_state.qpos.hinge"])
for big in ("1e12", "1e5", "-1e7", "1e300"):
    add(1, f"start-range-huge-{big}", sub("qvel = { hinge = [-1.0, 1.0] }",
                                          f"qvel = {{ hinge = [-1.0, {big}] }}"
                                          if not big.startswith("-") else
                                          f"qvel = {{ hinge = [{big}, 1.0] }}"),
        ["initial_state", "beyond +-10000", "give a physical range"])
for big in ("11", "1e6", "100.5"):
    add(1, f"sensor-noise-too-big-{big}", sub("[split]", f"[noise]\nsensor = {big}\n\n[split]"),
        ["noise.sensor", "less than or equal to 10"])
for dt in ("1e300", "1e9", "12345.6"):
    add(1, f"dt-runs-away-{dt}", sub("dt = 0.1", f"dt = {dt}"),
        ["simulation.dt", "model timesteps", "lower dt"])
for k in ("3", "2", "1"):
    add(1, f"k-{k}-too-few", run(fast=["-k", k, "-q"]), ["'--trajectories'", "x>=4"])
for traj in ("3", "2"):
    add(1, f"toml-trajectories-{traj}-leave-no-training", sub(
        "trajectories = 12", f"trajectories = {traj}", cmd="run",
        fast=["-n", "1", "-b", "linear", "-q"]),
        ["trajectories leave", "use more trajectories"])
add(1, "split-leaves-one-for-training", lambda ws: _gen(_write(ws, "task.toml", _replace(
    "train = 0.5\nval = 0.25\ntest = 0.25", "train = 0.05\nval = 0.475\ntest = 0.475")),
    ws), ["leave 0 for training", "use more trajectories"])


def _pend_with_timestep(ts: str) -> str:
    import re
    text = PEND_XML_TEXT
    if "timestep=" in text:
        return re.sub(r'timestep="[^"]*"', f'timestep="{ts}"', text, count=1)
    return text.replace(">", f'><option timestep="{ts}"/>', 1)


for ts in ("0", "0.0"):
    add(1, f"mjcf-timestep-{ts}", lambda ws, ts=ts: xml(_pend_with_timestep(ts))(ws),
        ["timestep is 0", "set <option timestep"])

# 2. sizes with no upper bound ------------------------------------------------------------
for k in ("1000000000", "50000000", "123456789"):
    add(2, f"k-{k}-memory", run(fast=["-k", k, "-n", "1", "-b", "linear", "-q"]),
        ["needs about", "GB of memory", "--max-memory GB"])
    add(2, f"generate-k-{k}-memory", lambda ws, k=k: _gen("pendulum", ws, k=k),
        ["needs about", "--max-memory GB"])
for steps in ("1000000000", "300000000"):
    add(2, f"steps-{steps}-memory", sub("steps = 10", f"steps = {steps}", cmd="run"),
        ["needs about", "fewer trajectories (-k) or steps"])
    add(2, f"generate-steps-{steps}-memory", sub("steps = 10", f"steps = {steps}"),
        ["needs about"])
for seeds in ("100000000", "10001", "0-99999999"):
    add(2, f"sweep-seeds-{seeds}", sweep(seeds=seeds), ["--seeds", "more than 10000"])
for gb in ("0.000001", "0.0001"):
    add(2, f"max-memory-{gb}-refuses", run("--max-memory", gb), ["needs about",
                                                                "--max-memory"])
for gb in ("0", "-1", "abc", "inf", "nan"):
    add(2, f"max-memory-bad-{gb}", run("--max-memory", gb),
        ["--max-memory", "not a positive number of gigabytes"])

# 3. a non-finite or absurd score -----------------------------------------------------------
# (datasets: see test_huge_values_in_a_dataset_are_refused below)

# 4 / 5 / 11: the cache, atomic writes, records: tests below (they need two runs)

# 7. bad values accepted -------------------------------------------------------------------
for val in ("Infinity", "-Infinity", "NaN", "1e999", "[1, Infinity]"):
    add(7, f"base-param-alpha-{val}", run("--base-param", f"alpha={val}"),
        ["--base-param", "is not a finite number", "give a finite value"])
    add(7, f"param-{val}", run("--param", f"horizon={val}"), ["--param", "not a finite"])
for val in ("-1", "-1e-9", "\"x\"", "true"):
    add(7, f"base-param-alpha-linear-{val}", run("--base-param", f"alpha={val}"),
        ["alpha must be a finite number >= 0", "--base-param"])
for val in ("-1", "-0.5"):
    add(7, f"base-param-alpha-rff-{val}", run("--base-param", f"alpha={val}",
                                              fast=["-k", "12", "-n", "1", "-q"]),
        ["base regressor 'rff'", "alpha must be a finite number >= 0"])
for name, val in (("iterations", "2.5"), ("iterations", "0.5"), ("iterations", "1.0001"),
                  ("horizon", "2.5"), ("horizon", "1e-3")):
    add(7, f"param-{name}-{val}", run("--param", f"{name}={val}",
                                      fast=["-k", "12", "-b", "linear", "-q"]),
        [f"parameter {name} takes an integer", "check the --param values"])
for seeds in ("5-2", "9-0", ",", ",,", "-3", "0", "0,-1", "-1-4", "1.5", "a-b", "2-"):
    add(7, f"sweep-seeds-{seeds}", sweep(seeds=seeds), ["--seeds"])
for flag in ("--tasks", "--learners", "--bases"):
    for val in (",", " , ,"):
        add(7, f"sweep{flag}-{val.strip()}-empty", lambda ws, flag=flag, val=val: [
            *sweep()(ws), flag, val], [flag, "names nothing"])
for val in ("", ","):
    add(7, f"record-learner-empty-{val}", lambda ws, val=val: [
        "record", "-t", "pendulum", "-l", val, "-k", "12", "-q", "-o", ws / "out" / "r.rrd"],
        ["--learner"])
for sd in ("-1", "x", "1.5"):
    add(7, f"generate-seed-{sd}", lambda ws, sd=sd: _gen("pendulum", ws, "--seed", sd),
        ["'--seed'"])

# 8. import paths ---------------------------------------------------------------------------
for path, words in [
    ("sklearn.cluster:KMeans", ["is not a scikit-learn regressor", "clusterer"]),
    ("sklearn.cluster:MiniBatchKMeans", ["is not a scikit-learn regressor", "clusterer"]),
    ("sklearn.linear_model:LogisticRegression", ["classifier"]),
    ("sklearn.ensemble:RandomForestClassifier", ["classifier"]),
    ("sklearn.neighbors:KNeighborsClassifier", ["classifier"]),
    ("sklearn.svm:SVC", ["classifier"]),
    ("sklearn.mixture:GaussianMixture", ["is not a scikit-learn regressor"]),
    ("sklearn.ensemble:IsolationForest", ["is not a scikit-learn regressor"]),
    ("sklearn.pipeline:Pipeline", ["is not a scikit-learn regressor"]),
    ("sklearn.decomposition:PCA", ["has no fit/predict methods"]),
    ("subprocess:Popen", ["has no fit/predict methods"]),
    ("subprocess:run", ["is not a class", "function"]),
    ("os:system", ["is not a class", "function"]),
    ("builtins:print", ["is not a class"]),
    ("builtins:eval", ["is not a class"]),
    ("shutil:rmtree", ["is not a class", "function"]),
    ("os:environ", ["is not a class"]),
    ("math:pi", ["is not a class"]),
    ("builtins:dict", ["has no fit/predict methods"]),
    ("pathlib:Path", ["has no fit/predict methods"]),
    ("threading:Thread", ["has no fit/predict methods"]),
    ("sklearn:__version__", ["is not a class"]),
    ("sklearn.base:BaseEstimator", ["has no fit/predict methods"]),
    (":Ridge", ["is not an import path"]),
    ("sklearn.linear_model:", ["is not an import path"]),
    ("sklearn..linear_model:Ridge", ["cannot import module"]),
    ("sklearn.linear_model:Ridge.nope", ["has no attribute"]),
]:
    add(8, f"import-{path}", run("--base", path, fast=["-k", "12", "-q"]),
        [f"base regressor {path!r}", "name a"] if "import path" not in words[0]
        and "cannot import" not in words[0] and "no attribute" not in words[0] else words,
        2)
    CASES[-1] = (*CASES[-1][:3], sorted(set(CASES[-1][3]) | set(words)), 2)

# 9. order of checks ------------------------------------------------------------------------
add(9, "sweep-ray-missing", sweep("--executor", "ray"),
    ["the ray executor needs Ray", "--executor local"])
add(9, "sweep-ray-missing-many-cells", sweep("--executor", "ray", seeds="50"),
    ["the ray executor needs Ray"])
for pos in ("end", "middle"):
    add(9, f"debug-after-command-{pos}", lambda ws, pos=pos: (
        ["run", "--debug", "-t", "pendulm", "-l", "dad"] if pos == "middle" else
        ["run", "-t", "pendulm", "-l", "dad", "--debug"]), ["__raises__"], 2)

# 10. misleading messages -------------------------------------------------------------------
add(10, "cache-dir-under-a-file", lambda ws: [*_run("pendulum", ws)[:-2], "--cache-dir",
                                             _blocker(ws) / "c"],
    ["--cache-dir (or DADBENCH_CACHE)"])
add(10, "cache-dir-is-proc", lambda ws: [*_run("pendulum", ws)[:-2], "--cache-dir", "/proc"],
    ["'/proc' is not writable", "--cache-dir"])


add(10, "controller-unknown-names-file-and-key", sub("[split]", '[controller]\ntype = "pid"\n'
                                                     "\n[split]"),
    ["task.toml: key 'controller.type'", "unknown controller type 'pid'", "known"])
add(10, "policy-unknown-names-file-and-key", sub("[split]", '[policy]\ntype = "randomm"\n'
                                                 "\n[split]"),
    ["task.toml: key 'policy.type'", "unknown policy type 'randomm'"])
add(10, "sweep-cache-dir-under-a-file", lambda ws: [*sweep()(ws)[:-2], "--cache-dir",
                                                   _blocker(ws) / "c"],
    ["--cache-dir (or DADBENCH_CACHE)"])


def _blocker(ws: Path) -> Path:
    p = ws / "inputs" / "a_plain_file"
    p.write_text("not a folder")
    return p


# 12. tasks ---------------------------------------------------------------------------------
add(12, "list-task-file-missing", lambda ws: ["list", "--task", ws / "inputs" / "nope.toml"],
    ["does not exist", "check the path"])
add(12, "list-task-file-invalid", lambda ws: ["list", "--task", _write(ws, "t.toml", "x = [")],
    ["not valid TOML"])
for bad in ("pendulum-v9", "cartpol", "heli"):
    add(12, f"unknown-task-{bad}", run(task=bad), [f"unknown task {bad!r}"])

GROUP_NAMES = {
    1: "values that pass validation and crash later, or run away",
    2: "sizes with no upper bound",
    3: "a non-finite score",
    4: "the cache trusts its file names",
    5: "writes that are not all-or-nothing",
    6: "MuJoCo's own output",
    7: "bad values accepted",
    8: "import paths",
    9: "order of checks",
    10: "misleading messages",
    11: "records and the checkout",
    12: "tasks",
}


@pytest.mark.parametrize("group, case, build, words, code", CASES,
                         ids=[c[1] for c in CASES])
def test_catalogue(group, case, build, words, code, ws, capsys):
    argv = build(ws)
    before = _files(ws)
    if words == ["__raises__"]:  # --debug after the command: the traceback, not click's
        with pytest.raises(Exception, match="unknown task 'pendulm'"):
            _cli(argv, capsys)
    else:
        got = _cli(argv, capsys)
        _check_error(*got, words, exit_code=code)
    assert _files(ws) == before, f"{case} left files: {_files(ws) - before}"
    assert not Path("MUJOCO_LOG.TXT").exists()


def test_catalogue_ids_unique_and_counted():
    ids = [c[1] for c in CASES]
    assert len(ids) == len(set(ids))


# --------------------------------------------------------------------------------------
# cases that need a file made by dadbench first
# --------------------------------------------------------------------------------------
@pytest.fixture
def npz(ws, capsys):
    code, _, err = _cli(["generate", "-t", "pendulum", "-k", "12", "--out",
                         ws / "inputs" / "pend.npz"], capsys)
    assert code == 0, err
    return ws / "inputs" / "pend.npz"


def _arrays(p):
    with np.load(p, allow_pickle=False) as z:
        return {k: z[k].copy() for k in z.files}


@pytest.mark.parametrize("value", [1e160, -1e20, 1e16])
def test_huge_values_in_a_dataset_are_refused(ws, npz, value, capsys):
    """Group 3: values near 1e160 gave a NaN score with exit 0; now refused up front."""
    a = _arrays(npz)
    a["states"][0, 1, 0] = value
    a["obs"][0, 1, 0] = value
    np.savez(ws / "inputs" / "big.npz", **a)
    before = _files(ws)
    got = _cli(["run", "-t", "pendulum", "-l", "dad", "-n", "1", "-b", "linear", "-q",
                "--out", ws / "out", "--dataset", ws / "inputs" / "big.npz"], capsys)
    _check_error(*got, ["beyond +-1e+15", "rescale the data"])
    assert _files(ws) == before


def test_nonfinite_score_counts_as_divergence():
    """Group 3: a NaN per-trajectory score is a divergence (from step 1), never silent."""
    from dadbench.model.metrics import evaluate
    from dadbench.model.rollout import RolloutResult

    class Bad:
        def simulate(self, truth, inputs=None):
            s = truth.copy()
            s[0, 1:] = np.nan
            return RolloutResult(states=s, diverged_at=np.full(len(truth), -1))

        def predict(self, X, U=None):
            return X

    truth = np.random.default_rng(0).normal(size=(3, 5, 2))
    m = evaluate(Bad(), truth)
    assert m["divergence_steps"] == [1, -1, -1] and m["diverged_fraction"] == 1 / 3


def test_sidecar_edit_is_detected(ws, npz, capsys):
    """Group 4: editing a channel name in the sidecar no longer renames the metrics."""
    side = npz.with_suffix(".json")
    meta = json.loads(side.read_text())
    meta["channels"][0] = "renamed"
    side.write_text(json.dumps(meta))
    before = _files(ws)
    got = _cli(["run", "-t", "pendulum", "-l", "dad", "-n", "1", "-b", "linear", "-q",
                "--out", ws / "out", "--dataset", npz], capsys)
    _check_error(*got, ["does not match its checksum", "the sidecar was edited"])
    assert _files(ws) == before


def _cache_run(ws, capsys, seed=0):
    code, out, err = _cli(["run", "-t", "pendulum", "-l", "single-step", "-k", "12", "-b",
                           "linear", "-q", "--json", "--seed", str(seed), "--out",
                           ws / f"out{seed}", "--cache-dir", ws / "cache"], capsys)
    assert code == 0, err
    (p,) = (ws / f"out{seed}").glob("*.json")
    return json.loads(p.read_text()), err


def test_cache_file_copied_over_another_key_is_caught(ws, capsys):
    """Group 4: a cache pair copied over another seed's is regenerated, not trusted."""
    r0, _ = _cache_run(ws, capsys, 0)
    r1, _ = _cache_run(ws, capsys, 1)
    p0, p1 = Path(r0["dataset"]["cache_path"]), Path(r1["dataset"]["cache_path"])
    for suffix in (".npz", ".json"):
        p1.with_suffix(suffix).write_bytes(p0.with_suffix(suffix).read_bytes())
    for p in (ws / "out1").glob("*.json"):
        p.unlink()
    again, err = _cache_run(ws, capsys, 1)
    assert "holds the dataset of cache key" in err and "regenerating it" in err
    assert again["dataset"]["hash"] == r1["dataset"]["hash"] != r0["dataset"]["hash"]
    assert again["metrics"]["test"] == r1["metrics"]["test"]


def test_fresh_and_cached_records_are_identical(ws, capsys):
    """Group 11: a record from a cached dataset equals the fresh one, timings and paths
    aside (dataset.meta had 3 more fields when cached)."""
    fresh, _ = _cache_run(ws, capsys, 0)
    for p in (ws / "out0").glob("*.json"):
        p.unlink()
    cached, _ = _cache_run(ws, capsys, 0)
    assert cached["dataset"]["cache_hit"] is True and fresh["dataset"]["cache_hit"] is False

    def strip(r):
        r = json.loads(json.dumps(r))
        for k in ("created", "timings", "path", "command"):
            r.pop(k, None)
        for k in ("cache_hit", "cache_path", "cache_regenerated"):
            r["dataset"].pop(k, None)
        for h in r.get("history") or []:
            h.pop("fit_seconds", None)
        return r
    assert strip(fresh) == strip(cached)
    assert fresh["dataset"]["meta"] == cached["dataset"]["meta"]


def test_blas_list_order_is_stable():
    from dadbench.results.records import machine_info

    a, b = machine_info(), machine_info()
    assert a.get("blas") == b.get("blas")
    blas = a.get("blas") or []
    assert blas == sorted(blas, key=lambda d: json.dumps(d, sort_keys=True))


def test_dataset_pair_is_written_as_one_unit(ws, monkeypatch):
    """Group 5: a failure while renaming the pair leaves neither file (no .npz alone)."""
    import os

    from dadbench import fileio
    from dadbench.data.dataset import Dataset, save_dataset

    ds = Dataset(states=np.zeros((4, 3, 2)), obs=np.zeros((4, 3, 2)),
                 splits={"train": np.array([0, 1]), "val": np.array([2]),
                         "test": np.array([3])})
    real = os.replace
    calls = []

    def flaky(src, dst):
        calls.append(dst)
        if str(dst).endswith(".json"):
            raise OSError(28, "No space left on device")
        return real(src, dst)
    monkeypatch.setattr(fileio.os, "replace", flaky)
    with pytest.raises(Exception, match="No space left"):
        save_dataset(ds, ws / "out" / "d.npz")
    monkeypatch.setattr(fileio.os, "replace", real)
    assert not (ws / "out" / "d.npz").exists() and not (ws / "out" / "d.json").exists()
    assert [p.name for p in (ws / "out").iterdir()] == []


def test_failed_run_leaves_no_new_out_folder(ws, capsys):
    """Group 5: an error after the checks (an unstable simulation) removes the new --out
    folder and the new cache folder."""
    p = _write(ws, "u.toml", GOOD_TOML + "\n[noise]\nprocess = 1e15\n")
    before = _files(ws)
    got = _cli(_run(p, ws, fast=["-k", "12", "-n", "1", "-b", "linear", "-q"]), capsys)
    _check_error(*got, ["simulation became unstable"], exit_code=1)
    assert _files(ws) == before and not (ws / "out").exists() and not (ws / "cache").exists()


def test_mujoco_warnings_are_one_line_and_no_log_file(ws, capsys):
    """Group 6: a diverging simulation printed ~200 MuJoCo warnings and wrote
    MUJOCO_LOG.TXT; now the one error line is all, and no log file."""
    p = _write(ws, "u.toml", GOOD_TOML + "\n[noise]\nprocess = 1e15\n")
    code, out, err = _cli(_gen(p, ws), capsys)
    assert code == 1 and len(err.strip().splitlines()) == 1 and "WARNING" not in err + out
    assert not (ws / "inputs" / "MUJOCO_LOG.TXT").exists()


def test_mujoco_warning_summary_is_one_line():
    import warnings

    import mujoco

    from dadbench.sim import mjlog

    m = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><joint type="hinge"/><geom size="0.1"/></body>'
        "</worldbody></mujoco>")
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    d = mujoco.MjData(m)
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        with mjlog.captured():
            for _ in range(50):
                d.qvel[:] = 1e30
                mujoco.mj_step(m, d)
    assert len(got) == 1 and "MuJoCo warned" in str(got[0].message)
    assert "Time =" not in str(got[0].message)


def test_missing_joint_in_initial_state_warns(ws, capsys):
    """Group 12: joints left out of [initial_state] start at rest: one warning."""
    p = _write(ws, "cp.toml", (Path(models_dir()).parent / "tasks" / "cartpole.toml")
               .read_text().replace("slider = [-0.5, 0.5], ", "").replace(
                   "slider = [-6.0, 6.0], ", "").replace(
                   'model = "cartpole.xml"', f'model = "{models_dir() / "cartpole.xml"}"'))
    code, out, err = _cli(["list", "--task", p], capsys)
    assert code == 0, err
    assert "joints slider are not in [initial_state]" in err


@pytest.mark.parametrize("text", [
    GOOD_TOML.replace("[initial_state]\nqpos = { hinge = [-3.0, 3.0] }\n"
                      "qvel = { hinge = [-1.0, 1.0] }\n", ""),
    GOOD_TOML.replace("qpos = { hinge = [-3.0, 3.0] }\nqvel = { hinge = [-1.0, 1.0] }\n", ""),
], ids=["no-table", "empty-table"])
def test_no_initial_state_variety_warns(ws, text, capsys):
    """Group 12: with no start range, noise or policy, every trajectory is the same (it
    scored 0.000 % silently): one warning that says so and names the fix."""
    p = _write(ws, "same.toml", text)
    code, out, err = _cli(["list", "--task", p], capsys)
    assert code == 0, err
    warn = [ln for ln in err.splitlines() if ln.startswith("dadbench: warning:")]
    assert len(warn) == 1 and "every trajectory is the same" in warn[0]
    assert "add an [initial_state] table" in warn[0]


def test_list_shows_a_task_file(ws, capsys):
    p = _write(ws, "probe.toml", GOOD_TOML)
    code, out, err = _cli(["list", "--task", p, "--hash"], capsys)
    assert code == 0 and "probe-v0" in out
    # a file given by path with --hash also shows its splits and its seed-0 dataset hash
    # (issue 20; only behind --hash since issue 31: it generates the dataset)
    from dadbench.data import load_or_generate
    from dadbench.tasks import load_task
    ds, _ = load_or_generate(load_task(p).validate(), seed=0)
    sizes = ", ".join(f"{k} {len(v)}" for k, v in ds.splits.items())
    assert f"splits: {sizes}; seed-0 dataset hash {ds.hash}" in out


def test_tasks_env_folder_is_discovered(ws, monkeypatch, capsys):
    """Group 12: DADBENCH_TASKS (and ./tasks) make a dropped TOML visible by id."""
    folder = ws / "mytasks"
    folder.mkdir()
    (folder / "probe.toml").write_text(GOOD_TOML)
    monkeypatch.setenv("DADBENCH_TASKS", str(folder))
    code, out, err = _cli(["list"], capsys)
    assert code == 0 and "probe-v0" in out
    monkeypatch.delenv("DADBENCH_TASKS")
    (ws / "inputs" / "tasks").mkdir()
    (ws / "inputs" / "tasks" / "probe.toml").write_text(GOOD_TOML)
    code, out, err = _cli(["list"], capsys)  # cwd is ws/inputs: ./tasks
    assert code == 0 and "probe-v0" in out


def test_run_default_out_is_gitignored_scratch(ws, capsys):
    """Group 11: `dadbench run` without --out writes under results/scratch/runs, never
    over a committed record in results/runs/."""
    code, out, err = _cli(["run", "-t", "pendulum", "-l", "single-step", "-k", "12", "-b",
                           "linear", "-q", "--cache-dir", ws / "cache"], capsys)
    assert code == 0, err
    assert list((ws / "inputs" / "results" / "scratch" / "runs").glob("*.json"))
    assert not (ws / "inputs" / "results" / "runs").exists()


def test_memory_env_var_is_read(monkeypatch, ws, capsys):
    monkeypatch.setenv(MEMORY_ENV, "0.000001")
    got = _cli(_gen("pendulum", ws), capsys)
    _check_error(*got, ["needs about", f"{MEMORY_ENV}=0.000001"])


def test_reliability_doc_counts_match():
    """docs/reliability.md lists the groups with their catalogue counts: they stay true."""
    import collections
    import re

    doc = (Path(__file__).resolve().parent.parent / "docs" / "reliability.md").read_text()
    counts = collections.Counter(g for g, *_ in CASES)
    for g, name in GROUP_NAMES.items():
        m = re.search(rf"^\| {g} \| {re.escape(name)} \| (\d+) \|", doc, re.M)
        assert m, f"group {g} missing from docs/reliability.md"
        assert int(m.group(1)) == counts.get(g, 0), (g, m.group(1), counts.get(g, 0))
    assert f"catalogue holds {len(CASES)} cases" in doc
