"""Control with a model: the cost, the true rollouts, MPC against its oracle and floor."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from _cli_helper import run_cli

from dadbench.control import (
    MPCSettings,
    TrueModel,
    TrueSystem,
    evaluate_control,
    references,
    score,
    start_states,
    task_cost,
)
from dadbench.data.generate import generate
from dadbench.errors import DadbenchError
from dadbench.paths import tasks_dir
from dadbench.sim.step import step_interval
from dadbench.tasks.task import get_task

TINY = MPCSettings(horizon=6, samples=16, iterations=2, elites=4, episodes=2, steps=8)


@pytest.fixture(scope="module")
def cartpole():
    return get_task("dmc-cartpole-v0")


def test_quadratic_cost_is_the_weighted_sum(cartpole):
    c = task_cost(cartpole)
    names = cartpole.channel_names
    X = np.random.default_rng(0).normal(size=(4, 7, len(names)))
    U = np.random.default_rng(1).normal(size=(4, 7, 1))
    plain = np.zeros((4, 7))
    for i, n in enumerate(names):
        w = cartpole.spec.cost.state.get(n, 0.0)
        t = cartpole.spec.cost.target.get(n, 0.0)
        plain += w * (X[..., i] - t) ** 2
    plain += cartpole.spec.cost.input * U[..., 0] ** 2
    np.testing.assert_allclose(c(X, U), plain, rtol=1e-12)


def test_batched_true_rollout_equals_plain_stepping(cartpole):
    """The oracle's fast path (mujoco.rollout, 2 threads) against mj_step in Python."""
    starts = start_states(cartpole, 3, seed=4)
    U = np.random.default_rng(2).uniform(-1, 1, size=(3, 5, 1))
    fast = TrueSystem(cartpole, threads=2).roll(starts, U)
    m = cartpole.model
    d = mujoco.MjData(m)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    for k in range(3):
        mujoco.mj_setState(m, d, starts[k], spec)
        for t in range(5):
            step_interval(m, d, cartpole.substeps, ids=cartpole.policy.actuator_ids, u=U[k, t])
            s = np.empty(mujoco.mj_stateSize(m, spec))
            mujoco.mj_getState(m, d, s, spec)
            np.testing.assert_array_equal(fast[k, t], s)


def test_true_model_reproduces_the_data(cartpole):
    ds = generate(cartpole, seed=0, trajectories=6)
    pred = TrueModel(cartpole).rollout(ds.states[:, 0], ds.states.shape[1] - 1,
                                      inputs=ds.inputs).states
    np.testing.assert_allclose(pred, ds.states, atol=1e-9)


def test_true_model_reaches_the_oracle_and_a_wrong_one_does_not(cartpole):
    ref = references(cartpole, seed=1, settings=TINY)
    assert np.mean(ref["oracle"]) < np.mean(ref["floor"])  # the oracle beats doing nothing
    good = evaluate_control(cartpole, TrueModel(cartpole), seed=1, settings=TINY)
    assert good["score"] >= 0.9
    wrong = evaluate_control(cartpole, TrueModel(cartpole, {"actuator.slide.gear": -10.0}),
                             seed=1, settings=TINY)
    assert wrong["score"] < good["score"] and wrong["cost_model"] > good["cost_model"]
    assert good["cost_oracle"] == wrong["cost_oracle"] and len(good["episode_costs"]["model"]) == 2


def test_score_normalises_between_floor_and_oracle():
    assert score(10.0, 10.0, 30.0) == 1.0 and score(30.0, 10.0, 30.0) == 0.0
    assert score(20.0, 10.0, 30.0) == pytest.approx(0.5)
    assert np.isnan(score(1.0, 5.0, 5.0))


def _cost_task(tmp_path, cost: str):
    text = (tasks_dir() / "dmc-cartpole.toml").read_text()
    head, _, rest = text.partition("[cost]")
    tail = rest[rest.index("\n[", 1):] if "\n[" in rest[1:] else ""
    p = tmp_path / "c.toml"
    p.write_text(head + "[cost]\n" + cost + "\n" + tail)
    return p


@pytest.mark.parametrize("cost, words", [
    ('state = { "cos(hinge)" = 1.0 }', ["cost.state.cos(hinge)", "cos(hinge_1)"]),
    ('state = { "cos(hinge_1)" = 1.0 }\nbogus = 2', ["cost.bogus"]),
    ('target = { "cos(hinge_1)" = 1.0 }', ["cost.state", "positive weight"]),
])
def test_bad_cost_is_one_line_with_the_fix(tmp_path, capsys, cost, words):
    path = _cost_task(tmp_path, cost)
    code, out, err = run_cli(["run", "-t", path, "-l", "single-step", "-k", "12",
                              "--control"], capsys)
    assert code != 0 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert all(w in err for w in words), err


def test_control_of_a_task_without_inputs_is_refused(capsys):
    with pytest.raises(DadbenchError, match="no inputs"):
        task_cost(get_task("pendulum-v0"))
    code, _, err = run_cli(["run", "-t", "pendulum", "-l", "single-step", "-k", "12",
                            "--control"], capsys)
    assert code != 0 and "no inputs" in err and len(err.strip().splitlines()) == 1, err


# --------------------------------------------------------------------------------------
# the helicopter: LQR on a learned linearization
# --------------------------------------------------------------------------------------
class _Linear:
    """A 'learned' model that is exactly linear: x' = x* + M (x - x*) + N (u - u*)."""

    def __init__(self, x_star, u_star, M, N):
        self.x_star, self.u_star, self.M, self.N = x_star, u_star, M, N

    def predict(self, X, U):
        return self.x_star + (X - self.x_star) @ self.M.T + (U - self.u_star) @ self.N.T


@pytest.fixture(scope="module")
def heli():
    return get_task("helicopter-inputs-v0")


def test_lqr_on_a_learned_linear_model_equals_dlqr_on_its_matrices(heli):
    import control

    from dadbench.control.learned_lqr import augment, learned_gain, linearize, tangent_map

    ctrl = heli.policy.ctrl
    D = ctrl.design
    nx = 2 * heli.model.nv + heli.model.na
    rng = np.random.default_rng(0)
    An = D["A"][:nx, :nx] + 1e-3 * rng.normal(size=(nx, nx))  # a learned, imperfect model
    Bn = D["B"][:nx] + 1e-3 * rng.normal(size=(nx, 4))
    x_star, P = tangent_map(heli, ctrl)
    Pinv = np.linalg.pinv(P)
    model = _Linear(x_star, ctrl.trim["ctrl"], P @ An @ Pinv, P @ Bn)
    A_d, B_d = linearize(model, x_star, ctrl.trim["ctrl"])
    np.testing.assert_allclose(A_d, model.M, atol=1e-8)
    np.testing.assert_allclose(B_d, model.N, atol=1e-8)
    got = learned_gain(heli, model)
    A, B = augment(An, Bn, ctrl.spec.integrate, ctrl.spec.period)
    np.testing.assert_allclose(got["A"], A, atol=1e-8)
    K = np.asarray(control.dlqr(A, B, D["Q"], D["R"])[0])
    np.testing.assert_allclose(got["K"], K, rtol=1e-6, atol=1e-8)
    # and on MuJoCo's own matrices the learned route gives the task's own gain
    exact = _Linear(x_star, ctrl.trim["ctrl"], P @ D["A"][:nx, :nx] @ Pinv, P @ D["B"][:nx])
    np.testing.assert_allclose(learned_gain(heli, exact)["K"], D["K"], rtol=1e-5, atol=1e-7)


def test_lqr_flights_rank_oracle_above_a_wrong_gain_and_the_floor(heli):
    from dadbench.control.learned_lqr import fly

    starts = start_states(heli, 2, seed=0)
    K = heli.policy.ctrl.design["K"]
    oracle, floor = fly(heli, K, starts, 30), fly(heli, None, starts, 30)
    weak = fly(heli, 0.2 * K, starts, 30)
    assert np.all(oracle < weak) and np.all(weak < floor)


# --------------------------------------------------------------------------------------
# the leaderboard section
# --------------------------------------------------------------------------------------
def _rec(learner, seed, err, ctl, shifted=None, cost_model=None):
    # the ratio J_oracle / J_model the section ranks by equals ctl unless cost_model is given
    rec = {"config": {"task_id": "dmc-cartpole-v0", "learner": learner, "seed": seed,
                      "base": "rff"},
           "metrics": {"test": {"nrmse_pct": err}, "baseline": {}},
           "control": {"method": "mpc-cem", "score": ctl,
                       "cost_model": 0.5 / ctl if cost_model is None else cost_model,
                       "cost_oracle": 0.5, "cost_floor": 2.0,
                       "episode_costs": {"model": [1.0]}}}
    if shifted is not None:
        rec["metrics"]["shift"] = {"nrmse_pct": shifted, "n_trajectories": 5}
        rec["metrics"]["baseline"]["shift"] = {"nrmse_pct": shifted, "n_trajectories": 5}
    return rec


def test_paragraph_says_what_the_numbers_say(tmp_path):
    from dadbench.results.reporting.control_board import (
        control_points,
        control_section,
        mismatch_figure,
        mismatch_paragraph,
        summary_lines,
    )

    agree = [_rec("dad", s, 10.0 + s, 0.9 - 0.1 * s) for s in range(3)] + [
        _rec("single-step", s, 20.0 + s, 0.5 - 0.1 * s) for s in range(3)]
    text = mismatch_paragraph(control_points(agree))
    assert "lower multi-step error went with better control" in text and "same learner" in text
    clash = [_rec("dad", s, 10.0 + s, 0.2 + 0.01 * s) for s in range(3)] + [
        _rec("single-step", s, 20.0 + s, 0.8 + 0.01 * s) for s in range(3)]
    text = mismatch_paragraph(control_points(clash))
    assert "*worse* control" in text and "`single-step (rff)` controlled best" in text
    md = control_section([_rec("dad", 0, 10.0, 0.7, shifted=33.0, cost_model=1.0),
                          _rec("dad", 1, 12.0, 0.8, shifted=35.0, cost_model=1.0)])
    assert "| dmc-cartpole-v0 | #1 | dad | rff | 2 |" in md and "34.00 ±" in md
    assert "| 1 | 0.5 | 2 |" in md  # the mean J_model, J_oracle, J_floor the score is made of
    assert control_section([{"config": agree[0]["config"], "metrics": {"test": {}}}]) == ""
    figs = mismatch_figure(agree, tmp_path)
    assert len(figs) == 1 and (tmp_path / "objective_mismatch.png").stat().st_size > 1000
    lines = summary_lines(_rec("dad", 0, 10.0, 0.7, shifted=33.0))
    assert len(lines) == 2 and "33.000 %" in lines[0] and "0.700" in lines[1]
    assert "J_oracle/J_model = 0.7 " in lines[1]  # the ranking score, 0.5 / (0.5 / 0.7)


def test_run_with_control_writes_the_score_into_the_same_cell(tmp_path, monkeypatch):
    import functools
    import json
    from pathlib import Path

    import dadbench.results.running.runner as runner
    import dadbench.results.running.scorers as scorers

    monkeypatch.setattr(scorers, "evaluate_control",
                        functools.partial(evaluate_control, settings=TINY))
    kw = dict(trajectories=20, base="linear", out_dir=tmp_path)
    plain = runner.run_experiment("dmc-cartpole-v0", "single-step", **kw)
    rec = runner.run_experiment("dmc-cartpole-v0", "single-step", control=True, **kw)
    assert rec["config"] == plain["config"] and rec["path"] == plain["path"]  # same cell
    c = json.loads(Path(rec["path"]).read_text())["control"]
    assert c["method"] == "mpc-cem" and np.isfinite(c["score"]) and c["settings"]["episodes"] == 2
    heli = runner.run_experiment("helicopter-inputs-v0", "single-step", control=True,
                                 trajectories=20, base="linear", out_dir=None)
    assert heli["control"]["method"] == "lqr-learned-linearization"
    assert len(heli["control"]["episode_costs"]["model"]) == 10
