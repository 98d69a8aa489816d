"""Gymnasium envs: the true system (TaskEnv) and the learned simulator (LearnedDynamicsEnv)."""

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import dadbench
import dadbench.envs
from dadbench.data import generate
from dadbench.envs import LearnedDynamicsEnv, TaskEnv, env_id, register_envs
from dadbench.errors import DadbenchError
from dadbench.learners import make_learner
from dadbench.model.dynamics import DynamicsModel
from dadbench.sim.closed_loop import closed_loop, closed_loop_plain
from dadbench.sim.simulate import collect_gym, sample_initial_state, simulate_plain
from dadbench.tasks import discover_tasks, get_task
from dadbench.tasks.mjstate import SimBatch, split_state
from dadbench.tasks.task import task_kind

gymnasium.register_envs(dadbench.envs)


def _check(env):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # infinite observation bounds, float64 actions
        check_env(env, skip_render_check=True)


@pytest.fixture(scope="module")
def heli():
    return get_task("helicopter-clean-v0")


@pytest.fixture(scope="module")
def dmc():
    return get_task("dmc-cartpole-v0")


@pytest.fixture(scope="module")
def dmc_fit(dmc):
    ds = generate(dmc, seed=0, trajectories=20)
    learner = make_learner("single-step", base="linear", tune="none").fit(
        ds.part("train"), ds.part("val"), train_inputs=ds.part_inputs("train"),
        val_inputs=ds.part_inputs("val"))
    return ds, learner


def _episode(env, actions, **reset):
    obs, _ = env.reset(**reset)
    out, rewards, flags = [obs], [], []
    for a in actions:
        obs, r, te, tr, _ = env.step(a)
        out.append(obs)
        rewards.append(r)
        flags.append((te, tr))
        if te or tr:
            break
    return np.array(out), rewards, flags


# ---- registration ------------------------------------------------------------------


@pytest.mark.parametrize("tid", sorted(discover_tasks()))
def test_every_task_that_can_be_an_environment_is_registered(tid):
    if not task_kind(discover_tasks()[tid]).environment:  # a video task: frames only
        assert env_id(tid) not in gymnasium.registry
        return
    spec = gymnasium.spec(env_id(tid))
    assert spec.entry_point == "dadbench.envs:TaskEnv"
    assert spec.kwargs == {"task": tid}


def test_ids_are_camel_case_and_registration_is_idempotent():
    assert env_id("pendulum-v0") == "dadbench/Pendulum-v0"
    assert env_id("helicopter-clean-v0") == "dadbench/HelicopterClean-v0"
    assert env_id("dmc-cartpole-v0") == "dadbench/DmcCartpole-v0"
    assert env_id("gym-inverted-double-pendulum-v0") == "dadbench/GymInvertedDoublePendulum-v0"
    before = dict(gymnasium.registry)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # re-registering an id warns "Overriding environment"
        ids = register_envs()
    assert gymnasium.registry.keys() == before.keys()
    assert all(gymnasium.registry[k] is v for k, v in before.items())
    assert sorted(ids) == sorted(env_id(t) for t, p in discover_tasks().items()
                                 if task_kind(p).environment)
    assert "dadbench/Flag-v0" not in ids and "dadbench/Pendulum-v0" in ids


def test_learned_env_is_a_lazy_top_level_export():
    assert dadbench.LearnedDynamicsEnv is LearnedDynamicsEnv
    assert "LearnedDynamicsEnv" in dadbench.__all__


# ---- check_env -----------------------------------------------------------------------


def test_check_env_pendulum_through_make():
    env = gymnasium.make("dadbench/Pendulum-v0")
    assert env.action_space.shape == (0,)  # autonomous, no actuators
    assert env.observation_space.shape == (3,)
    _check(env.unwrapped)


def test_check_env_helicopter(heli):
    env = TaskEnv(heli)
    assert env.kind == "closed_loop"
    assert env.action_space.shape == (4,)
    np.testing.assert_array_equal(env.action_space.high, [1.0, 1.0, 1.0, 1.0])
    assert env.observation_space.shape == (21,)
    _check(env)


def test_check_env_controlled_tasks(dmc):
    env = TaskEnv(dmc)
    assert env.kind == "controlled" and env.action_space.shape == (1,)
    _check(env)
    gym_env = gymnasium.make("dadbench/GymInvertedDoublePendulum-v0")
    _check(gym_env.unwrapped)
    gym_env.close()


def test_check_env_learned(dmc, dmc_fit):
    _, learner = dmc_fit
    env = LearnedDynamicsEnv(learner, dmc)
    assert env.action_space.shape == (1,)
    _check(env)


# ---- the true system -------------------------------------------------------------------


def test_task_env_equals_simulate_plain(dmc):
    T = dmc.spec.simulation.steps
    init = sample_initial_state(dmc, np.random.default_rng(3), 1)[0]
    U = np.random.default_rng(4).uniform(-1, 1, size=(T - 1, 1))
    ref = simulate_plain(dmc, init[None], None, inputs=U[None])[0]
    want = dmc.observe(split_state(dmc.model, ref))
    env = TaskEnv(dmc)
    got, _, flags = _episode(env, U, options={"state": init})
    np.testing.assert_array_equal(got, want)
    assert flags[-1] == (False, True) and len(flags) == T - 1  # truncated at the horizon
    np.testing.assert_array_equal(env.physics_state(), ref[-1])


def test_helicopter_env_equals_closed_loop_with_offsets(heli):
    ctrl = heli.controller
    T = heli.spec.simulation.steps
    n = 5
    init = sample_initial_state(heli, np.random.default_rng(5), 1)
    offsets = np.random.default_rng(6).uniform(-0.2, 0.2, size=(1, n, 4))
    rec, _ = closed_loop_plain(ctrl, init, n * ctrl.record_every,
                               offsets=np.repeat(offsets, ctrl.record_every, axis=1))
    want = heli.observe(SimBatch(qpos=rec["qpos"][0], qvel=rec["qvel"][0],
                                 act=rec["act"][0], controller=rec["z"][0]))
    got, _, _ = _episode(TaskEnv(heli), offsets[0], options={"state": init[0]})
    np.testing.assert_array_equal(got, want)
    assert np.any(got[1:, 17:] != 0)  # the integrators are in the state
    # a zero offset is the dataset's closed loop, and differs from an offset run
    zero, _, _ = _episode(TaskEnv(heli), np.zeros((n, 4)), options={"state": init[0]})
    assert not np.array_equal(zero, got)
    assert T - 1 == TaskEnv(heli).max_steps


def test_helicopter_reset_draws_converging_starts(heli):
    env = TaskEnv(heli)
    obs, _ = env.reset(seed=11)
    assert np.all(obs[17:] == 0)
    s = env.physics_state()
    _, final = closed_loop(heli.controller, s[None], 200, threads=1, record_until=0)
    assert heli.controller.converged(final)[0]


def test_gym_source_env_equals_collect_gym():
    task = get_task("gym-inverted-double-pendulum-v0")
    T = task.spec.simulation.steps
    U = np.random.default_rng(8).uniform(-1, 1, size=(1, T - 1, 1))
    U = U.astype(np.float32).astype(np.float64)
    batch, _ = collect_gym(task, np.array([123]), U, None)
    want = task.observe(batch)
    env = TaskEnv(task)
    got, _, _ = _episode(env, U[0], seed=123)
    env.close()
    np.testing.assert_array_equal(got, want)


def test_same_seed_same_trajectory(dmc):
    env = TaskEnv(dmc)

    def run(seed):
        env.action_space.seed(seed)
        return _episode(env, [env.action_space.sample() for _ in range(10)], seed=seed)[0]

    a, b, c = run(1), run(1), run(2)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    p = gymnasium.make("dadbench/Pendulum-v0")
    x1, x2 = p.reset(seed=4)[0], p.reset(seed=4)[0]
    np.testing.assert_array_equal(x1, x2)
    assert not np.array_equal(x1, p.reset(seed=5)[0])


def test_hooks_on_task_env(dmc):
    calls = []

    def reward(o, a, n):
        calls.append((o, a, n))
        return float(n[0] - o[0] + 10 * a[0])

    env = TaskEnv(dmc, reward_fn=reward, termination_fn=lambda x: abs(x[0]) > 0.0)
    obs, _ = env.reset(seed=0)
    nxt, r, te, tr, _ = env.step(np.array([0.5]))
    assert r == pytest.approx(nxt[0] - obs[0] + 5.0)
    assert te and not tr
    np.testing.assert_array_equal(calls[0][2], nxt)
    env0 = TaskEnv(dmc)
    env0.reset(seed=0)
    assert env0.step(np.array([0.5]))[1:3] == (0.0, False)


# ---- the learned simulator -------------------------------------------------------------


def test_learned_env_equals_rollout(dmc, dmc_fit):
    ds, learner = dmc_fit
    x0 = ds.states[0, 0]
    U = ds.inputs[0]
    n = U.shape[0]
    want = learner.rollout(x0[None], n, inputs=U[None])
    env = LearnedDynamicsEnv(learner, dmc)
    got, _, flags = _episode(env, U, options={"x0": x0})
    assert want.diverged_at[0] == -1 and flags[-1] == (False, True)
    np.testing.assert_array_equal(got, want.states[0])
    # the DynamicsModel itself wraps the same way
    got2, _, _ = _episode(LearnedDynamicsEnv(learner.model_, dmc), U, options={"x0": x0})
    np.testing.assert_array_equal(got2, want.states[0])


def test_learned_env_autonomous():
    task = get_task("pendulum-clean-v0")
    ds = generate(task, seed=0, trajectories=20)
    learner = make_learner("single-step", base="linear", tune="none").fit(
        ds.part("train"), ds.part("val"))
    env = LearnedDynamicsEnv(learner, task, initial_states=ds.states[:, 0])
    assert env.action_space.shape == (0,)
    _check(env)
    obs, _ = env.reset(seed=0)
    assert any(np.array_equal(obs, x) for x in ds.states[:, 0])
    n = 6
    got, _, _ = _episode(env, np.zeros((n, 0)), options={"x0": ds.states[2, 0]})
    np.testing.assert_array_equal(got, learner.rollout(ds.states[2, :1], n).states[0])
    # default starts: the true system's start distribution, deterministic per seed
    d = LearnedDynamicsEnv(learner, task)
    a, b = d.reset(seed=3)[0], d.reset(seed=3)[0]
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, TaskEnv(task).reset(
        seed=int(np.random.default_rng(3).integers(2**31 - 1)))[0])


class _Doubler:
    def predict(self, X):
        return 2.0 * X


def _doubling_model(d=3, bound=10.0):
    return DynamicsModel(_Doubler(), bounds=(np.full(d, -bound), np.full(d, bound)))


def test_default_termination_is_the_rollouts_divergence():
    task = get_task("pendulum-clean-v0")
    model = _doubling_model()
    x0 = np.array([1.0, -1.0, 0.5])
    roll = model.rollout(x0[None], 10)
    k = int(roll.diverged_at[0])
    assert k == 4  # 2, 4, 8 in bounds, 16 out
    env = LearnedDynamicsEnv(model, task, max_steps=10)
    got, _, flags = _episode(env, np.zeros((10, 0)), options={"x0": x0})
    assert len(flags) == k and flags[-1] == (True, False)
    assert not any(te for te, _ in flags[:-1])
    np.testing.assert_array_equal(got[:k], roll.states[0, :k])
    np.testing.assert_array_equal(got[k], 16 * x0)  # the out-of-bound prediction itself
    # a custom termination replaces the bound rule
    env = LearnedDynamicsEnv(model, task, max_steps=6, termination_fn=lambda x: False)
    got, _, flags = _episode(env, np.zeros((10, 0)), options={"x0": x0})
    assert flags[-1] == (False, True) and len(flags) == 6
    np.testing.assert_array_equal(got[-1], 64 * x0)


def test_non_finite_prediction_always_terminates_and_holds():
    task = get_task("pendulum-clean-v0")

    class Nan:
        def predict(self, X):
            return np.full_like(X, np.nan)

    env = LearnedDynamicsEnv(DynamicsModel(Nan()), task, termination_fn=lambda x: False)
    x0 = np.array([1.0, 0.0, 0.0])
    env.reset(options={"x0": x0})
    obs, _, te, _, info = env.step(np.zeros(0))
    assert te and not info["in_bounds"]
    np.testing.assert_array_equal(obs, x0)


def test_reward_hook_values_are_returned(dmc, dmc_fit):
    ds, learner = dmc_fit

    def reward(o, a, n):
        return float(-np.sum(n**2) + a[0])

    env = LearnedDynamicsEnv(learner, dmc, reward_fn=reward)
    obs, _ = env.reset(seed=0)
    for u in (0.3, -0.7):
        nxt, r, _, _, _ = env.step(np.array([u]))
        assert r == pytest.approx(-np.sum(nxt**2) + u)
        assert r != 0.0
    assert LearnedDynamicsEnv(learner, dmc).reset(seed=0)[0].shape == (dmc.state_dim,)


# ---- bad input -------------------------------------------------------------------------


def test_bad_input_is_one_line(dmc, dmc_fit):
    _, learner = dmc_fit
    with pytest.raises(DadbenchError, match="unknown task") as exc:
        TaskEnv("no-such-task-v0")
    assert "\n" not in str(exc.value)
    with pytest.raises(DadbenchError, match="takes 1 inputs, task pendulum-v0 has 0"):
        LearnedDynamicsEnv(learner, "pendulum-v0")
    with pytest.raises(DadbenchError, match="fit the learner first"):
        LearnedDynamicsEnv(make_learner("single-step", base="linear"), dmc)
    with pytest.raises(DadbenchError, match=r"initial_states must have shape \(N, 5\)"):
        LearnedDynamicsEnv(learner, dmc, initial_states=np.zeros((3, 4)))
    env = TaskEnv(dmc)
    with pytest.raises(DadbenchError, match="before reset"):
        env.step(np.zeros(1))
    env.reset(seed=0)
    with pytest.raises(DadbenchError, match=r"shape \(1,\)"):
        env.step(np.zeros(2))
    with pytest.raises(DadbenchError, match="full-physics state"):
        env.reset(options={"state": np.zeros(3)})
    with pytest.raises(DadbenchError, match="render_mode"):
        TaskEnv(dmc, render_mode="human")


def test_a_video_task_is_no_environment():
    with pytest.raises(DadbenchError, match="no system to step"):
        TaskEnv("flag-v0")
