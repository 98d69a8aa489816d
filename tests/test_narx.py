"""The narx learner against sysidentpy called directly, and its joint free run against a
plain per-trajectory, per-term loop."""

import json

import numpy as np
import pytest
from _cli_helper import run_cli

pytest.importorskip("sysidentpy", reason="pip install --no-deps sysidentpy==0.9.0")

from dadbench.errors import DadbenchError  # noqa: E402
from dadbench.learners import make_learner  # noqa: E402
from dadbench.learners.narx import NARX, channel_data  # noqa: E402
from dadbench.model import narx_model  # noqa: E402
from dadbench.model.narx_model import NARXModel, fit_frols, make_frols  # noqa: E402


def _miso(T=250, p=3, seed=1):
    r = np.random.default_rng(seed)
    X = r.normal(size=(T, p))
    y = np.zeros((T, 1))
    for t in range(2, T):
        y[t] = (0.4 * y[t - 1] - 0.2 * y[t - 2] + X[t - 1, 0] * X[t - 2, min(1, p - 1)]
                + 0.3 * X[t - 1, -1] ** 2 + 0.05 * r.normal())
    return y, X


def _controlled(K=6, T=40, seed=0):
    """A 1-d controlled system: x' = 0.6 x + 0.4 u - 0.2 x u + 0.1 x^2 (+ noise)."""
    r = np.random.default_rng(seed)
    U = r.uniform(-1, 1, size=(K, T - 1, 1))
    X = np.zeros((K, T, 1))
    X[:, 0, 0] = r.uniform(-0.5, 0.5, K)
    for t in range(T - 1):
        x, u = X[:, t, 0], U[:, t, 0]
        X[:, t + 1, 0] = 0.6 * x + 0.4 * u - 0.2 * x * u + 0.1 * x**2 + 0.01 * r.normal(size=K)
    return X, U


@pytest.mark.parametrize("p", [1, 3])
def test_fit_frols_on_one_trajectory_is_frols_fit(p):
    y, X = _miso(p=p)
    a = make_frols(lag=2, degree=2, n_exog=p, n_info_values=12).fit(X=X, y=y)
    b = fit_frols(make_frols(lag=2, degree=2, n_exog=p, n_info_values=12), [y], [X])
    assert a.final_model.tolist() == b.final_model.tolist() and a.n_terms == b.n_terms
    np.testing.assert_allclose(b.theta, a.theta, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(b.info_values, a.info_values, rtol=1e-10)


def test_fit_frols_stacks_trajectories_without_crossing_them():
    """A trajectory given twice is the same least-squares problem (no row joins the end of
    one to the start of the next, as one concatenated series would)."""
    y, X = _miso(T=120)
    one = fit_frols(make_frols(lag=2, degree=2, n_exog=3, n_info_values=8), [y], [X])
    two = fit_frols(make_frols(lag=2, degree=2, n_exog=3, n_info_values=8), [y, y], [X, X])
    assert one.final_model.tolist() == two.final_model.tolist()
    np.testing.assert_allclose(two.theta, one.theta, rtol=1e-9, atol=1e-12)


def test_single_output_free_run_is_sysidentpy_predict():
    """d = 1 with an input: the learner's joint free run from x_0 (the past held at x_0,
    u_0) equals sysidentpy's own predict(steps_ahead=None) given that same history."""
    X, U = _controlled()
    est = NARX(lags=[2], degrees=[2]).fit(X[:4], X[4:], train_inputs=U[:4], val_inputs=U[4:])
    L = est.lag_
    sim = est.simulate(X, U).states
    frols = est.model_.models[0]
    for k in range(len(X)):
        y0 = np.full((L, 1), X[k, 0, 0])
        xs = np.concatenate([np.repeat(U[k, :1], L, 0), U[k, 1:], U[k, -1:]])  # (L+T-1, 1)
        ref = frols.predict(X=xs, y=np.concatenate([y0, np.zeros((X.shape[1] - 1, 1))]),
                            steps_ahead=None)
        np.testing.assert_allclose(sim[k, :, 0], ref[L - 1 : L - 1 + X.shape[1], 0],
                                   rtol=1e-12, atol=1e-14)


def _plain_rollout(model: NARXModel, x0, U, steps):
    """One trajectory, one step, one term at a time, from the regressor codes: code
    1000 * v + lag is variable v (1: the output, 2..: the exogenous in order) at t+1-lag."""
    L, d = model.lag, model.d
    hist = [np.asarray(x0, float)] * L
    uh = None if U is None else [U[0]] * L  # u_{t-L+1} .. u_t, u_0 before t = 0
    out = [hist[-1]]
    for t in range(steps):
        if U is not None and t > 0:
            uh = uh[1:] + [U[t]]
        nxt = np.empty(d)
        for j, (codes, fr) in enumerate(zip(model.final_models, model.models, strict=True)):
            order = model.order[j]
            theta = np.asarray(fr.theta).ravel()
            val = 0.0
            for c, th in zip(codes, theta, strict=True):
                term = 1.0
                for code in c:
                    if code == 0:
                        continue
                    v, lag = divmod(int(code), 1000)
                    ch = order[v - 1]
                    term *= hist[-lag][ch] if ch < d else uh[-lag][ch - d]
                val += th * term
            nxt[j] = val
        hist = hist[1:] + [nxt]
        out.append(nxt)
    return np.array(out)


@pytest.mark.parametrize("controlled", [False, True])
def test_joint_rollout_equals_a_plain_loop_over_the_codes(controlled):
    r = np.random.default_rng(3)
    K, T, d = 8, 25, 3
    X = np.cumsum(r.normal(scale=0.1, size=(K, T, d)), axis=1)
    U = r.normal(size=(K, T - 1, 2)) if controlled else None
    kw = {"train_inputs": U[:5], "val_inputs": U[5:]} if controlled else {}
    est = NARX(lags=[2], degrees=[2], n_info_values=6).fit(X[:5], X[5:], **kw)
    sim = est.simulate(X, U).states
    for k in range(K):
        ref = _plain_rollout(est.model_, X[k, 0], None if U is None else U[k], T - 1)
        np.testing.assert_allclose(sim[k], ref, rtol=1e-10, atol=1e-12)


def test_channel_data_puts_the_other_states_then_the_inputs():
    X = np.arange(2 * 4 * 3, dtype=float).reshape(2, 4, 3)
    U = -np.arange(2 * 3, dtype=float).reshape(2, 3, 1)
    ys, Xs = channel_data(X, U, 1)
    np.testing.assert_array_equal(ys[0][:, 0], X[0, :, 1])
    np.testing.assert_array_equal(Xs[1][:, :2], X[1][:, [0, 2]])
    np.testing.assert_array_equal(Xs[1][:3, 2], U[1, :, 0])


def test_the_rollout_sees_only_x0_and_the_inputs():
    X, U = _controlled(K=5)
    est = NARX(lags=[2], degrees=[1, 2]).fit(X[:3], X[3:], train_inputs=U[:3],
                                             val_inputs=U[3:])
    other = X.copy()
    other[:, 1:] += 5.0
    np.testing.assert_array_equal(est.simulate(X, U).states, est.simulate(other, U).states)


def test_grid_is_chosen_on_validation_and_recorded():
    X, U = _controlled(K=8)
    est = NARX(lags=[1, 2], degrees=[1, 2]).fit(X[:5], X[5:], train_inputs=U[:5],
                                                val_inputs=U[5:])
    scored = [h for h in est.history_ if "val_nrmse_pct" in h]
    best = min(scored, key=lambda h: h["val_nrmse_pct"])
    assert (est.lag_, est.degree_) == (best["lag"], best["degree"]) and len(scored) == 4
    assert est.n_terms_ == best["n_terms"]


def test_diverging_model_is_held_by_the_shared_rule():
    X, U = _controlled(K=4)
    est = NARX(lags=[1], degrees=[2]).fit(X[:2], X[2:], train_inputs=U[:2], val_inputs=U[2:])
    lo, hi = est.model_.bounds
    est.model_.bounds = (lo, lo + 1e-9 + 0 * hi)  # everything leaves the box at step 1
    ro = est.simulate(X, U)
    assert np.all(ro.diverged_at == 1)
    np.testing.assert_array_equal(ro.states[:, -1], X[:, 0])


def test_bad_settings_are_one_line():
    X, U = _controlled(K=4)
    with pytest.raises(DadbenchError, match="target='next'"):
        NARX(target="delta").fit(X[:2], X[2:], train_inputs=U[:2], val_inputs=U[2:])
    with pytest.raises(DadbenchError, match="max_candidates"):
        NARX(degrees=[3], max_candidates=2).fit(X[:2], X[2:], train_inputs=U[:2],
                                                val_inputs=U[2:])
    with pytest.raises(DadbenchError, match="lags must be"):
        make_learner("narx", lags=[0]).fit(X[:2], X[2:], train_inputs=U[:2],
                                           val_inputs=U[2:])


def test_missing_sysidentpy_names_the_install_command(monkeypatch):
    import builtins

    real = builtins.__import__

    def no_sysidentpy(name, *a, **kw):
        if name.startswith("sysidentpy"):
            raise ImportError("No module named 'sysidentpy'")
        return real(name, *a, **kw)

    monkeypatch.setattr(builtins, "__import__", no_sysidentpy)
    with pytest.raises(DadbenchError) as e:
        narx_model.import_sysidentpy()
    msg = str(e.value)
    assert "pip install --no-deps sysidentpy==0.9.0" in msg and "\n" not in msg


def test_cli_run_cartpole_narx(tmp_path, capsys):
    code, out, err = run_cli(["run", "--task", "cartpole", "--learner", "narx", "-k", "20",
                              "--out", tmp_path, "--quiet", "--base-param", "n_features=30",
                              "--param", "lags=[1]", "--param", "degrees=[1,2]"], capsys)
    assert code == 0, err
    rec = json.loads(next(tmp_path.glob("*.json")).read_text())
    assert rec["config"]["learner"] == "narx"
    assert [h["degree"] for h in rec["history"]] == [1, 2]
    assert np.isfinite(rec["metrics"]["test"]["nrmse_pct"])
    assert rec["metrics"]["baseline"]["source"] == "separate fit"
