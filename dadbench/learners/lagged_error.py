"""Lagged error (Abbeel, Ganapathi & Ng 2005), by their approximate iterative scheme.

The criterion
-------------
For a model with a fixed feature map ``phi`` (RFF or linear ridge) and weights ``W``
(p, d), minimize over ``W``::

    J(W) = 1/n  sum_{s in starts} sum_{h=1..H} ||x_{s+h} - x_hat_{s+h|s}(W)||^2
           + lam * ||W'||^2                       (W' = W without the intercept row)

where ``x_hat_{s+h|s}`` is the model simulated ``h`` steps from the *true* ``x_s``, ``n``
the number of (start, h) terms that fall inside the trajectory, and ``lam`` the ridge
penalty of the single-step fit (the same scaling as :mod:`dadbench.model.regressors`, so
``H = 1`` is exactly ridge regression).

What is implemented (``target="delta"``, the default: the residual form)
-------------------------------------------------------------------------
The model is ``x_{t+1} = x_t + W^T phi(x_t)``, so ``h`` steps from ``x_s``::

    x_hat_{s+h|s} = x_s + W^T sum_{tau<h} phi(x_hat_{s+tau|s}),     x_hat_{s|s} = x_s.

1. ``W_0``: the single-step ridge solution (tuned by ``tune``).
2. Simulate every window with the current ``W_k`` (the shared :func:`dadbench.model.rollout`).
3. Hold the simulated states fixed. The prediction is then linear in ``W``:
   ``psi_{s,h} = sum_{tau<h} phi(x_hat_{s+tau|s})``, and the ridge problem
   ``min_W 1/n sum ||(x_{s+h} - x_s) - W^T psi_{s,h}||^2 + lam ||W'||^2`` is solved by
   accumulated normal equations and Cholesky, giving ``W_lin``.
4. Line search on the *true* (re-simulated) objective: ``W(a) = W_k + a (W_lin - W_k)``,
   ``a = 1, 1/2, 1/4, ...`` (at most ``max_halvings`` halvings); accept the first ``a``
   with ``J(W(a)) < J(W_k)``. If none is accepted the solver stops (a fixed point of the
   scheme), so ``J`` decreases strictly over the accepted iterations (tested).
5. Repeat for ``iterations`` steps or until the relative decrease is below ``tol``.

With ``target="next"`` (``x_{t+1} = W^T phi(x_t)``) the same scheme applies with
``psi_{s,h} = phi(x_hat_{s+h-1|s})`` and targets ``x_{s+h}``: the linearised step then is
one DaD iteration *without* aggregation, followed by the line search.

Where this departs from Abbeel et al. (2005)
--------------------------------------------
* Their model predicts accelerations in the helicopter's body frame from hand-chosen
  features and integrates them with known kinematics; here the model is a generic
  residual model on the observed state vector (cos/sin, velocities), with random Fourier
  (or raw linear) features, and the "integration" is the residual sum above.
* They apply the criterion over a fixed lag horizon starting at every time step; here the
  start points (``starts``, ``stride``) and the horizon ``H`` are options.
* A ridge penalty (the single-step fit's ``lam``) is part of ``J``; they use plain least
  squares.
* The returned model is the iterate with the lowest **validation** multi-step error
  (iterate 0, the single-step model, included), the same selection rule as DaD
  (:class:`~dadbench.learners.base.IterativeLearner`), so the comparison is even-handed.
  The final iterate is ``final_model_``.
* A window whose simulation leaves the divergence bound holds its last in-bound state
  (the shared rollout's convention); those held steps count in ``J`` but are left out
  of the linearised least-squares fit.
"""

from __future__ import annotations

import copy
import time

import numpy as np

from dadbench.errors import DadbenchError
from dadbench.learners.base import (
    NON_NEGATIVE_INT,
    POSITIVE_INT,
    STARTS,
    Constraint,
    IterativeLearner,
    Learner,
    register,
)
from dadbench.learners.windows import window_inputs, windows
from dadbench.model.dynamics import model_input
from dadbench.model.regressors import NormalEquationRidge
from dadbench.model.rollout import held_steps

_ROW_CHUNK = 8192


def lagged_objective(model, X0, Y, mask, H, U=None) -> tuple[float, float, object]:
    """Simulated lagged error of ``model`` on windows.

    Parameters
    ----------
    model : DynamicsModel
        The model simulated.
    X0 : (N, d) array
        Window starts.
    Y : (N, H, d) array
        True states after each start.
    mask : (N, H) bool array
        Which steps fall inside the trajectory.
    H : int
        The horizon.
    U : (N, H, n_u) array or None
        The windows' recorded inputs, for a controlled task.

    Returns
    -------
    J : float
        The objective (with the ridge penalty).
    mse : float
        The mean squared error.
    rollout : RolloutResult
    """
    ro = model.rollout(X0, H, inputs=U)
    err = np.sum((ro.states[:, 1:] - Y) ** 2, axis=2)
    mse = float(np.sum(err[mask]) / max(int(mask.sum()), 1))
    return mse + model.regressor.penalty(model.regressor.coef_), mse, ro


def linearised_solve(reg, ro, X0, Y, mask, *, target: str, U=None) -> np.ndarray:
    """Step 3: ridge solution in W with the simulated states of ``ro`` held fixed.

    Parameters
    ----------
    reg : NormalEquationRidge
        Gives the feature map and the penalty.
    ro : RolloutResult
        The simulated windows.
    X0 : (N, d) array
        Window starts.
    Y : (N, H, d) array
        True states.
    mask : (N, H) bool array
        Steps inside the trajectory.
    target : {"delta", "next"}
        The model's target.
    U : (N, H, n_u) array or None
        The windows' inputs (features are taken at ``[x_hat, u]``).

    Returns
    -------
    (p, d) array
        W_lin.
    """
    N, H1, d = ro.states.shape
    H = H1 - 1
    keep = mask & ~held_steps(ro.diverged_at, H)
    p = reg.n_features_out_
    G = np.zeros((p, p))
    B = np.zeros((p, d))
    n = 0
    rows_per = max(1, _ROW_CHUNK // H)
    for a in range(0, N, rows_per):
        b = min(N, a + rows_per)
        S = ro.states[a:b, :H]  # states the features are taken at, tau = 0..H-1
        Z = S.reshape(-1, d) if U is None else model_input(
            S.reshape(-1, d), U[a:b].reshape(-1, U.shape[-1]))
        F = reg.features(Z).reshape(b - a, H, p)
        if target == "delta":
            # np.cumsum(F, axis=1), in place: the same sequential sums (bit for bit), but
            # contiguous (rows, p) slabs instead of a strided scan along the middle axis
            # (3.7x faster on a (1638, 5, 1001) block; tests/test_fastpaths.py)
            for h in range(1, H):
                F[:, h] += F[:, h - 1]
            T_ = Y[a:b] - X0[a:b, None, :]
        else:
            T_ = Y[a:b]
        k = keep[a:b]
        if k.all():  # views, not copies: the same products
            Psi, Tk = F.reshape(-1, p), T_.reshape(-1, d)
        else:
            Psi, Tk = F[k], T_[k]
        G += Psi.T @ Psi
        B += Psi.T @ Tk
        n += len(Psi)
    return reg.solve(G, B, n)


@register
class LaggedError(IterativeLearner):
    """Minimize the lagged (multi-step) error by Abbeel et al.'s approximate scheme.

    Parameters
    ----------
    base : {"rff", "linear"} or a NormalEquationRidge
        Needs a fixed feature map (the objective is linear in its weights).
    base_params : dict, optional
        Constructor arguments of the base regressor.
    tune : {"one-step-cv", "multi-step-val", "none"}
        How the single-step start's sigma / lambda are chosen, as for
        :class:`~dadbench.learners.single_step.SingleStep`; they are kept.
    random_state : int
        Seed of the base regressor and the tuning.
    target : {"delta", "next"}
        Residual model (the default) or next-state model.
    horizon : int
        Lag horizon H (steps simulated from each start).
    starts : {"every", "first"}
        Window starts: every ``stride``-th step, or ``x_0`` only.
    stride : int
        Spacing of the window starts.
    iterations : int
        Maximum number of linearise / solve / line-search steps.
    max_halvings : int
        Line-search halvings before the solver stops.
    tol : float
        Stop when an accepted step lowers J by less than this fraction.

    Attributes
    ----------
    model_ : best-on-validation iterate
    final_model_ : last accepted iterate
    single_step_model_ : iterate 0
    objective_ : (n_iter + 1,) J at each accepted iterate (strictly decreasing)
    history_ : per-iteration dicts (J, lagged MSE, step size, halvings, train/val error)
    best_iteration_ : int
    stop_reason_ : str
    fit_seconds_ : float
    """

    name = "lagged-error"
    description = ("lagged multi-step error (Abbeel et al. 2005): linearise, solve, "
                   "line-search; residual RFF")
    _parameter_constraints = {
        **Learner._parameter_constraints,
        "horizon": [POSITIVE_INT],
        "starts": [STARTS],
        "stride": [POSITIVE_INT],
        "iterations": [NON_NEGATIVE_INT],
        "max_halvings": [NON_NEGATIVE_INT],
        "tol": [Constraint("a number", lambda v: isinstance(float(v), float))],
    }

    def __init__(self, *, base="rff", base_params=None, target="delta", tune="one-step-cv",
                 horizon=5, starts="every", stride=1, iterations=10, max_halvings=6,
                 tol=1e-4, random_state=0):
        self.base = base
        self.base_params = base_params
        self.target = target
        self.tune = tune
        self.horizon = horizon
        self.starts = starts
        self.stride = stride
        self.iterations = iterations
        self.max_halvings = max_halvings
        self.tol = tol
        self.random_state = random_state

    def fit(self, train, val=None, *, train_inputs=None, val_inputs=None, progress=None):
        """Fit from the single-step start by the linearise / solve / line-search scheme.

        Parameters
        ----------
        train : (K, T, d) array
            Training trajectories.
        val : (K_val, T, d) array or None
            Validation trajectories (the model choice; scored into ``history_``).
        train_inputs : (K, T-1, n_u) array or None
            A controlled task's recorded inputs of ``train`` (``None``: autonomous).
        val_inputs : (K_val, T-1, n_u) array or None
            The recorded inputs of ``val``.
        progress : callable or None
            Progress callback.

        Returns
        -------
        LaggedError
            self.

        Raises
        ------
        DadbenchError
            A base without a fixed feature map.
        """
        train, val, U_tr, U_va = self._check_data(train, val, train_inputs, val_inputs)
        t0 = time.perf_counter()
        reg, _, _ = self._fit_single_step(train, val, U_tr, U_va)
        if not isinstance(reg, NormalEquationRidge):
            raise DadbenchError(
                f"lagged-error needs a base with a fixed feature map (rff or linear), got "
                f"{self.base!r}: use --base rff or --base linear")
        win = dict(starts=self.starts, stride=self.stride, horizon=self.horizon)
        X0, Y, mask, H = windows(train, **win)
        Uw = window_inputs(U_tr, **win)
        model = self._wrap(reg)
        J, mse, ro = lagged_objective(model, X0, Y, mask, H, Uw)
        self._start(model, {"iteration": 0, "objective": J, "lagged_mse": mse, "step": None,
                            "halvings": None, **self._scores(model, train, val, U_tr, U_va),
                            "fit_seconds": time.perf_counter() - t0})
        self.objective_ = [J]
        self.stop_reason_ = "iterations"
        bar = progress.task("lagged-error iterations", total=int(self.iterations)) \
            if progress else None
        for it in range(1, int(self.iterations) + 1):
            t1 = time.perf_counter()
            W_old = reg.coef_
            W_lin = linearised_solve(reg, ro, X0, Y, mask, target=self.target, U=Uw)
            cand = copy.copy(reg)
            accepted = None
            for k in range(int(self.max_halvings) + 1):
                a = 0.5 ** k
                cand.coef_ = W_old + a * (W_lin - W_old)
                cmodel = self._wrap(cand)
                Jc, msec, roc = lagged_objective(cmodel, X0, Y, mask, H, Uw)
                if np.isfinite(Jc) and Jc < J:
                    accepted = (a, k, Jc, msec, roc)
                    break
            if accepted is None:
                self.stop_reason_ = "line search found no decrease"
                break
            a, k, Jc, msec, ro = accepted
            rel = (J - Jc) / max(abs(J), 1e-300)
            reg, model, J = cand, cmodel, Jc
            self.objective_.append(J)
            rec = {"iteration": it, "objective": J, "lagged_mse": msec, "step": a,
                   "halvings": k, **self._scores(model, train, val, U_tr, U_va),
                   "fit_seconds": time.perf_counter() - t1}
            self.history_.append(rec)
            self._offer(it, model, rec["val_nrmse_pct"])
            if bar:
                bar.advance(J=f"{J:.3g}", val=f"{rec['val_nrmse_pct']}")
            if rel < float(self.tol):
                self.stop_reason_ = f"relative decrease {rel:.2g} < tol"
                break
        if bar:
            bar.close()
        self.final_model_ = model
        self.objective_ = np.asarray(self.objective_)
        self.finish(t0)
        return self
