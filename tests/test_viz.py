"""Rerun recordings, read back with rerun's own reader (``rerun.chunk.RrdReader``)."""

import json
from collections import defaultdict

import mujoco
import numpy as np
import pytest
from _cli_helper import run_cli as _run

from dadbench import viz
from dadbench.data import load_or_generate
from dadbench.model.metrics import running_nrmse_pct, trajectory_nrmse
from dadbench.tasks import discover_tasks, get_task, load_task
from dadbench.viz import recording, viewer

pytest.importorskip("pyarrow")
from rerun.chunk import RrdReader  # noqa: E402

FAST = ["--base-param", "n_features=40", "--base-param", "sigma=2.0",
        "--base-param", "alpha=0.001"]  # no tuning: seconds, not minutes
TASKS = sorted(discover_tasks())


def read_rrd(path):
    """entity path -> list of its chunks' record batches; plus the schema's entity paths."""
    reader = RrdReader(path)
    store = reader.store()
    chunks = defaultdict(list)
    for ch in store.stream():
        chunks[ch.entity_path].append(ch.to_record_batch())
    return reader, set(store.schema().entity_paths()), chunks


def column(batches, name, *, instances=False):
    """All rows of component ``name`` as an array: (rows,) + one instance's shape, or
    (rows, instances, ...) with ``instances=True``."""
    rows = [r for b in batches if name in b.schema.names for r in b.column(name).to_pylist()]
    return np.array(rows if instances else [r[0] for r in rows], dtype=np.float64)


def series_names(batches):
    return [n for b in batches if "SeriesLines:names" in b.schema.names
            for n in b.column("SeriesLines:names").to_pylist()[0]]


def timeline(batches, name):
    return np.concatenate([b.column(name).to_numpy() for b in batches if name in b.schema.names])


def _kinematics(model, qpos):
    d = mujoco.MjData(model)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(model, d)
    return d.xpos.copy(), d.xquat.copy()


def _explicit_qpos(task, x):
    """qpos of one state written out by hand for the default tasks (no channel code)."""
    if task.name.startswith("pendulum"):
        return np.array([np.arctan2(x[1], x[0])])
    if task.name.startswith("cartpole"):
        return np.array([x[0], np.arctan2(x[2], x[1])])
    q = task.model.qpos0.copy()[None, :]
    off = 0
    # other tasks: one state at a time through each channel (a video task has PCA states
    # and no joint channels: its scene stays at qpos0, as viz.kinematics draws it)
    for ch in getattr(task, "channels", ()):
        ch.write_qpos(x[None, off:off + ch.dim], q)
        off += ch.dim
    return q[0]


@pytest.mark.parametrize("tid", TASKS)
def test_record_roundtrip_every_task(tid, tmp_path, capsys):
    out = tmp_path / "rec.rrd"
    code, stdout, err = _run(["record", "-t", tid, "-l", "single-step,dad", "-k", "30",
                              "-n", "2", "-i", "0,2", "-o", str(out), "-q", *FAST], capsys)
    assert code == 0, err
    assert "wrote" in stdout and str(out) in stdout
    task = get_task(tid)
    m = task.model
    T = task.spec.simulation.steps
    reader, paths, chunks = read_rrd(out)
    assert len(reader.blueprints()) == 1  # the layout travels with the data

    bodies = [viz.path_part(m.body(b).name or f"body{b}") for b in range(1, m.nbody)]
    chans = [viz.path_part(c) for c in task.channel_names]
    learners = ["single-step", "dad"]
    for k in (0, 2):
        r = f"/traj_{k}"
        for who in ["truth", *learners]:
            assert f"{r}/scene/trace/{who}" in paths
            for b in bodies:
                assert f"{r}/scene/{who}/{b}" in paths
        for lrn in learners:
            assert f"{r}/nrmse/{lrn}" in paths
        for c in chans:  # one series per source, named in the legend
            assert series_names(chunks[f"{r}/series/{c}"]) == ["truth", *learners]
            assert series_names(chunks[f"{r}/error/{c}"]) == [f"{n} - truth" for n in learners]
            # DaD may return any iterate, 0 included: one of them is marked "(returned)"
            names = series_names(chunks[f"{r}/dad/dad/iterates/{c}"])
            assert [n.removesuffix(" (returned)") for n in names[:2]] == ["truth",
                                                                          "iteration 0"]
            assert sum(n.endswith(" (returned)") for n in names) == 1, names
        assert f"{r}/dad/dad/path" in paths and f"{r}/dad/dad/nrmse" in paths
        assert f"{r}/dad/dad/all_paths" in paths and f"{r}/dad/dad/error_bars" in paths
        inputs = [p for p in paths if p.startswith(f"{r}/inputs/")]
        assert sorted(inputs) == sorted(f"{r}/inputs/{viz.path_part(n)}"
                                        for n in task.input_names)
    assert not any(p.startswith("/traj_1/") for p in paths)
    if task.n_inputs:  # the replayed inputs: T-1 points, the dataset's values
        ent = f"/traj_0/inputs/{viz.path_part(task.input_names[0])}"
        np.testing.assert_array_equal(timeline(chunks[ent], "step"), np.arange(T - 1))

    # time points: one per recorded state, on both timelines; sent as one chunk (bulk)
    dt = task.spec.simulation.dt
    for ent in (f"/traj_0/scene/truth/{bodies[0]}", f"/traj_2/series/{chans[0]}"):
        assert len([b for b in chunks[ent] if "step" in b.schema.names]) == 1
        np.testing.assert_array_equal(timeline(chunks[ent], "step"), np.arange(T))
        np.testing.assert_allclose(timeline(chunks[ent], "time").astype(np.int64) / 1e9,
                                   np.arange(T) * dt, atol=1e-9)
    it = timeline(chunks["/traj_0/dad/dad/path"], "dad_iteration")
    np.testing.assert_array_equal(it, [0, 1, 2])
    per_it = column(chunks["/traj_0/dad/dad/nrmse"], "Scalars:scalars")
    bars = [b for b in chunks["/traj_0/dad/dad/error_bars"] if "BarChart:values" in b.schema.names]
    assert len(per_it) == 3 and len(bars) == 1
    iterates = np.stack([column(chunks[f"/traj_0/dad/dad/iterates/{c}"], "Scalars:scalars",
                                instances=True)[:, 1:] for c in chans], axis=-1)  # T, 3, d
    truth0 = np.stack([column(chunks[f"/traj_0/series/{c}"], "Scalars:scalars",
                              instances=True)[:, 0] for c in chans], axis=-1)
    np.testing.assert_allclose(per_it, 100 * trajectory_nrmse(
        np.moveaxis(iterates, 1, 0), np.broadcast_to(truth0, (3, *truth0.shape))), rtol=1e-12)

    # the logged truth equals the clean test states, and its body poses mj_kinematics
    ds, _ = load_or_generate(task, seed=0, trajectories=30)
    test = ds.part("test", clean=True)
    for k in (0, 2):
        for c, cp in enumerate(chans):
            vals = column(chunks[f"/traj_{k}/series/{cp}"], "Scalars:scalars", instances=True)
            assert vals.shape == (T, 1 + len(learners))
            np.testing.assert_array_equal(vals[:, 0], test[k, :, c])
        poses = [_kinematics(m, _explicit_qpos(task, x)) for x in test[k]]
        for bi, b in enumerate(bodies, start=1):
            ch = chunks[f"/traj_{k}/scene/truth/{b}"]
            pos = column(ch, "Transform3D:translation")
            quat = column(ch, "Transform3D:quaternion")  # x, y, z, w
            np.testing.assert_allclose(pos, [p[0][bi] for p in poses], atol=1e-5)
            want = np.array([p[1][bi] for p in poses])[:, [1, 2, 3, 0]]
            np.testing.assert_allclose(quat, want, atol=1e-5)

    # per-step error and the running normalized error agree with the metric module
    pred = np.stack([column(chunks[f"/traj_0/series/{c}"], "Scalars:scalars",
                            instances=True)[:, 2] for c in chans], axis=1)
    err = column(chunks[f"/traj_0/error/{chans[0]}"], "Scalars:scalars", instances=True)
    np.testing.assert_allclose(err[:, 1], pred[:, 0] - test[0, :, 0], atol=1e-12)
    fan = column(chunks[f"/traj_0/dad/dad/iterates/{chans[0]}"], "Scalars:scalars",
                 instances=True)
    assert fan.shape == (T, 1 + 3)  # truth + iterates 0, 1, 2
    np.testing.assert_array_equal(fan[:, 0], test[0, :, 0])
    # the returned model is one of the iterates: its rollout is in the fan
    assert any(np.array_equal(fan[:, j], pred[:, 0]) for j in range(1, 4))
    nrmse = column(chunks["/traj_0/nrmse/dad"], "Scalars:scalars")
    assert nrmse[0] == 0 and np.all(np.diff(nrmse) > -100)
    assert nrmse[-1] == pytest.approx(100 * trajectory_nrmse(pred[None], test[:1])[0],
                                      rel=1e-9)


def test_run_rerun_records_learner_and_baseline_and_keeps_the_record(tmp_path, capsys):
    out = tmp_path / "run.rrd"
    base = ["run", "-t", "pendulum", "-l", "dad", "-k", "30", "-n", "2", "-q", *FAST]
    code, stdout, err = _run(base + ["--out", str(tmp_path / "a"), "--rerun", str(out)],
                             capsys)
    assert code == 0, err
    assert "rerun recording:" in stdout and out.is_file()
    code, _, err = _run(base + ["--out", str(tmp_path / "b")], capsys)
    assert code == 0, err
    ra = json.loads(next((tmp_path / "a").glob("*.json")).read_text())
    rb = json.loads(next((tmp_path / "b").glob("*.json")).read_text())
    assert set(ra) == set(rb) and ra["metrics"] == rb["metrics"]
    def untimed(hist):
        return [{k: v for k, v in h.items() if not k.endswith("seconds")} for h in hist]

    assert ra["config"] == rb["config"] and untimed(ra["history"]) == untimed(rb["history"])
    _, paths, _ = read_rrd(out)
    assert {"/traj_0/nrmse/dad", "/traj_0/nrmse/single-step", "/traj_0/dad/dad/path"} <= paths


def test_spawn_without_display_writes_file_then_fails_in_one_line(tmp_path, capsys,
                                                                  monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(viewer.sys, "platform", "linux")
    out = tmp_path / "s.rrd"
    code, _, err = _run(["record", "-t", "pendulum", "-l", "single-step", "-k", "20",
                         "-o", str(out), "--spawn", "-q", *FAST], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("dadbench: error:")
    assert "display" in lines[0] and "Traceback" not in err
    assert out.is_file() and out.stat().st_size > 0


def test_spawn_with_a_display_opens_the_viewer_on_the_file(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(viewer.subprocess, "Popen", lambda args, **kw: calls.append(args))
    task = get_task("pendulum")
    truth = np.zeros((1, 4, 3))
    truth[..., 0] = 1.0
    info = viz.write_recording(tmp_path / "v.rrd", task, truth, {"a": truth}, spawn=True)
    assert len(calls) == 1 and calls[0][-1] == str(info.path) and "rerun" in calls[0]


@pytest.mark.parametrize("argv, words", [
    (["-i", "7"], "not in the test split"),
    (["-i", "x"], "is not an integer"),
    (["-o", "rec.txt"], "must end in .rrd"),
])
def test_bad_record_options_fail_fast_in_one_line(argv, words, tmp_path, capsys,
                                                  monkeypatch):
    monkeypatch.chdir(tmp_path)
    args = ["record", "-t", "pendulum", "-l", "dad", "-k", "20", "-q"]
    if "-o" not in argv:
        args += ["-o", "rec.rrd"]
    code, _, err = _run(args + argv, capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and words in lines[0]
    assert not list(tmp_path.glob("*.rrd"))  # failed before any work


FREE_XML = """<mujoco model="floaty">
  <asset><mesh name="tet" vertex="0 0 0  0.2 0 0  0 0.2 0  0 0 0.2"/></asset>
  <worldbody>
    <geom name="ground" type="plane" size="1 1 0.1"/>
    <body name="float" pos="0 0 1">
      <freejoint name="root"/>
      <geom name="core" type="box" size="0.1 0.2 0.05" mass="1"/>
      <geom name="ball" type="sphere" size="0.05" pos="0.3 0 0" mass="0.1"/>
      <geom name="egg" type="ellipsoid" size="0.05 0.04 0.03" pos="-0.3 0 0" mass="0.1"/>
      <geom name="can" type="cylinder" size="0.03 0.1" pos="0 0.3 0" mass="0.1"/>
      <geom name="pill" type="capsule" fromto="0 -0.3 0 0 -0.5 0" size="0.02" mass="0.1"/>
      <geom name="tet" type="mesh" mesh="tet" pos="0 0 0.2" mass="0.1"/>
      <geom name="hidden" type="box" size="0.5 0.5 0.5" group="3" mass="0.1"/>
      <body name="arm" pos="0 0 0.1">
        <joint name="swing" type="hinge" axis="1 0 0"/>
        <geom name="stick" type="capsule" fromto="0 0 0 0 0 0.3" size="0.01" mass="0.1"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""

FREE_TOML = """id = "floaty-v0"
model = "floaty.xml"
[simulation]
dt = 0.02
trajectories = 10
steps = 5
[[observation]]
kind = "free_pos"
joint = "root"
[[observation]]
kind = "free_quat"
joint = "root"
[[observation]]
kind = "cos_sin"
joint = "swing"
[[observation]]
kind = "free_linvel"
joint = "root"
"""


@pytest.fixture
def floaty(tmp_path):
    (tmp_path / "floaty.xml").write_text(FREE_XML)
    (tmp_path / "floaty.toml").write_text(FREE_TOML)
    return load_task(tmp_path / "floaty.toml").validate()


def test_free_joint_scene_every_geom_type_and_normalized_quaternion(floaty, tmp_path):
    rng = np.random.default_rng(1)
    N, T = 2, 5
    pos = rng.normal(size=(N, T, 3))
    quat = rng.normal(size=(N, T, 4))
    quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
    ang = rng.uniform(-3, 3, size=(N, T))
    truth = np.concatenate([pos, quat, np.cos(ang)[..., None], np.sin(ang)[..., None],
                            rng.normal(size=(N, T, 3))], axis=-1)
    pred = truth.copy()
    pred[..., 3:7] *= 2.5  # an unnormalized predicted quaternion
    pred[..., 7:9] *= 0.5  # cos/sin off the unit circle
    info = viz.write_recording(tmp_path / "f.rrd", floaty, truth, {"ghost": pred},
                               trajectory_ids=[4, 9])
    assert info.bytes == (tmp_path / "f.rrd").stat().st_size > 0
    _, paths, chunks = read_rrd(tmp_path / "f.rrd")
    scene = "/traj_9/scene"
    kinds = {"core": "Boxes3D", "ball": "Ellipsoids3D", "egg": "Ellipsoids3D",
             "can": "Cylinders3D", "pill": "Capsules3D", "tet": "Mesh3D"}
    for g, arch in kinds.items():
        names = chunks[f"{scene}/ghost/float/{g}"][0].schema.names
        assert any(n.startswith(arch + ":") for n in names), (g, names)
    assert f"{scene}/ghost/float/hidden" not in paths  # collision group not drawn
    assert f"{scene}/truth/arm/stick" in paths and "/world/ground" in paths
    # the ghost's pose equals the truth's: write_qpos normalized quaternion and angle
    for b in ("float", "arm"):
        for comp in ("Transform3D:translation", "Transform3D:quaternion"):
            np.testing.assert_allclose(column(chunks[f"{scene}/ghost/{b}"], comp),
                                       column(chunks[f"{scene}/truth/{b}"], comp), atol=1e-6)
    q = column(chunks[f"{scene}/truth/float"], "Transform3D:quaternion")
    np.testing.assert_allclose(np.abs(np.sum(q * quat[1][:, [1, 2, 3, 0]], axis=1)), 1,
                               atol=1e-6)
    # the traced point is the floating body's centre of mass
    assert viz.trace_point(floaty.model)[:2] == ("com", 1)


def test_states_to_qpos_inverts_the_channels():
    task = get_task("cartpole")
    th = np.array([-3.0, -0.5, 0.0, 2.0, 3.1])
    x = np.stack([np.linspace(-1, 1, 5), np.cos(th), np.sin(th), np.zeros(5), np.zeros(5)], 1)
    q = viz.states_to_qpos(task, x)
    np.testing.assert_allclose(q[:, 0], x[:, 0])
    np.testing.assert_allclose(q[:, 1], th, atol=1e-12)


def test_running_nrmse_ends_at_the_trajectory_score():
    rng = np.random.default_rng(0)
    truth = rng.normal(size=(1, 12, 3))
    pred = truth + 0.1 * rng.normal(size=truth.shape)
    r = running_nrmse_pct(pred[0], truth[0])
    assert r.shape == (12,) and r[0] == 0
    assert r[-1] == pytest.approx(100 * trajectory_nrmse(pred, truth)[0], rel=1e-12)


def test_failed_write_leaves_no_file(tmp_path, monkeypatch):
    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(recording, "blueprint", boom)
    task = get_task("pendulum")
    truth = np.zeros((1, 4, 3))
    truth[..., 0] = 1.0
    with pytest.raises(RuntimeError):
        viz.write_recording(tmp_path / "x.rrd", task, truth, {"a": truth})
    assert list(tmp_path.iterdir()) == []


def test_write_recording_rejects_mismatched_inputs(tmp_path):
    from dadbench.errors import DadbenchError

    task = get_task("pendulum")
    truth = np.zeros((2, 5, 3))
    with pytest.raises(DadbenchError, match="shape"):
        viz.write_recording(tmp_path / "x.rrd", task, truth, {"a": np.zeros((2, 4, 3))})
    with pytest.raises(DadbenchError, match="reserved"):
        viz.write_recording(tmp_path / "x.rrd", task, truth, {"truth": truth})
    with pytest.raises(DadbenchError, match="at least one"):
        viz.write_recording(tmp_path / "x.rrd", task, truth, {})
    with pytest.raises(DadbenchError, match=r"inputs must have shape \(2, 4, 0\)"):
        viz.write_recording(tmp_path / "x.rrd", task, truth, {"a": truth},
                            inputs=np.zeros((2, 4, 1)))
    assert not (tmp_path / "x.rrd").exists()
