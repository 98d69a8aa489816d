"""The ``lqr`` controller type (dadbench.tasks.lqr) on the helicopter task, and its closed
loop (dadbench.sim.closed_loop); small K, a few seconds."""

import json

import control
import mujoco
import numpy as np
import pytest
import scipy.linalg

from dadbench.data import generate
from dadbench.errors import DadbenchError
from dadbench.seeding import DatasetStreams
from dadbench.sim.closed_loop import closed_loop, closed_loop_plain, draw_converged
from dadbench.sim.simulate import process_forces, sample_initial_state
from dadbench.tasks import get_task, resolve_task_id
from dadbench.tasks.controllers import Controller
from dadbench.tasks.lqr import quat_error
from dadbench.tasks.mjstate import SimBatch


@pytest.fixture(scope="module")
def task():
    return get_task("helicopter")


@pytest.fixture(scope="module")
def starts(task):
    return sample_initial_state(task, np.random.default_rng(7), 6)


def test_state_is_21_named_channels(task):
    names = task.channel_names
    assert task.state_dim == len(names) == 21
    assert names[:7] == ["heli.x", "heli.y", "heli.z", "heli.qw", "heli.qx", "heli.qy",
                         "heli.qz"]
    assert names[13:17] == [f"act[{i}]" for i in range(4)]
    assert names[17:] == [f"controller[{i}]" for i in range(4)]


def test_trim_is_an_equilibrium(task):
    c = task.controller
    m = task.model
    d = mujoco.MjData(m)
    t = c.trim
    d.qpos[:] = t["qpos"]
    d.act[:] = t["act"]
    d.ctrl[c.ctrl_ids] = t["ctrl"]
    for _ in range(100):
        mujoco.mj_step(m, d)
    np.testing.assert_allclose(d.qpos, t["qpos"], atol=1e-9)
    np.testing.assert_allclose(d.qvel, 0, atol=1e-9)
    # the tail rotor's side thrust (0.54) is balanced by a roll of asin(0.54 / 9.81)
    roll = 2 * np.arctan2(t["qpos"][4], t["qpos"][3])
    assert roll == pytest.approx(np.arcsin(0.54 / 9.81), rel=1e-6)
    assert t["ctrl"][3] == pytest.approx(np.sqrt(9.81**2 - 0.54**2) / 42.15, rel=1e-6)


def test_dlqr_gain_matches_dare(task):
    ds = task.controller.design
    A, B, Q, R = ds["A"], ds["B"], ds["Q"], ds["R"]
    P = scipy.linalg.solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    np.testing.assert_allclose(ds["K"], K, rtol=1e-6, atol=1e-8)
    K2, _, _ = control.dlqr(A, B, Q, R)
    np.testing.assert_allclose(ds["K"], K2, rtol=1e-12)


def test_closed_loop_linearization_is_stable(task):
    ds = task.controller.design
    rho = np.max(np.abs(np.linalg.eigvals(ds["A"] - ds["B"] @ ds["K"])))
    assert rho < 1
    assert rho == pytest.approx(ds["spectral_radius"])


def test_linearization_is_the_sampled_substep_model(task):
    """A and B over a control period match finite differences of the nonlinear sim."""
    c = task.controller
    m = task.model
    ds, t = c.design, c.trim
    nx = 2 * m.nv + m.na
    d = mujoco.MjData(m)
    eps = 1e-6

    def period(dq_pitch, du):
        d.qpos[:] = t["qpos"]
        mujoco.mj_integratePos(m, d.qpos, np.array([0, 0, 0, 0, dq_pitch, 0.0]), 1.0)
        d.qvel[:] = 0
        d.act[:] = t["act"]
        d.ctrl[:] = 0
        d.ctrl[c.ctrl_ids] = t["ctrl"] + du
        for _ in range(c.nsub):
            mujoco.mj_step(m, d)
        return c.error(d.qpos[None], d.qvel[None], d.act[None])[0]

    col = (period(eps, 0) - period(-eps, 0)) / (2 * eps)
    np.testing.assert_allclose(col, ds["A"][:nx, 4], atol=1e-5)
    du = np.array([0, 0, 0, eps])
    colb = (period(0, du) - period(0, -du)) / (2 * eps)
    np.testing.assert_allclose(colb, ds["B"][:nx, 3], atol=1e-5)


def test_quat_error_is_the_rotation_vector_to_first_order(task):
    rng = np.random.default_rng(0)
    q_ref = task.controller.trim["qpos"][3:7]
    for scale in (1e-3, 1e-2):
        rv = rng.uniform(-scale, scale, size=(20, 3))
        q = np.empty((20, 4))
        for k in range(20):
            q[k] = q_ref
            mujoco.mju_quatIntegrate(q[k], rv[k], 1.0)
        np.testing.assert_allclose(quat_error(q, q_ref), rv, atol=scale**2)


def test_batched_closed_loop_equals_plain_loop_bit_for_bit(task, starts):
    c = task.controller
    forces = np.random.default_rng(1).normal(0, 0.3, size=(len(starts), 25, task.model.nv))
    offsets = np.random.default_rng(2).normal(0, 0.05, size=(len(starts), 25, 4))
    for f, off in ((None, None), (forces, None), (forces, offsets)):
        for threads in (1, 2):
            rec, fin = closed_loop(c, starts, 25, forces=f, threads=threads, offsets=off)
            ref, rfin = closed_loop_plain(c, starts, 25, forces=f, offsets=off)
            assert set(rec) == set(ref) == {"qpos", "qvel", "act", "z", "u"}
            for k in rec:
                np.testing.assert_array_equal(rec[k], ref[k])
            for k in fin:
                np.testing.assert_array_equal(fin[k], rfin[k])
    # the offsets reach the commands (before saturation)
    plain, _ = closed_loop(c, starts, 25, forces=forces)
    assert not np.array_equal(plain["u"], rec["u"])


def test_sampled_starts_converge_to_trim(task, starts):
    c = task.controller
    rec, fin = closed_loop(c, starts, int(c.spec.check_horizon / c.spec.period))
    assert c.converged(fin).all()
    e0 = np.linalg.norm(c.error(rec["qpos"][:, 0], rec["qvel"][:, 0], rec["act"][:, 0]), axis=1)
    assert np.all(e0 > 0.5)  # they really start away from hover
    np.testing.assert_allclose(fin["qpos"][:, :3], 0, atol=c.spec.check_tol)
    np.testing.assert_allclose(fin["qvel"], 0, atol=c.spec.check_tol)


def test_saturation_is_respected(task):
    c = task.controller
    m = task.model
    e = np.zeros((3, 2 * m.nv + m.na))
    e[0, 0], e[1, 0], e[2, 4] = 50.0, -50.0, 3.0  # far off: the raw law exceeds the range
    z = np.zeros((3, c.state_dim))
    raw = c.trim["ctrl"] - np.concatenate([e, z], axis=1) @ c.design["K"].T
    u = c.command(e, z)
    lo, hi = m.actuator_ctrlrange[c.ctrl_ids].T
    assert np.any(raw > hi) and np.any(raw < lo)
    assert np.all(u >= lo) and np.all(u <= hi)
    np.testing.assert_allclose(u, np.clip(raw, lo, hi), atol=1e-12)
    # and along whole trajectories from hard starts
    hard = sample_initial_state(task, np.random.default_rng(3), 20)
    hard[:, 7:10] *= 3.0  # velocities beyond the task's ranges
    rec, _ = closed_loop(c, hard, 20)
    assert np.all(rec["act"][..., :4] >= lo - 1e-12) and np.all(rec["act"][..., :4] <= hi + 1e-12)


def test_generate_is_seeded_and_rejects_non_converging_starts(task, tmp_path):
    a = generate(task, seed=0, trajectories=10)
    b = generate(task, seed=0, trajectories=10)
    c = generate(task, seed=1, trajectories=10)
    assert a.shape == (10, task.spec.simulation.steps, 21)
    assert a.hash == b.hash and a.hash != c.hash
    meta = a.meta["controller"]
    json.dumps(meta)  # plain, JSON-able arrays
    for key in ("trim", "A", "B", "Q", "R", "K", "eigenvalues"):
        assert key in meta
    assert np.array(meta["K"]).shape == (4, 20)
    assert meta["starts"]["drawn"] == 10 + meta["starts"]["rejected"]
    # integrators start at zero; the state at t=0 is the (accepted) start
    np.testing.assert_array_equal(a.states[:, 0, 17:], 0.0)

    # a start far outside the basin is redrawn, and counted
    text = resolve_task_id("helicopter").read_text()
    model = str(task.model_path)
    wide = (text.replace('model = "helicopter.xml"', f'model = "{model}"')
            .replace("attitude = { heli = [-0.3, 0.3] }", "attitude = { heli = [-2.5, 2.5] }"))
    p = tmp_path / "wide.toml"
    p.write_text(wide)
    w = generate(get_task(str(p)), seed=0, trajectories=30)
    st = w.meta["controller"]["starts"]
    assert st["rejected"] > 0 and st["rejection_rate"] == st["rejected"] / st["drawn"]
    assert np.all(np.isfinite(w.states))


def test_bad_controller_keys_are_named(task, tmp_path):
    text = resolve_task_id("helicopter").read_text().replace(
        'model = "helicopter.xml"', f'model = "{task.model_path}"')
    for old, new, pat in [
        ("R = [", "bogus = 1\nR = [", r"unknown key 'controller\.bogus'"),
        ('"collective"]', '"rotor"]', r"no actuator 'rotor'"),
        ("R = [10.0, 10.0, 10.0, 10.0]", "R = [1.0]", r"controller\.R.*needs 4"),
        ("period = 0.1", "period = 0.03", r"controller\.period"),
    ]:
        p = tmp_path / "bad.toml"
        p.write_text(text.replace(old, new, 1))
        with pytest.raises(DadbenchError, match=pat):
            _ = get_task(str(p)).controller.design


def test_lqr_implements_the_controller_protocol(task):
    c = task.controller
    members = set(Controller.__annotations__) | {n for n in vars(Controller)
                                                  if not n.startswith("_")}
    assert {"law", "act_bounds", "reset_state", "converged", "nsub"} <= members
    for name in members:
        assert hasattr(c, name), name
    lo, hi = c.act_bounds()
    np.testing.assert_array_equal(lo, -hi)
    m = task.model
    t = c.trim
    z = c.reset_state(1)
    assert z.shape == (1, c.state_dim) and not z.any()
    u, z1 = c.law(t["qpos"][None], np.zeros((1, m.nv)), t["act"][None], z)
    np.testing.assert_allclose(u[0], t["ctrl"], atol=1e-12)  # at the trim: the trim command
    np.testing.assert_array_equal(z1, z)


def test_noisy_closed_loop_dataset_is_accepted_starts_then_one_force_draw():
    """generate = draw_converged on the start stream, then the closed loop with the one
    process-force draw (one per control period) on the process stream: the plain
    reference loop reproduces the dataset's clean states bit for bit."""
    task = get_task("helicopter-v0")
    c = task.controller
    K, T = 5, task.spec.simulation.steps
    ds = generate(task, seed=2, trajectories=K)
    st = DatasetStreams.of(2)
    rng_init, rng_proc = st.init, st.process
    first = sample_initial_state(task, rng_init, K)
    starts, _, drawn, rejected = draw_converged(
        c, first, lambda n: sample_initial_state(task, rng_init, n), where="t")
    assert ds.meta["controller"]["starts"]["drawn"] == drawn and rejected == drawn - K
    nrec = (T - 1) * c.record_every
    forces = process_forces(task, rng_proc, K, nrec)
    assert forces.shape == (K, nrec, task.model.nv)
    rec, _ = closed_loop_plain(c, starts, nrec, forces=forces)
    every = {k: v.reshape(K * T, -1) for k, v in rec.items() if k != "u"}
    batch = SimBatch(qpos=every["qpos"], qvel=every["qvel"], act=every["act"],
                     controller=every["z"])
    np.testing.assert_array_equal(task.observe(batch).reshape(K, T, -1), ds.states)
