"""Backpropagation through time: the multi-step error of the RFF model, by gradient.

The objective is the lagged error of :mod:`dadbench.learners.lagged_error` (same windows,
same ridge penalty), but minimized over the RFF weights ``W`` (p, d) *directly*, with
analytic gradients through the cos/sin features and L-BFGS
(``scipy.optimize.minimize(method="L-BFGS-B")``), starting from the single-step ridge
solution::

    z = (x - mu) / s,   u = Omega^T z,   phi(x) = [cos u, sin u, 1] / sqrt(m)
    x_hat_{h} = W^T phi(x_hat_{h-1})        (+ x_hat_{h-1} with target="delta")

    d phi / d x = [-sin u * Omega^T ; cos u * Omega^T] diag(1/s) / sqrt(m)

The adjoint ``a_h = dL/d x_hat_h`` is carried backwards from ``h = H`` to ``1``;
``dL/dW = sum_h phi(x_hat_{h-1})^T a_h``. The windows are processed in chunks, so memory
is O(chunk * H * p), whatever the number of windows.

The differentiable forward is this module's own (the shared rollout has no gradients); it
clips states to the divergence bound box instead of stopping a row, so the objective
stays finite. Evaluation, validation selection and everything outside the optimizer go
through the shared :func:`dadbench.model.rollout.rollout`.

Gradient collapse (the paper's claim) is recorded, not assumed: ``gradient_norms_`` holds,
at the start and at the end of the optimization,

* ``dW_per_step``: the norm of step ``h``'s share ``phi(x_hat_{h-1})^T a_h`` of dL/dW;
* ``adjoint_last``: ``||d l_H / d x_hat_h||`` for ``h = H .. 0``, the gradient of the
  *final* step's loss carried back through the model (it collapses if it shrinks
  geometrically with ``H - h``).
"""

from __future__ import annotations

import copy
import time

import numpy as np
import scipy.optimize

from dadbench.errors import DadbenchError
from dadbench.learners.base import (
    NON_NEGATIVE_INT,
    POSITIVE_INT,
    STARTS,
    IterativeLearner,
    Learner,
    register,
)
from dadbench.learners.windows import window_inputs, windows
from dadbench.model.regressors import RFFRidge

_CHUNK = 2048
#: Rows per block of the fast path: its H blocks of cos/sin features (H * 64 * 2m
#: float64, 2.5 MB at H = 5, m = 500) stay in cache between the forward and backward
#: passes. 64 has the best worst case of the block sizes measured (docs/measured.md).
_FAST_CHUNK = 64


class RFFRollout:
    """Differentiable multi-step forward of a fitted :class:`RFFRidge` (float64).

    Parameters
    ----------
    reg : fitted RFFRidge (its standardization and frequencies are used; ``W`` is passed)
    target : {"next", "delta"}
    bounds : (lo, hi) or None
        States are clipped to this box (zero gradient outside it).
    trig_dtype : numpy dtype
        dtype of the cos/sin evaluation (float32 is faster; float64 for tests).
    """

    def __init__(self, reg: RFFRidge, *, target: str, bounds=None, trig_dtype=np.float64):
        self.standardize = reg.standardize
        self.penalty = reg.penalty  # the ridge term of the objective
        self.s = reg.scale_
        self.Om = reg.omega_
        self.m = reg.omega_.shape[1]
        self.target = target
        self.bounds = bounds
        self.trig_dtype = trig_dtype

    def _phi(self, x, u_in=None):
        """``phi(x)`` (n, p) and its cos and sin parts (n, m), for the backward pass.

        The regressor's standardization, but not its ``raw_features``: the trig dtype is
        an option here, the projection is one product (``raw_features`` blocks it, which
        may round differently), and the backward pass needs cos and sin apart.
        """
        if u_in is not None:  # a controlled model's features are taken at [x, u]
            x = np.concatenate([x, u_in], axis=1)
        u = (self.standardize(x) @ self.Om).astype(self.trig_dtype)
        c = np.cos(u).astype(np.float64)
        sn = np.sin(u).astype(np.float64)
        inv = 1.0 / np.sqrt(self.m)
        phi = np.empty((len(x), 2 * self.m + 1))
        phi[:, : self.m] = c * inv
        phi[:, self.m : 2 * self.m] = sn * inv
        phi[:, -1] = 1.0
        return phi, c, sn

    def loss_grad(self, W, X0, Y, mask, *, weight: float, diagnostics: bool = False,
                  U=None, fast: bool = True):
        """Sum of ``weight * mask * ||x_hat_h - y_h||^2`` and its gradient in ``W``.

        Without ``diagnostics`` and with ``fast`` this is :meth:`_loss_grad_fast` (the
        same sums in another order, equal to 1e-12 relative: ``tests/test_fastpaths.py``);
        otherwise the plain step-by-step loop below, the fast path's reference.

        Parameters
        ----------
        W : (p, d) array
            Weights.
        X0 : (N, d) array
            Window starts.
        Y : (N, H, d) array
            True states.
        mask : (N, H) bool array
            Steps that count.
        weight : float
            The factor of each squared error (1/n for a mean).
        diagnostics : bool
            Also return per-step gradient norms (see the module docstring).
        U : (N, H, n_u) array or None
            The windows' recorded inputs (not differentiated).
        fast : bool
            Use the fast path where it applies.

        Returns
        -------
        loss : float
        grad : (p, d) array
        diag : dict or None
        """
        if fast and not diagnostics:
            return (*self._loss_grad_fast(W, X0, Y, mask, weight=weight, U=U), None)
        N, H, d = Y.shape
        m = self.m
        inv = 1.0 / np.sqrt(m)
        Om_x, s_x = self.Om[:d], self.s[:d]  # the state part of the input
        loss = 0.0
        grad = np.zeros_like(W)
        dW_steps = np.zeros((H, *W.shape)) if diagnostics else None
        adj_last = np.zeros(H + 1) if diagnostics else None
        for a0 in range(0, N, _CHUNK):
            b0 = min(N, a0 + _CHUNK)
            n = b0 - a0
            xs = [X0[a0:b0]]
            phis, cs, sns, inside = [], [], [], []
            for _h in range(H):
                phi, c, sn = self._phi(xs[-1], None if U is None else U[a0:b0, _h])
                nxt = phi @ W
                if self.target == "delta":
                    nxt = nxt + xs[-1]
                if self.bounds is not None:
                    ins = (nxt >= self.bounds[0]) & (nxt <= self.bounds[1])
                    nxt = np.clip(nxt, self.bounds[0], self.bounds[1])
                else:
                    ins = None
                phis.append(phi)
                cs.append(c)
                sns.append(sn)
                inside.append(ins)
                xs.append(nxt)
            mk = mask[a0:b0]
            res = [(xs[h + 1] - Y[a0:b0, h]) * mk[:, h, None] for h in range(H)]
            loss += weight * float(sum(np.sum(r * r) for r in res))
            adjs = [np.zeros((n, d))]
            if diagnostics:
                adjs.append(np.zeros((n, d)))  # only the last step's loss
            for h in range(H - 1, -1, -1):  # x_{h+1} = f(x_h)
                adjs[0] = adjs[0] + 2.0 * weight * res[h]
                if diagnostics and h == H - 1:
                    adjs[1] = 2.0 * weight * res[h]
                    adj_last[H] += float(np.sum(adjs[1] ** 2))
                for i, ad in enumerate(adjs):
                    if inside[h] is not None:
                        ad = ad * inside[h]
                    if i == 0:
                        gw = phis[h].T @ ad
                        grad += gw
                        if diagnostics:
                            dW_steps[h] += gw
                    gphi = ad @ W.T
                    gu = (-gphi[:, :m] * sns[h] + gphi[:, m : 2 * m] * cs[h]) * inv
                    gx = (gu @ Om_x.T) / s_x
                    if self.target == "delta":
                        gx = gx + ad
                    adjs[i] = gx
                    if diagnostics and i == 1:
                        adj_last[h] += float(np.sum(gx**2))
        diag = None
        if diagnostics:
            diag = {"dW_per_step": [float(np.linalg.norm(g)) for g in dW_steps],
                    "adjoint_last": np.sqrt(adj_last).tolist()}
        return loss, grad, diag

    def _loss_grad_fast(self, W, X0, Y, mask, *, weight: float, U=None):
        """``(loss, grad)`` of :meth:`loss_grad` by the fast path (tested equal to the plain one).

        * small blocks of rows (:data:`_FAST_CHUNK`), so each step's features are still in
          cache when the backward pass reads them again;
        * the features are ``CS = [cos u, sin u]`` (no ``phi`` assembled): the forward is
          ``CS @ (W_cs / sqrt(m)) + w_0``, the weight gradient ``CS^T a`` per step;
        * the backward through the features is one product and one in-place multiply:
          ``g = a @ [W_s; -W_c]^T``, ``g *= CS`` (then ``g``'s halves sum to
          ``cos u * (a W_s^T) - sin u * (a W_c^T)``), ``dL/dx = g @ [Om'; Om']`` with
          ``Om' = Omega_x^T / s``.
        """
        N, H, d = Y.shape
        m = self.m
        inv = 1.0 / np.sqrt(m)
        Wcs = W[:-1] * inv
        w0 = W[-1]
        WswT = np.ascontiguousarray(np.concatenate([Wcs[m:], -Wcs[:m]]).T)  # (d, 2m)
        OmT = (self.Om[:d] / self.s[:d, None]).T  # (m, d): the state part of the input
        Om2 = np.ascontiguousarray(np.concatenate([OmT, OmT]))  # (2m, d)
        lo, hi = (None, None) if self.bounds is None else self.bounds
        chunk = _FAST_CHUNK
        CS = np.empty((H, chunk, 2 * m))
        gbuf = np.empty((chunk, 2 * m))
        loss = 0.0
        g_cs = np.zeros((2 * m, d))
        g_0 = np.zeros(d)
        for a0 in range(0, N, chunk):
            b0 = min(N, a0 + chunk)
            n = b0 - a0
            x = X0[a0:b0]
            inside, res = [], []
            for h in range(H):
                xin = x if U is None else np.concatenate([x, U[a0:b0, h]], axis=1)
                proj = (self.standardize(xin) @ self.Om).astype(self.trig_dtype)
                cs = CS[h, :n]
                np.cos(proj, out=cs[:, :m])
                np.sin(proj, out=cs[:, m:])
                nxt = cs @ Wcs
                nxt += w0
                if self.target == "delta":
                    nxt += x
                if lo is not None:
                    inside.append((nxt >= lo) & (nxt <= hi))
                    np.clip(nxt, lo, hi, out=nxt)
                else:
                    inside.append(None)
                r = (nxt - Y[a0:b0, h]) * mask[a0:b0, h, None]
                loss += weight * float(np.sum(r * r))
                res.append(r)
                x = nxt
            ad = np.zeros((n, d))
            for h in range(H - 1, -1, -1):
                ad = ad + 2.0 * weight * res[h]
                if inside[h] is not None:
                    ad = ad * inside[h]
                cs = CS[h, :n]
                g_cs += cs.T @ ad
                g_0 += ad.sum(axis=0)
                g = gbuf[:n]
                np.matmul(ad, WswT, out=g)
                np.multiply(g, cs, out=g)
                gx = g @ Om2
                if self.target == "delta":
                    gx += ad
                ad = gx
        grad = np.empty_like(W)
        grad[:-1] = g_cs * inv
        grad[-1] = g_0
        return loss, grad


@register
class BPTT(IterativeLearner):
    """Multi-step squared error of the RFF model, minimized by L-BFGS with analytic gradients.

    That is backpropagation through time.

    Parameters
    ----------
    base : "rff"
        The only base with gradients here.
    base_params : dict, optional
        Constructor arguments of the RFF base.
    target : {"next", "delta"}
        Predict the next state or the residual ``x_{t+1} - x_t``.
    tune : {"one-step-cv", "multi-step-val", "none"}
        How the start's sigma and lambda are chosen; as for
        :class:`~dadbench.learners.single_step.SingleStep`, the start is that model and its
        tuned lambda is the penalty of the objective.
    horizon : int
        Steps simulated from each start (H).
    starts : {"every", "first"}
        Window start points, as for lagged-error.
    stride : int
        Spacing of the window starts.
    max_iter : int
        L-BFGS iterations.
    float32_trig : bool
        Evaluate cos/sin in float32 (faster; its accuracy: ``docs/measured.md``).
    random_state : int
        Seed of the RFF frequencies and the tuning folds.

    Attributes
    ----------
    model_ : the better of start and optimum on validation
    single_step_model_ : the start
    gradient_norms_ : {"initial": {...}, "final": {...}} (see the module doc)
    history_ : per-L-BFGS-iteration objective and gradient norm; the first and last
        entries also carry train/val multi-step errors and the per-step gradient norms
        (``grad_norm_per_step``, ``adjoint_last_per_step``), so run records show them
    optimizer_ : dict (scipy's message, nit, nfev)
    best_iteration_ : int
    fit_seconds_ : float
    """

    name = "bptt"
    description = ("multi-step error by backprop through time: analytic RFF gradients, "
                   "L-BFGS from single-step")
    _parameter_constraints = {
        **Learner._parameter_constraints,
        "horizon": [POSITIVE_INT],
        "starts": [STARTS],
        "stride": [POSITIVE_INT],
        "max_iter": [NON_NEGATIVE_INT],
    }

    def __init__(self, *, base="rff", base_params=None, target="next", tune="one-step-cv",
                 horizon=5, starts="every", stride=1, max_iter=30, float32_trig=True,
                 random_state=0):
        self.base = base
        self.base_params = base_params
        self.target = target
        self.tune = tune
        self.horizon = horizon
        self.starts = starts
        self.stride = stride
        self.max_iter = max_iter
        self.float32_trig = float32_trig
        self.random_state = random_state

    def objective(self, W, X0, Y, mask, *, diagnostics=False, U=None):
        """Mean multi-step squared error + lam ||W'||^2, and its gradient.

        Parameters
        ----------
        W : (p, d) array
            Weights.
        X0 : (N, d) array
            Window starts.
        Y : (N, H, d) array
            True states.
        mask : (N, H) bool array
            Steps that count.
        diagnostics : bool
            Also return per-step gradient norms.
        U : (N, H, n_u) array or None
            The windows' inputs.

        Returns
        -------
        loss : float
        grad : (p, d) array
        diag : dict or None
        """
        n = max(int(mask.sum()), 1)
        loss, grad, diag = self.forward_.loss_grad(W, X0, Y, mask, weight=1.0 / n,
                                                   diagnostics=diagnostics, U=U)
        loss += self.forward_.penalty(W)
        grad = grad.copy()
        grad[:-1] += 2.0 * self.alpha_ * W[:-1]
        return loss, grad, diag

    def fit(self, train, val=None, *, train_inputs=None, val_inputs=None, progress=None):
        """Fit from the single-step start by L-BFGS on the multi-step objective.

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
        BPTT
            self.

        Raises
        ------
        DadbenchError
            A base other than RFF.
        """
        train, val, U_tr, U_va = self._check_data(train, val, train_inputs, val_inputs)
        t0 = time.perf_counter()
        reg, _, _ = self._fit_single_step(train, val, U_tr, U_va)
        if not isinstance(reg, RFFRidge):
            raise DadbenchError(
                f"bptt needs the RFF base (analytic gradients through cos/sin), got "
                f"{self.base!r}: use --base rff")
        self.alpha_ = float(reg.alpha)
        self.forward_ = RFFRollout(reg, target=self.target, bounds=self.bounds_,
                                   trig_dtype=np.float32 if self.float32_trig else np.float64)
        win = dict(starts=self.starts, stride=self.stride, horizon=self.horizon)
        X0, Y, mask, H = windows(train, **win)
        Uw = window_inputs(U_tr, **win)
        W0 = reg.coef_.copy()
        shape = W0.shape
        J0, g0, diag0 = self.objective(W0, X0, Y, mask, diagnostics=True, U=Uw)
        scale = 1.0 / max(J0, 1e-300)  # L-BFGS tolerances are absolute: start at J = 1

        last = {}

        def f(w):
            J, g, _ = self.objective(w.reshape(shape), X0, Y, mask, U=Uw)
            last.update(x=w.copy(), J=J, g=g)
            return J * scale, (g * scale).ravel()

        model0 = self._wrap(reg)
        self._start(model0, {"iteration": 0, "objective": J0,
                             "grad_norm": float(np.linalg.norm(g0)),
                             "grad_norm_per_step": diag0["dW_per_step"],
                             "adjoint_last_per_step": diag0["adjoint_last"],
                             **self._scores(model0, train, val, U_tr, U_va),
                             "fit_seconds": time.perf_counter() - t0})
        t1 = time.perf_counter()
        bar = progress.task("BPTT (L-BFGS)", total=int(self.max_iter)) if progress else None

        def callback(intermediate_result):
            w = intermediate_result.x
            if "x" in last and np.array_equal(last["x"], w):
                J, g = last["J"], last["g"]
            else:
                J, g, _ = self.objective(w.reshape(shape), X0, Y, mask, U=Uw)
            self.history_.append({"iteration": len(self.history_), "objective": J,
                                  "grad_norm": float(np.linalg.norm(g))})
            if bar:
                bar.advance(J=f"{J:.4g}")

        res = scipy.optimize.minimize(f, W0.ravel(), jac=True, method="L-BFGS-B",
                                      callback=callback,
                                      options={"maxiter": int(self.max_iter)})
        if bar:
            bar.close()
        W = res.x.reshape(shape)
        J1, _, diag1 = self.objective(W, X0, Y, mask, diagnostics=True, U=Uw)
        final = copy.copy(reg)
        final.coef_ = W
        model1 = self._wrap(final)
        self.final_model_ = model1
        self.optimizer_ = {"message": str(res.message), "nit": int(res.nit),
                           "nfev": int(res.nfev), "objective_start": J0,
                           "objective_end": J1, "seconds": time.perf_counter() - t1}
        self.gradient_norms_ = {"horizon": H, "initial": diag0, "final": diag1}
        end = self._scores(model1, train, val, U_tr, U_va)
        if len(self.history_) == 1:
            self.history_.append({"iteration": 1, "objective": J1, "grad_norm": None})
        self.history_[-1].update(end, fit_seconds=time.perf_counter() - t1,
                                 grad_norm_per_step=diag1["dW_per_step"],
                                 adjoint_last_per_step=diag1["adjoint_last"])
        self._offer(len(self.history_) - 1, model1, end["val_nrmse_pct"])
        self.finish(t0)
        return self
