"""Polynomial NARX by sysidentpy's FROLS, one model per state channel, rolled out jointly.

sysidentpy (0.9.0) identifies a single output ``y`` with exogenous inputs ``X``. A state
``x`` (d,) of a dynamics task is d such models: model j predicts ``x_j(t+1)`` from the lags
``x_j(t), ..., x_j(t-ylag+1)`` of its own channel and the lags ``(t, ..., t-xlag+1)`` of
the other d-1 channels and of the task's inputs ``u``, its exogenous ``X``. In free run
the other channels are the model's own predictions, so the d models are stepped *together*:
:class:`NARXModel` is that joint free-run simulation, batched over trajectories.

Each step evaluates sysidentpy's own representation of a fitted model: the regressor
codes of ``final_model`` turned into an exponent matrix by sysidentpy's
``_code2exponents`` (the code its free-run ``predict`` uses), applied to the lag vector
in sysidentpy's order (``y`` lags oldest first, then each input's lags oldest first),
``prod(lags ** exponents) @ theta``. For one output this is sysidentpy's free-run
``predict(steps_ahead=None)`` (tests/test_narx.py checks it to float precision).

The history before t = 0. A rollout starts from ``x_0`` alone, as every other learner's
does: the lags before t = 0 are ``x_0`` repeated (and ``u_0`` for the inputs), so the
scored rollout gets no true state beyond ``x_0``. The one-step :meth:`NARXModel.predict`
does the same (constant past). The rollout itself is the shared
:func:`dadbench.model.rollout.rollout`, on the lag window ``[x_{t-L+1}, ..., x_t]`` as its
state, so divergence is detected and held as for every other model.

Fitting over many trajectories: :func:`fit_frols` stacks sysidentpy's regressor matrix of
each trajectory (its ``build_lagged_matrix`` and ``Polynomial.fit``), so that no row mixes
two trajectories, and then runs the steps of ``FROLS.fit`` on the stack: the information
criterion, the error-reduction-ratio selection and the parameter estimate. With one
trajectory it gives the model ``FROLS.fit`` gives (tested).
"""

from __future__ import annotations

import numpy as np

from dadbench.arrays import check_input_width
from dadbench.errors import DadbenchError
from dadbench.model.rollout import RolloutResult, rollout

#: The install line of the narx extra (sysidentpy 0.9.0 pins numpy<=2.3.5, which would
#: downgrade the numpy the committed records were made with; it runs on numpy 2.4).
SYSIDENTPY_INSTALL = "pip install --no-deps sysidentpy==0.9.0"


def import_sysidentpy():
    """Sysidentpy's FROLS, Polynomial, LeastSquares and build_lagged_matrix.

    Returns
    -------
    tuple

    Raises
    ------
    DadbenchError
        When sysidentpy is not installed; the line names the install command.
    """
    try:
        from sysidentpy.basis_function import Polynomial
        from sysidentpy.model_structure_selection import FROLS
        from sysidentpy.model_structure_selection.ofr_base import get_min_info_value
        from sysidentpy.parameter_estimation import LeastSquares
        from sysidentpy.utils.information_matrix import build_lagged_matrix
    except ImportError as exc:
        raise DadbenchError(f"the narx learner needs sysidentpy ({exc}): install it with "
                            f"`{SYSIDENTPY_INSTALL}`") from None
    return FROLS, Polynomial, LeastSquares, build_lagged_matrix, get_min_info_value


def make_frols(*, lag: int, degree: int, n_exog: int, n_info_values: int,
               info_criteria: str = "aic"):
    """An unfitted FROLS.

    Parameters
    ----------
    lag : int
        Lags 1..``lag`` of the output and of each input.
    degree : int
        Degree of the polynomial basis.
    n_exog : int
        Number of exogenous inputs.
    n_info_values : int
        Most terms the information criterion is evaluated over.
    info_criteria : str
        Sysidentpy's criterion choosing the number of terms (``"aic"``, ...).

    Returns
    -------
    sysidentpy FROLS
        Least squares, unfitted.
    """
    FROLS, Polynomial, LeastSquares, _, _ = import_sysidentpy()
    lag = int(lag)
    xlag = lag if n_exog == 1 else [list(range(1, lag + 1))] * int(n_exog)
    return FROLS(ylag=lag, xlag=xlag, order_selection=True,
                 info_criteria=info_criteria, n_info_values=int(n_info_values),
                 estimator=LeastSquares(), basis_function=Polynomial(degree=int(degree)),
                 model_type="NARMAX")


def fit_frols(model, ys: list[np.ndarray], Xs: list[np.ndarray]):
    """``FROLS.fit`` over several trajectories.

    The regressor matrices of the trajectories are stacked (each drops its own first
    ``max_lag`` rows, as sysidentpy does for one), then FROLS's steps run on the stack.

    Parameters
    ----------
    model : sysidentpy FROLS
        From :func:`make_frols`; fitted in place.
    ys : list of (T_k, 1) arrays
        The output of each trajectory.
    Xs : list of (T_k, p) arrays
        The exogenous inputs of each trajectory.

    Returns
    -------
    sysidentpy FROLS
        ``model``, fitted.

    Raises
    ------
    DadbenchError
        When the estimate has non-finite parameters.
    """
    *_, build_lagged_matrix, get_min_info_value = import_sysidentpy()
    L = model.max_lag
    psi = np.vstack([model.basis_function.fit(
        build_lagged_matrix(X, y, model.xlag, model.ylag, model.model_type),
        L, model.ylag, model.xlag, model.model_type, predefined_regressors=None)
        for y, X in zip(ys, Xs, strict=True)])
    # FROLS reads its target as y[max_lag:]: a stand-in block in front of the stacked targets
    y = np.vstack([np.zeros((L, 1))] + [yk[L:] for yk in ys])
    model.n_inputs = int(Xs[0].shape[1])
    model.regressor_code = model.regressor_space(model.n_inputs)
    model.n_info_values = min(int(model.n_info_values), psi.shape[1])
    # one ERR run: FROLS selects greedily, so the n-term model is the first n pivots of
    # the n_info_values-term run for every n (what information_criterion reruns per n)
    err, piv, psi_sel = model.run_mss_algorithm(psi, y, model.n_info_values)[:3]
    target = y[L:]
    model.info_values = info_values(model, psi_sel, target)
    n_terms = int(get_min_info_value(model.info_values))
    model.n_terms = n_terms
    model.err = err[:n_terms] if len(err) > n_terms else err
    model.pivv = np.asarray(piv, dtype=np.intp).reshape(-1)[:n_terms]
    model.final_model = model.regressor_code[model.pivv, :].copy()
    model.theta = model.estimator.optimize(psi_sel[:, :n_terms], target)
    if not np.all(np.isfinite(model.theta)):
        raise DadbenchError("FROLS gave non-finite parameters (an ill-conditioned regressor "
                            "matrix): use a lower degree or lag (--learner-param degrees=...)")
    return model


def info_values(model, psi_sel: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Sysidentpy's information criterion of the models with 1..n terms, from one ERR run.

    The least-squares fit of the first n selected columns ``psi_sel`` and the criterion of
    its residual variance, as ``FROLS.information_criterion`` computes it (tested equal).

    Parameters
    ----------
    model : sysidentpy FROLS
        Gives the criterion and its settings.
    psi_sel : (rows, n) array
        The selected regressor columns, in selection order.
    target : (rows,) or (rows, 1) array
        The output.

    Returns
    -------
    (n,) array
    """
    n_samples = target.shape[0]
    out = np.full(psi_sel.shape[1], np.nan)
    for i in range(psi_sel.shape[1]):
        A = psi_sel[:, : i + 1]
        res = target - A @ model.estimator.optimize(A, target)
        out[i] = model.info_criteria_function(i + 1, n_samples, float(np.var(res, ddof=1)))
    return out


def exponents(model) -> np.ndarray:
    """Exponent matrix of a fitted FROLS, by sysidentpy's own ``_code2exponents``.

    It is what its free-run predict evaluates.

    Parameters
    ----------
    model : sysidentpy FROLS
        Fitted.

    Returns
    -------
    (n_terms, max_lag * (1 + n_inputs)) array
    """
    return np.vstack([model._code2exponents(code=c) for c in model.final_model])


def lagged_inputs(inputs: np.ndarray | None, lag: int) -> np.ndarray | None:
    """The lag window of the inputs at every step.

    At step t it is ``[u_{t-lag+1}, ..., u_t]`` (oldest first), the inputs before t = 0
    being ``u_0``.

    Parameters
    ----------
    inputs : (N, S, n_u) array or None
        The inputs.
    lag : int
        Window length.

    Returns
    -------
    (N, S, lag * n_u) array or None
    """
    if inputs is None or inputs.shape[-1] == 0:
        return None
    U = np.asarray(inputs, dtype=np.float64)
    pad = np.repeat(U[:, :1], lag - 1, axis=1)
    full = np.concatenate([pad, U], axis=1)
    win = np.stack([full[:, i : i + U.shape[1]] for i in range(lag)], axis=2)
    return win.reshape(U.shape[0], U.shape[1], -1)


class NARXModel:
    """d fitted FROLS models stepped together.

    It has the interface of :class:`~dadbench.model.dynamics.DynamicsModel` (``predict``,
    ``rollout``, ``simulate``, ``bounds``, ``n_inputs``).

    Parameters
    ----------
    models : list of sysidentpy FROLS
        d fitted models, model j with exogenous columns ``order[j]`` (kept as ``models``).
    lag : int
        Every model's ``max_lag``.
    bounds : (lo, hi)
        The divergence bound box of the states.
    n_inputs : int
        Width n_u of the exogenous input.
    """

    def __init__(self, models, *, lag: int, bounds, n_inputs: int = 0):
        self.lag = int(lag)
        self.bounds = bounds
        self.n_inputs = int(n_inputs)
        self.d = len(models)
        self.models = list(models)
        self.terms = [(exponents(m), np.asarray(m.theta, dtype=np.float64).reshape(-1))
                      for m in models]
        self.final_models = [np.asarray(m.final_model).tolist() for m in models]
        d = self.d
        # channel order of model j's lag vector: itself, the other states, the inputs
        self.order = [np.array([j] + [i for i in range(d) if i != j]
                               + list(range(d, d + self.n_inputs))) for j in range(d)]

    def _step(self, H: np.ndarray) -> np.ndarray:
        """Next states (N, d) from the lag window H (N, L, d + n_u), oldest first."""
        N = H.shape[0]
        out = np.empty((N, self.d))
        for j, (E, theta) in enumerate(self.terms):
            raw = H[:, :, self.order[j]].transpose(0, 2, 1).reshape(N, -1)
            out[:, j] = np.prod(raw[:, None, :] ** E[None], axis=2) @ theta
        return out

    def _window_step(self, Z: np.ndarray, Uw: np.ndarray | None = None) -> np.ndarray:
        """One step of the lag window: Z (N, L*d) -> (N, L*d)."""
        N, L, d = Z.shape[0], self.lag, self.d
        H = Z.reshape(N, L, d)
        if Uw is not None:
            H = np.concatenate([H, Uw.reshape(N, L, -1)], axis=2)
        return np.concatenate([Z[:, d:], self._step(H)], axis=1)

    def predict(self, X: np.ndarray, U: np.ndarray | None = None) -> np.ndarray:
        """One-step prediction, the past held constant.

        Parameters
        ----------
        X : (n, d) array
            States.
        U : (n, n_u) array or None
            Inputs.

        Returns
        -------
        (n, d) array
        """
        X = np.asarray(X, dtype=np.float64)
        U = check_input_width(U, self.n_inputs, X.shape[:-1])
        H = np.repeat(X[:, None], self.lag, axis=1)
        if U is not None and U.shape[-1]:
            H = np.concatenate([H, np.repeat(np.asarray(U, float)[:, None], self.lag, 1)], 2)
        with np.errstate(over="ignore", invalid="ignore"):
            return self._step(H)

    def rollout(self, x0: np.ndarray, steps: int, *, inputs=None, out=None) -> RolloutResult:
        """Joint free run from ``x0`` alone (lags before t = 0 are ``x_0``), replaying ``inputs``.

        It is the shared rollout on the lag window.

        Parameters
        ----------
        x0 : (N, d) array
            Start states.
        steps : int
            Number of predicted steps.
        inputs : (N, steps, n_u) array or None
            Exogenous inputs.
        out : (N, steps + 1, d) array or None
            Preallocated output buffer.

        Returns
        -------
        RolloutResult
        """
        x0 = np.asarray(x0, dtype=np.float64)
        inputs = check_input_width(inputs, self.n_inputs, (x0.shape[0], steps))
        Uw = lagged_inputs(inputs, self.lag)
        z0 = np.tile(x0, (1, self.lag))
        b = None if self.bounds is None else tuple(np.tile(np.asarray(v), self.lag)
                                                   for v in self.bounds)
        res = rollout(self._window_step, z0, steps, inputs=Uw, bounds=b)
        states = res.states[:, :, (self.lag - 1) * self.d:]
        if out is not None:
            out[...] = states
            states = out
        else:
            states = np.ascontiguousarray(states)
        return RolloutResult(states=states, diverged_at=res.diverged_at)

    def simulate(self, trajs: np.ndarray, inputs: np.ndarray | None = None) -> RolloutResult:
        """Roll out from each trajectory's first state over its length.

        Parameters
        ----------
        trajs : (K, T, d) array
            Trajectories.
        inputs : (K, T-1, n_u) array or None
            Their recorded inputs.

        Returns
        -------
        RolloutResult
        """
        return self.rollout(trajs[:, 0], trajs.shape[1] - 1, inputs=inputs)
