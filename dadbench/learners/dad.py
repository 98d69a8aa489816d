"""DaD, Data as Demonstrator (Venkatraman, Hebert & Bagnell 2015, Algorithm 1).

Each iteration rolls the current model out on the training trajectories, pairs every
predicted state ``x_hat_t`` with the *true* next state ``x_{t+1}`` (the data
"demonstrates" the correction), aggregates the pairs with everything seen so far, and
refits. The returned model is the iterate with the lowest multi-step error on the
**validation** trajectories, iterate 0 (the single-step model) included
(:class:`~dadbench.learners.base.IterativeLearner`).

Options beyond the plain algorithm (the paper's own remarks):

* ``starts="every"``: start rollouts at every ``stride``-th step of each training
  trajectory, not only at ``x_0`` ("better utilization of the dataset can be achieved by
  starting at other points");
* ``horizon``: roll out at most this many steps from each start (``None``: to the end);
* ``truncate``: drop a rollout's pairs from the first step whose deviation from the truth
  exceeds ``truncate`` times the iteration's median deviation (the paper's "thresholding
  or filtering step" for large late-horizon corrections).

Non-finite or diverged predictions are never aggregated.

Aggregation
-----------
Base regressors with ``partial_fit`` and ``incremental = True`` (RFF and linear ridge)
add only the new rows to their normal equations, so memory stays O(features^2). On a
:class:`~dadbench.model.regressors.NormalEquationRidge` without truncation one iteration
is :func:`dad_terms`, which builds each predicted state's features once, for the next
prediction and for the Gram update (tested equal to :func:`dad_pairs` + ``partial_fit``).
Every other regressor is refit on the aggregate each iteration, capped at
``max_aggregate`` rows: the single-step pairs are always kept, and of the DaD pairs a
uniform random subset over all iterations so far
(:class:`~dadbench.learners.aggregate.Reservoir`); with ``refresh < 1`` a forest refits only
that share of its trees (:func:`~dadbench.learners.aggregate.refit`). ``history_`` records
``aggregate_size`` (rows used) and ``pairs_seen``.

Defaults
--------
``variants="auto"``: the registered ``dad`` fits a small family from one shared iterate 0
(restarts from every step with horizon 3, with horizon 5, and the authors' full-horizon
filtered loop, :mod:`~dadbench.learners.dad_paper`), each for at most ``iterations=30``
iterations with early stopping (``patience=5``), and returns the best iterate of the
best variant on the **validation** split (:mod:`~dadbench.learners.dad_select`; the
record's ``learner.variant`` / ``learner.variants`` say which won and hold each
variant's validation curve). No single variant wins on every task
(``results/dad_variants.md``, ``results/dad_select_cost.md``), so the task's own
validation split chooses. ``variants=None`` runs the one configuration ``starts`` /
``horizon`` / ``truncate`` (the previous default: ``horizon=3``, 10 iterations).
Each restart iteration adds ``K_train * (T - 2) * min(H, T - 2)`` rows.
"""

from __future__ import annotations

import time

import numpy as np

import dadbench.seeding as seeding
from dadbench.learners.aggregate import Reservoir, check_refresh, refit
from dadbench.learners.base import (
    NON_NEGATIVE_INT,
    POSITIVE,
    POSITIVE_INT,
    REFRESH,
    STARTS,
    Constraint,
    IterativeLearner,
    Learner,
    one_of,
    register,
)
from dadbench.learners.dad_select import VARIANTS_CONSTRAINT, select_variant
from dadbench.learners.windows import plan
from dadbench.model import regressors
from dadbench.model.dynamics import make_targets, model_input
from dadbench.model.regressors import NormalEquationRidge
from dadbench.model.rollout import held_steps, in_bounds


def dad_pairs(model, train: np.ndarray, *, inputs: np.ndarray | None = None,
              starts: str = "every", stride: int = 1, horizon: int | None = None,
              truncate: float | None = None):
    """The corrections one DaD iteration aggregates.

    Rolls ``model`` out from the chosen start points of ``train``, replaying the recorded
    ``inputs`` of a controlled task, and pairs each prediction ``x_hat_{s+j}`` (j >= 1),
    with its recorded input ``u_{s+j}``, with the true ``x_{s+j+1}`` (the controlled DaD
    of Venkatraman et al. 2016).

    Parameters
    ----------
    model : DynamicsModel
        The current iterate.
    train : (K, T, d) array
        Training trajectories.
    inputs : (K, T-1, n_u) array or None
        Their recorded inputs.
    starts : {"every", "first"}
        Rollout starts (:func:`~dadbench.learners.windows.plan`).
    stride : int
        Spacing of the starts.
    horizon : int or None
        Most steps rolled out from each start.
    truncate : float or None
        Drop a rollout's pairs from the first step whose deviation exceeds this multiple
        of the iteration's median deviation.

    Returns
    -------
    X_hat : (n, d + n_u) array
        Predicted states and their inputs ``[x_hat, u]`` (regressor input).
    X_next : (n, d) array
        True next states.
    info : dict
        Counts (starts, kept, dropped by divergence / truncation).
    """
    K, T, d = train.shape
    s_idx, H = plan(T, starts=starts, stride=stride, horizon=horizon, lag=1)
    S = len(s_idx)
    j = np.arange(1, H + 1)
    tgt_idx = s_idx[:, None] + j[None, :] + 1  # (S, H) index of the true next state
    U = None
    if inputs is not None:
        # u_{s}..u_{s+H-1} drive the rollout; u_{s+j} goes with x_hat_{s+j} (j = 1..H)
        u_idx = np.minimum(s_idx[:, None] + np.arange(H + 1)[None, :], T - 2)  # (S, H+1)
        U = inputs[:, u_idx]  # (K, S, H+1, n_u)
        ro = model.rollout(train[:, s_idx].reshape(K * S, d), H,
                           inputs=U[:, :, :H].reshape(K * S, H, -1))
    else:
        ro = model.rollout(train[:, s_idx].reshape(K * S, d), H)
    pred = ro.states.reshape(K, S, H + 1, d)
    valid = np.broadcast_to(tgt_idx <= T - 1, (K, S, H)).copy()
    div = ro.diverged_at.reshape(K, S)
    valid &= ~held_steps(div, H)
    # rollouts that lost pairs to divergence (diverged at or before their last pair step)
    last = np.minimum(H, T - 2 - s_idx)  # (S,) the last step j with a true next state
    n_div = int(np.sum((div >= 0) & (div <= last[None, :])))
    cur_idx = np.minimum(tgt_idx - 1, T - 1)
    truth_cur = train[:, cur_idx]  # (K, S, H, d)
    truth_next = train[:, np.minimum(tgt_idx, T - 1)]
    hat = pred[:, :, 1:]
    dropped_trunc = 0
    if truncate is not None and valid.any():
        dev = np.linalg.norm(hat - truth_cur, axis=-1)
        thr = float(truncate) * float(np.median(dev[valid]))
        over = np.cumsum((dev > thr) & valid, axis=2) > 0
        dropped_trunc = int(np.sum(valid & over))
        valid &= ~over
    Xh = hat[valid]
    Xn = truth_next[valid]
    if U is not None:
        Xh = np.concatenate([Xh, U[:, :, 1:][valid]], axis=1)
    finite = np.all(np.isfinite(Xh), axis=1)
    Xh, Xn = Xh[finite], Xn[finite]
    info = {"starts": int(K * S), "horizon": int(H), "added": int(len(Xh)),
            "diverged_rollouts": n_div, "dropped_truncation": dropped_trunc}
    return Xh, Xn, info


def dad_terms(model, train: np.ndarray, *, inputs: np.ndarray | None = None,
              starts: str = "every", stride: int = 1, horizon: int | None = None):
    """The normal-equation terms of the pairs :func:`dad_pairs` returns, without the pairs.

    The fast path of one DaD iteration on a normal-equation base regressor
    (:class:`~dadbench.model.regressors.NormalEquationRidge`, target ``next`` or ``delta``).
    The rollout is done here, step by step over blocks of start rows, on the regressor's
    own feature map: the features of each predicted state ``[x_hat_{s+j}, u_{s+j}]`` are
    built once, and serve both as that pair's rows of the Gram update (one syrk per block)
    and as the input of the next prediction. :func:`dad_pairs` followed by
    ``accumulate`` builds them twice (once in the rollout's ``predict``, once for the
    Gram). A row leaves the block when it diverges (the rollout's own rule) or has no
    true next state left. No truncation (use :func:`dad_pairs` for that).

    Parameters
    ----------
    model : DynamicsModel
        The current iterate, over a :class:`NormalEquationRidge`.
    train : (K, T, d) array
        Training trajectories.
    inputs : (K, T-1, n_u) array or None
        Their recorded inputs.
    starts : {"every", "first"}
        Rollout starts.
    stride : int
        Spacing of the starts.
    horizon : int or None
        Most steps rolled out from each start.

    Returns
    -------
    G, B, yy, n
        Phi^T Phi, Phi^T Y, sum ||Y||^2 and the number of pairs.
    info : dict
        As :func:`dad_pairs`.

    Raises
    ------
    ValueError
        A target other than ``next`` or ``delta``.
    """
    chunk = regressors.GRAM_CHUNK  # read at call time (tests change it)
    reg = model.regressor
    K, T, d = train.shape
    s_idx, H = plan(T, starts=starts, stride=stride, horizon=horizon, lag=1)
    S = len(s_idx)
    p = reg.n_features_out_
    q = p + d
    if model.target not in ("next", "delta"):
        raise ValueError(f"target must be 'next' or 'delta', got {model.target!r}")
    delta = model.target == "delta"
    gain = reg.gain
    C = reg.raw_coef()
    flat_k, flat_s = np.divmod(np.arange(K * S), S)
    flat_s = s_idx[flat_s]
    A = np.zeros((q, q), order="F")
    buf = np.empty((min(chunk, K * S), q))
    yy, n, n_div = 0.0, 0, 0
    for c0 in range(0, K * S, chunk):
        k, s = flat_k[c0 : c0 + chunk], flat_s[c0 : c0 + chunk]
        cur = train[k, s]
        blk = buf[: len(k)]
        reg.raw_features(model_input(cur, None if inputs is None else inputs[k, s]),
                         out=blk[:, :p])
        for j in range(1, H + 1):
            with np.errstate(over="ignore", invalid="ignore"):
                nxt = blk[:, :p] @ C
                if delta:
                    nxt += cur
            ok = in_bounds(nxt, model.bounds)
            has_pair = s + j + 1 <= T - 1
            n_div += int(np.sum(~ok & has_pair))
            keep = ok & has_pair  # diverged, or no true next state: the row is done
            if not keep.all():
                k, s, nxt = k[keep], s[keep], nxt[keep]
            if not len(k):
                break
            cur = nxt
            blk = buf[: len(k)]
            reg.raw_features(model_input(cur, None if inputs is None else inputs[k, s + j]),
                             out=blk[:, :p])
            Y = train[k, s + j + 1]
            if delta:
                Y = Y - cur
            np.multiply(Y, gain, out=blk[:, p:])
            A = reg.gram_block(blk, A)
            yy += float(np.sum(Y * Y))
            n += len(k)
    G, B = reg.split_gram(A)
    info = {"starts": int(K * S), "horizon": int(H), "added": int(n),
            "diverged_rollouts": n_div, "dropped_truncation": 0}
    return G, B, yy, n, info


@register
class DaD(IterativeLearner):
    """Data as Demonstrator over any base regressor.

    Parameters
    ----------
    base : str or estimator
        The base regressor, as for :class:`~dadbench.learners.single_step.SingleStep`
        (iterate 0 is exactly that model).
    base_params : dict, optional
        Constructor arguments of the base regressor.
    target : {"next", "delta"}
        Predict the next state or the residual ``x_{t+1} - x_t``.
    tune : {"one-step-cv", "multi-step-val", "none"}
        How the base's hyperparameters are chosen (:mod:`dadbench.model.tuning`).
    random_state : int
        Seed of the base regressor, the tuning and the learner's own draws.
    iterations : int
        Most DaD iterations N (of each variant).
    variants : str or None
        ``"auto"`` (the default): fit each variant of :data:`~dadbench.learners.dad_select.FAMILY`
        from the shared iterate 0 and return the best iterate of the best on validation
        (:func:`~dadbench.learners.dad_select.select_variant`); a comma-separated list of
        family names: those only; ``None``: the one configuration ``starts`` / ``stride``
        / ``horizon`` / ``truncate`` below (which apply only then).
    patience : int or None
        Stop a variant once this many iterations pass without a better validation
        iterate (``None``: run all ``iterations``).
    starts : {"every", "first"}
        Rollout start points: every ``stride``-th step, or ``x_0`` only (Algorithm 1).
    stride : int
        Spacing of start points when ``starts="every"``.
    horizon : int or None
        Maximum rollout length from each start (``None``: to the trajectory's end).
    truncate : float or None
        Deviation threshold, as a multiple of the iteration's median deviation.
    max_aggregate : int
        Row cap of the aggregate for non-incremental base regressors (uniform over all
        iterations; the original pairs are always kept).
    refresh : float in (0, 1]
        Share of a forest base's trees refit each iteration, replacing the oldest
        (:func:`~dadbench.learners.aggregate.refit`); 1 refits the whole regressor.
    solver : {"auto", "fused", "pairs"}
        How an iteration is computed on a normal-equation base without truncation:
        ``"auto"`` and ``"fused"`` accumulate its Gram terms directly
        (:func:`dad_terms`), ``"pairs"`` builds the pairs and calls ``partial_fit``
        (:func:`dad_pairs`, the plain reference). The results agree to rounding.

    Attributes
    ----------
    model_ : the returned (best-on-validation) model
    single_step_model_ : iterate 0
    best_iteration_ : int
    history_ : list of per-iteration dicts (train / val multi-step error in %,
        single-step loss on the aggregate, aggregate size, rows added, seconds)
    fit_seconds_ : float
    variant_ : str or None, the winning variant (``None`` when ``variants=None``)
    variants_ : dict, per variant: its validation curve, best iterate and error
    """

    name = "dad"
    description = ("Data as Demonstrator, the best on validation of restarts (horizon 3 "
                   "or 5) and the authors' filtered loop, early-stopped, <= 30 iterations")
    _parameter_constraints = {
        **Learner._parameter_constraints,
        "iterations": [NON_NEGATIVE_INT],
        "starts": [STARTS],
        "stride": [POSITIVE_INT],
        "horizon": [POSITIVE_INT, None],
        "truncate": [POSITIVE, None],
        "max_aggregate": [Constraint("positive", lambda v: int(v) >= 1)],
        "refresh": [REFRESH],
        "variants": [VARIANTS_CONSTRAINT, None],
        "patience": [POSITIVE_INT, None],
        "solver": [one_of("auto", "fused", "pairs")],
    }
    def __init__(self, *, base="rff", base_params=None, target="next", tune="one-step-cv",
                 iterations=30, starts="every", stride=1, horizon=3, truncate=None,
                 max_aggregate=200_000, refresh=1.0, variants="auto", patience=5,
                 solver="auto", random_state=0):
        self.base = base
        self.base_params = base_params
        self.target = target
        self.tune = tune
        self.iterations = iterations
        self.starts = starts
        self.stride = stride
        self.horizon = horizon
        self.truncate = truncate
        self.max_aggregate = max_aggregate
        self.refresh = refresh
        self.variants = variants
        self.patience = patience
        self.solver = solver
        self.random_state = random_state

    def _aggregate_loss(self, reg, X, Y) -> float:
        if hasattr(reg, "training_loss"):
            return reg.training_loss()
        P = np.asarray(reg.predict(X)).reshape(Y.shape)
        return float(np.mean(np.sum((P - Y) ** 2, axis=1)))

    def fit(self, train, val=None, *, train_inputs=None, val_inputs=None, progress=None,
            on_iteration=None):
        """Fit on ``train``, select on ``val``.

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
        on_iteration : callable or None
            ``on_iteration(iteration, model)``, called after iterate 0 and after each DaD
            iteration with the current model (for recordings; it may be updated in place
            later, so copy what you keep).

        Returns
        -------
        DaD
            self.
        """
        train, val, U_tr, U_va = self._check_data(train, val, train_inputs, val_inputs,
                                                  need_val=True)
        t0 = time.perf_counter()
        reg, X0, Y0 = self._fit_single_step(train, val, U_tr, U_va)
        check_refresh(self, reg)
        data = (train, val, U_tr, U_va)
        if self.variants is None:
            self.iterate(reg, X0, Y0, data, t0, starts=self.starts, horizon=self.horizon,
                      truncate=self.truncate, patience=self.patience,
                      on_iteration=on_iteration, progress=progress)
            self.finish(t0)
        else:
            select_variant(self, reg, X0, Y0, data, t0, on_iteration=on_iteration,
                           progress=progress)
        return self

    def iterate(self, reg, X0, Y0, data, t0, *, starts, horizon, truncate, patience=None,
             floor=None, on_iteration=None, progress=None, start_scores=None):
        """The restart iterations from the fitted iterate 0 ``reg`` (on pairs X0, Y0).

        Leaves ``history_`` and the selection for :meth:`finish`. Stops early once
        ``patience`` iterations pass without a validation error below the best so far (and
        below ``floor``, another variant's best, when given).

        Parameters
        ----------
        reg : estimator
            The fitted iterate 0.
        X0 : (n, d + n_u) array
            Its training pairs' inputs.
        Y0 : (n, d) array
            Their targets.
        data : tuple
            ``(train, val, U_train, U_val)``, as checked by ``fit``.
        t0 : float
            ``time.perf_counter()`` at the start of the fit.
        starts : {"every", "first"}
            Rollout starts.
        horizon : int or None
            Most steps rolled out from each start.
        truncate : float or None
            Deviation threshold (:func:`dad_pairs`).
        patience : int or None
            Iterations without improvement before stopping (``None``: never early).
        floor : float or None
            Another variant's best validation error.
        on_iteration : callable or None
            As in :meth:`fit`.
        progress : callable or None
            Progress callback.
        start_scores : dict or None
            Iterate 0's train / val errors, when another variant already scored it.
        """
        train, val, U_tr, U_va = data
        rng = seeding.rng(self.random_state, "dad", "aggregate")
        incremental = bool(getattr(reg, "incremental", False)) and hasattr(reg, "partial_fit")
        agg_X, agg_Y = [X0], [Y0]
        pool = Reservoir(max(0, int(self.max_aggregate) - len(X0)), X0.shape[1],
                          Y0.shape[1])
        model = self._wrap(reg)

        def record(it, seconds, info, scores=None):
            rec = {
                "iteration": it,
                **(scores or self._scores(model, train, val, U_tr, U_va)),
                "aggregate_loss": self._aggregate_loss(
                    reg, *((None, None) if incremental else
                           (np.concatenate(agg_X), np.concatenate(agg_Y)))),
                "aggregate_size": int(reg.n_samples_ if incremental else
                                      sum(len(a) for a in agg_X)),
                "fit_seconds": seconds,
            }
            rec.update(info)
            return rec

        self._start(model, record(0, time.perf_counter() - t0, {"added": int(len(X0))},
                                  start_scores))
        if floor is not None and floor < self._selection["val"]:
            self._selection["val"] = floor  # only an iterate beating the family's best counts
        if on_iteration is not None:
            on_iteration(0, model)
        bar = progress.task("DaD iterations", total=int(self.iterations)) if progress else None
        fused = (incremental and self.solver != "pairs" and truncate is None
                 and isinstance(reg, NormalEquationRidge))
        for it in range(1, int(self.iterations) + 1):
            t1 = time.perf_counter()
            if fused:
                G, B, yy, n, info = dad_terms(model, train, inputs=U_tr, starts=starts,
                                              stride=self.stride, horizon=horizon)
                reg.add_terms(G, B, yy, n)
            else:
                Xh, Xn, info = dad_pairs(model, train, inputs=U_tr, starts=starts,
                                         stride=self.stride, horizon=horizon,
                                         truncate=truncate)
                Yh = make_targets(Xh, Xn, self.target)
                if incremental:
                    reg.partial_fit(Xh, Yh)
                else:
                    pool.add(Xh, Yh, rng)
                    agg_X, agg_Y = [X0, pool.X], [Y0, pool.Y]
                    reg = refit(self, reg, np.concatenate(agg_X), np.concatenate(agg_Y),
                                iteration=it)
                    model = self._wrap(reg)
            info["pairs_seen"] = int(len(X0) + pool.seen) if not incremental else None
            rec = record(it, time.perf_counter() - t1, info)
            self.history_.append(rec)
            if on_iteration is not None:
                on_iteration(it, model)
            best_val = self._offer(it, model, rec["val_nrmse_pct"])
            if bar:
                bar.advance(val=f"{rec['val_nrmse_pct']:.2f}%", best=f"{best_val:.2f}%")
            if patience is not None and it - self._selection["it"] >= int(patience):
                break
        if bar:
            bar.close()
