"""MPC episodes with their plans (``dadbench record --mpc``): the plans change nothing about
the episodes, each plan is what the planner predicted for the inputs it chose, and the
recording holds the executed bodies, the plan ghosts and the planned paths."""

from __future__ import annotations

import numpy as np
import pytest
from _cli_helper import run_cli

from dadbench.control import (
    MPCSettings,
    TrueModel,
    TrueSystem,
    evaluate_control,
    mpc_episodes,
    run_episodes,
    start_states,
    task_cost,
)
from dadbench.errors import DadbenchError
from dadbench.tasks.task import get_task
from dadbench.viz.layout import unique_parts
from dadbench.viz.mpc_recording import write_mpc_recording

TINY = MPCSettings(horizon=5, samples=12, iterations=2, elites=3, episodes=2, steps=6)


@pytest.fixture(scope="module")
def cartpole():
    return get_task("dmc-cartpole-v0")


def test_keeping_the_plans_changes_no_episode(cartpole):
    cost = task_cost(cartpole)
    lo, hi = cartpole.policy.bounds()
    starts = start_states(cartpole, 2, seed=3)
    model = TrueModel(cartpole, {"actuator.slide.gear": 5.0})  # a wrong model: plans differ

    def make(x):
        def predict(U):
            return model.rollout(np.broadcast_to(x, (len(U), len(x))), TINY.horizon,
                                 inputs=U).states[:, 1:]
        return predict

    kw = dict(lo=lo, hi=hi, settings=TINY, seed=3)
    plain = run_episodes(TrueSystem(cartpole), starts, make, cost, **kw)
    kept = run_episodes(TrueSystem(cartpole), starts, make, cost, keep_plans=True, **kw)
    for key in ("costs", "states", "inputs"):
        np.testing.assert_array_equal(kept[key], plain[key])
    E, L, H = 2, TINY.steps, TINY.horizon
    assert kept["plans"].shape == (E, L, H, cartpole.state_dim)
    # the executed input is the first of the chosen plan, and the plan is the model's
    # prediction for that sequence from the executed state
    np.testing.assert_array_equal(kept["planned_inputs"][:, :, 0], kept["inputs"])
    for e, t in ((0, 0), (1, 4)):
        again = make(kept["states"][e, t])(kept["planned_inputs"][e, t][None])[0]
        np.testing.assert_allclose(kept["plans"][e, t], again, rtol=1e-12, atol=1e-12)
    # a wrong model's plan does not come true; the executed step differs from its first
    # predicted state
    assert np.abs(kept["plans"][:, :, 0] - kept["states"][:, 1:]).max() > 1e-6


def test_mpc_episodes_are_the_evaluations_first_episodes(cartpole):
    model = TrueModel(cartpole)
    ev = evaluate_control(cartpole, model, seed=2, settings=TINY)
    got = mpc_episodes(cartpole, model, seed=2, episodes=2, settings=TINY)
    np.testing.assert_allclose(got["costs"], ev["episode_costs"]["model"], rtol=1e-12)
    oracle = mpc_episodes(cartpole, None, seed=2, episodes=1, settings=TINY)
    assert oracle["costs"][0] == pytest.approx(ev["episode_costs"]["oracle"][0], rel=1e-12)
    # the true model's plan comes true for the step it executes
    np.testing.assert_allclose(got["plans"][:, :, 0], got["states"][:, 1:], atol=1e-9)


def test_mpc_episodes_refuse_lqr_tasks_and_bad_counts(cartpole):
    with pytest.raises(DadbenchError, match="LQR"):
        mpc_episodes(get_task("helicopter-inputs-v0"), None)
    with pytest.raises(DadbenchError, match="choose 1 to 2"):
        mpc_episodes(cartpole, None, episodes=3, settings=TINY)


def test_recording_has_the_executed_bodies_and_the_plan_ghosts(cartpole, tmp_path):
    got = {"oracle": mpc_episodes(cartpole, None, seed=0, episodes=1, settings=TINY)}
    info = write_mpc_recording(tmp_path / "m.rrd", cartpole, got, cost=task_cost(cartpole))
    assert info.path.is_file() and info.bytes > 0 and info.learners == ["oracle"]
    ents = set(info.entities)
    root = "/mpc/oracle/episode_0"
    assert f"{root}/scene/plan_path" in ents and f"{root}/cost" in ents
    assert any(e.startswith(f"{root}/scene/executed/") for e in ents)
    assert any(e.startswith(f"{root}/scene/plan_end/") for e in ents)
    assert {f"{root}/series/{c}" for c in unique_parts(cartpole.channel_names)} <= ents
    bad = dict(got["oracle"], plans=got["oracle"]["plans"][:, :2])
    with pytest.raises(DadbenchError, match="do not match"):
        write_mpc_recording(tmp_path / "b.rrd", cartpole, {"oracle": bad})
    assert not (tmp_path / "b.rrd").exists()


@pytest.mark.parametrize("task, needle", [("helicopter-inputs", "LQR"),
                                          ("pendulum", "no inputs")])
def test_record_mpc_refuses_tasks_it_cannot_plan_on(task, needle, tmp_path, capsys):
    out = tmp_path / "x.rrd"
    code, _, err = run_cli(["record", "--task", task, "--learner", "single-step", "-k", "10",
                            "--mpc", "1", "-o", out, "-q"], capsys)
    assert code == 2 and needle in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()
