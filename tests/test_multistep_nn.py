"""The multistep-nn learner: its numpy copy against the torch network, its k-step loss
against a plain loop, and selection on validation through the shared rollout."""

import json

import numpy as np
import pytest
from _cli_helper import run_cli

torch = pytest.importorskip("torch", reason="pip install torch==2.13.0")

from dadbench.errors import DadbenchError  # noqa: E402
from dadbench.learners.multistep_nn import MultiStepNN  # noqa: E402
from dadbench.learners.windows import window_inputs, windows  # noqa: E402
from dadbench.model import torch_mlp  # noqa: E402
from dadbench.model.dynamics import DynamicsModel  # noqa: E402
from dadbench.model.rollout import data_bounds, rollout_plain  # noqa: E402


def _data(K=10, T=15, d=3, n_u=1, seed=0):
    r = np.random.default_rng(seed)
    X = np.zeros((K, T, d))
    X[:, 0] = r.normal(size=(K, d))
    U = r.normal(size=(K, T - 1, n_u)) if n_u else None
    A = np.array([[0.9, 0.2, 0.0], [-0.2, 0.9, 0.1], [0.0, -0.1, 0.95]])[:d, :d]
    for t in range(T - 1):
        X[:, t + 1] = np.tanh(X[:, t] @ A.T) + (0 if U is None else 0.1 * U[:, t, :1])
    return X, U


def _net_and_stats(d=3, n_u=1, seed=0):
    torch.manual_seed(seed)
    net = torch_mlp.build_net(torch, d + n_u, d, 16, 2)
    r = np.random.default_rng(seed)
    stats = (r.normal(size=d + n_u), r.uniform(0.5, 2, d + n_u), r.normal(size=d) * 0.1,
             r.uniform(0.1, 1, d))
    return net, stats


def test_numpy_copy_predicts_what_the_torch_network_predicts():
    net, stats = _net_and_stats()
    w = torch_mlp.net_weights(net, stats)
    Z = np.random.default_rng(1).normal(size=(50, 4))
    t = [torch.as_tensor(s, dtype=torch.float32) for s in stats]
    with torch.no_grad():
        ref = net((torch.as_tensor(Z, dtype=torch.float32) - t[0]) / t[1]) * t[3] + t[2]
    np.testing.assert_allclose(w.predict(Z), ref.numpy(), rtol=1e-4, atol=1e-5)


def test_k_step_loss_is_the_plain_rollout_error():
    """Unroll.loss = mean over the (unmasked) window steps of the squared error in state
    units, of the shared rollout of the numpy copy (the clip box far away)."""
    X, U = _data()
    net, stats = _net_and_stats()
    w = torch_mlp.net_weights(net, stats)
    X0, Y, mask, H = windows(X, starts="every", stride=3, horizon=4)
    Uw = window_inputs(U, starts="every", stride=3, horizon=4)
    scale = X.reshape(-1, 3).std(axis=0)
    bounds = data_bounds(X, factor=1e6)
    unroll = torch_mlp.Unroll(torch, X0, Y, mask, Uw, stats, bounds, scale)
    with torch.no_grad():
        got = float(unroll.loss(net, torch.arange(len(X0))))
    model = DynamicsModel(w, target="delta", n_inputs=1)
    ro = rollout_plain(model.predict, X0, H, inputs=Uw).states[:, 1:]
    ref = np.sum(((ro - Y) / scale) ** 2, axis=2)[mask].sum() / mask.sum()
    assert got == pytest.approx(ref, rel=1e-4)


def test_fit_selects_the_best_validation_epoch_through_the_shared_rollout():
    X, U = _data(K=12)
    est = MultiStepNN(horizon=3, width=16, epochs=4, patience=10, batch_size=32).fit(
        X[:8], X[8:], train_inputs=U[:8], val_inputs=U[8:])
    vals = [h["val_nrmse_pct"] for h in est.history_]
    assert len(vals) == 5 and est.best_epoch_ == int(np.argmin(vals))
    assert isinstance(est.model_, DynamicsModel) and est.model_.target == "delta"
    assert est._score(est.model_, X[8:], U[8:]) == pytest.approx(min(vals), rel=1e-12)
    ref = rollout_plain(est.model_.predict, X[8:, 0], X.shape[1] - 1, inputs=U[8:],
                        bounds=est.model_.bounds).states
    np.testing.assert_allclose(est.simulate(X[8:], U[8:]).states, ref, rtol=1e-12)


def test_seeded_and_threads_restored():
    X, U = _data(K=8, n_u=0)
    before = torch.get_num_threads()
    kw = dict(horizon=2, width=8, epochs=2, batch_size=16)
    a = MultiStepNN(**kw, random_state=3).fit(X[:5], X[5:])
    b = MultiStepNN(**kw, random_state=3).fit(X[:5], X[5:])
    c = MultiStepNN(**kw, random_state=4).fit(X[:5], X[5:])
    assert torch.get_num_threads() == before
    sa, sb, sc = (e.simulate(X).states for e in (a, b, c))
    np.testing.assert_array_equal(sa, sb)
    assert not np.allclose(sa, sc)


def test_early_stopping_stops_after_patience():
    X, U = _data(K=8, n_u=0)
    est = MultiStepNN(horizon=2, width=8, epochs=50, patience=1, learning_rate=0.5,
                      batch_size=16).fit(X[:5], X[5:])
    assert len(est.history_) < 51


def test_bad_settings_are_one_line():
    X, U = _data(K=6, n_u=0)
    with pytest.raises(DadbenchError, match="target='delta'"):
        MultiStepNN(target="next").fit(X[:3], X[3:])
    with pytest.raises(DadbenchError, match="width must be"):
        MultiStepNN(width=0).fit(X[:3], X[3:])


def test_non_finite_loss_names_the_fix():
    X, _ = _data(K=6, n_u=0)
    with pytest.raises(DadbenchError, match="lower learning_rate"):  # the weights blow up
        MultiStepNN(horizon=2, width=8, epochs=3, learning_rate=1e30).fit(X[:3], X[3:])


def test_missing_torch_names_the_install_command(monkeypatch):
    import builtins

    real = builtins.__import__

    def no_torch(name, *a, **kw):
        if name == "torch" or name.startswith("torch."):
            raise ImportError("No module named 'torch'")
        return real(name, *a, **kw)

    monkeypatch.setattr(builtins, "__import__", no_torch)
    with pytest.raises(DadbenchError) as e:
        torch_mlp.import_torch()
    assert "pip install torch==2.13.0" in str(e.value) and "\n" not in str(e.value)


def test_cli_run_cartpole_multistep_nn(tmp_path, capsys):
    code, out, err = run_cli(["run", "--task", "cartpole", "--learner", "multistep-nn",
                              "-k", "20", "--out", tmp_path, "--quiet", "--base-param",
                              "n_features=30", "--param", "epochs=2", "--param",
                              "width=16"], capsys)
    assert code == 0, err
    rec = json.loads(next(tmp_path.glob("*.json")).read_text())
    assert rec["config"]["learner"] == "multistep-nn" and len(rec["history"]) == 3
    assert np.isfinite(rec["metrics"]["test"]["nrmse_pct"])
