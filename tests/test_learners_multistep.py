"""lagged-error and bptt: the objective, its linearised solve, and its gradient."""

import numpy as np
import pytest
from reference import ridge_solve

from dadbench.data import generate
from dadbench.learners import BPTT, LaggedError, SingleStep
from dadbench.learners.bptt import RFFRollout
from dadbench.learners.lagged_error import lagged_objective, linearised_solve
from dadbench.learners.windows import windows
from dadbench.model.dynamics import DynamicsModel
from dadbench.model.rollout import data_bounds
from dadbench.tasks import get_task


@pytest.fixture(scope="module")
def pend():
    ds = generate(get_task("pendulum"), seed=3, trajectories=24)
    return ds.part("train"), ds.part("val")


def _ss(train, val, target, n_features=60):
    ss = SingleStep(base_params={"n_features": n_features}, target=target,
                    random_state=0).fit(train, val)
    return ss.model_


# -- lagged-error ----------------------------------------------------------------------
def test_lagged_error_objective_decreases_strictly(pend):
    train, val = pend
    le = LaggedError(iterations=6, horizon=4, base_params={"n_features": 60},
                     random_state=0).fit(train, val)
    J = le.objective_
    assert len(J) >= 3, le.stop_reason_  # the scheme made progress
    assert np.all(np.diff(J) < 0)
    # the recorded objective is the simulated lagged error of the model it belongs to
    X0, Y, mask, H = windows(train, horizon=4)
    assert lagged_objective(le.final_model_, X0, Y, mask, H)[0] == pytest.approx(J[-1],
                                                                                 rel=1e-12)
    assert [h["iteration"] for h in le.history_] == list(range(len(J)))
    steps = [h["step"] for h in le.history_[1:]]
    assert all(0 < s <= 1 for s in steps)


def _plain_linearised(reg, train, H, target):
    """Reference: loop over every window and step, stack psi rows, solve directly."""
    K, T, d = train.shape
    lam = reg.alpha
    model = DynamicsModel(reg, target=target, bounds=None)
    rows, tg = [], []
    for k in range(K):
        for s in range(T - 1):
            xs = [train[k, s]]
            for _ in range(H):
                xs.append(model.predict(xs[-1][None])[0])
            acc = np.zeros(reg.n_features_out_)
            for h in range(1, H + 1):
                if s + h > T - 1:
                    break
                f = reg.features(xs[h - 1][None])[0]
                acc = acc + f if target == "delta" else f
                rows.append(acc.copy())
                tg.append(train[k, s + h] - (train[k, s] if target == "delta" else 0))
    return ridge_solve(np.array(rows), np.array(tg), lam)


@pytest.mark.parametrize("target", ["delta", "next"])
def test_linearised_solve_equals_plain_reference(pend, target):
    train = pend[0][:4]
    reg = _ss(pend[0], pend[1], target, n_features=30).regressor
    H = 3
    X0, Y, mask, _ = windows(train, horizon=H)
    ro = DynamicsModel(reg, target=target, bounds=None).rollout(X0, H)
    W = linearised_solve(reg, ro, X0, Y, mask, target=target)
    ref = _plain_linearised(reg, train, H, target)
    assert np.linalg.norm(W - ref) / np.linalg.norm(ref) < 1e-7


def test_horizon_one_linearised_solve_is_single_step_ridge(pend):
    train, val = pend
    model = _ss(train, val, "delta")
    reg = model.regressor
    X0, Y, mask, H = windows(train, horizon=1)
    ro = model.rollout(X0, H)
    W = linearised_solve(reg, ro, X0, Y, mask, target="delta")
    # same normal equations (accumulated by a different BLAS path): equal to rounding,
    # amplified by the condition number at the tuned lambda
    assert np.linalg.norm(W - reg.coef_) / np.linalg.norm(reg.coef_) < 1e-5
    F = reg.features(X0)
    np.testing.assert_allclose(F @ W, F @ reg.coef_, rtol=1e-7, atol=1e-9)


def test_lagged_error_rejects_bases_without_fixed_features(pend):
    from dadbench.errors import DadbenchError

    with pytest.raises(DadbenchError, match="fixed feature map"):
        LaggedError(base="sklearn.neighbors:KNeighborsRegressor", iterations=1).fit(*pend)


# -- bptt -------------------------------------------------------------------------------
@pytest.mark.parametrize("target", ["next", "delta"])
def test_bptt_gradient_matches_finite_differences(pend, target):
    train, val = pend
    reg = _ss(train, val, target, n_features=20).regressor
    fwd = RFFRollout(reg, target=target, bounds=data_bounds(train), trig_dtype=np.float64)
    X0, Y, mask, H = windows(train[:6], horizon=6)
    rng = np.random.default_rng(0)
    W = reg.coef_ + 0.01 * rng.standard_normal(reg.coef_.shape)
    n = mask.sum()
    loss, grad, _ = fwd.loss_grad(W, X0, Y, mask, weight=1.0 / n)
    idx = [tuple(i) for i in np.stack([rng.integers(0, W.shape[0], 12),
                                       rng.integers(0, W.shape[1], 12)], axis=1)]
    idx += [(W.shape[0] - 1, 0)]  # the intercept too
    eps = 1e-6
    for i in idx:
        Wp, Wm = W.copy(), W.copy()
        Wp[i] += eps
        Wm[i] -= eps
        fd = (fwd.loss_grad(Wp, X0, Y, mask, weight=1.0 / n)[0]
              - fwd.loss_grad(Wm, X0, Y, mask, weight=1.0 / n)[0]) / (2 * eps)
        assert grad[i] == pytest.approx(fd, rel=1e-5, abs=1e-10), i


def test_bptt_forward_equals_shared_rollout(pend):
    train, val = pend
    model = _ss(train, val, "next", n_features=40)
    reg = model.regressor
    fwd = RFFRollout(reg, target="next", bounds=None, trig_dtype=np.float32)
    X0, Y, mask, H = windows(train, horizon=5)
    n = mask.sum()
    loss = fwd.loss_grad(reg.coef_, X0, Y, mask, weight=1.0 / n)[0]
    ro = DynamicsModel(reg, target="next", bounds=None).rollout(X0, H)
    ref = np.sum(np.sum((ro.states[:, 1:] - Y) ** 2, axis=2)[mask]) / n
    assert loss == pytest.approx(ref, rel=1e-6)


def test_bptt_lowers_its_objective_and_records_gradient_norms(pend):
    train, val = pend
    b = BPTT(horizon=4, max_iter=8, base_params={"n_features": 40}, random_state=0)
    b.fit(train, val)
    opt = b.optimizer_
    assert opt["objective_end"] < opt["objective_start"]
    g = b.gradient_norms_
    assert g["horizon"] == 4
    for when in ("initial", "final"):
        assert len(g[when]["dW_per_step"]) == 4 and len(g[when]["adjoint_last"]) == 5
        assert np.all(np.isfinite(g[when]["dW_per_step"]))
        assert g[when]["adjoint_last"][-1] > 0
    objs = [h["objective"] for h in b.history_]
    assert objs[-1] <= objs[0]
