"""``dad-paper``: DaD as the authors released it, ported faithfully but for one bug.

The release is github.com/arunvenk/DaD, ``DaDControl``, the ISER 2016 release of the
AAAI 2015 algorithm.

The released loop, iteration ``i = 1..N``:

1. roll the current model out from each training trajectory's ``x_0`` over its whole
   length, replaying the recorded inputs (``x_hat_0 = x_0``);
2. pair every prediction ``[x_hat_t, u_t]``, ``t = 0..T-2``, with the true ``x_{t+1}``
   (the ``t = 0`` pair is the original ``(x_0, x_1)`` again: the release adds it every
   iteration, and so does this port);
3. keep a pair only if its error ``||x_hat_t - x_t||`` is below **both** ``1.0 x`` the
   mean state norm of the training trajectories (``mean_k sqrt(mean_t ||x_t||^2)``,
   ``traj_pwr_filter``) and ``1.5 x`` this iteration's mean training rollout error
   (``mean_k sqrt(mean_t ||x_hat_t - x_t||^2)``, ``rollout_err_filter``);
4. aggregate the kept pairs with everything so far and refit on the aggregate;

and return the iterate with the lowest error on held-out trajectories (here the
validation split, with the benchmark's own metric: :class:`IterativeLearner`).

The off-by-one of the release (not reproduced)
----------------------------------------------
The release measures the rollout error as ``rms(Xpred[:-1] - Xs[1:])``: the prediction at
``t`` against the truth at ``t + 1``, in the filter (both the pair errors and the mean
rollout error) and in the model selection. This port compares the prediction at ``t``
with the truth at ``t`` (its effect on the paper tasks: ``docs/measured.md``). The class
attribute
``_released_offset = 1`` (not a parameter, so run configurations never carry it) brings
the bug back for that measurement only.

Other differences from the release, all documented choices
----------------------------------------------------------
* The release subsamples the aggregate to ``max_train_size = 200_000`` rows for every
  refit (and its memory to 900k). Here ``max_train_size=None`` (the default) keeps
  every row; an integer restores the cap (a uniform subsample, redrawn every iteration,
  refit from scratch).
* On a normal-equation base (RFF and linear ridge), "refit on the aggregate" is done by
  adding the new rows to the normal equations (``partial_fit``): the same fit as solving
  the aggregate's normal equations from scratch with iterate 0's feature map and
  standardization (tested in ``tests/test_dad_paper.py``). Other bases are refit from
  scratch on the aggregate.
* The release scores iterates ``0..N-1`` and never the last fit; every iterate
  ``0..N`` is scored here. It selects on the mean per-trajectory RMS error in absolute
  units; this port on the benchmark's normalized error (the leaderboard's metric), so
  that ``dad-paper`` and ``dad`` choose by the same rule.
* Pairs whose prediction has left the model's bound box (a diverged rollout,
  :func:`~dadbench.model.rollout.held_steps`) are never aggregated; the release
  would keep them if they passed the thresholds, which they almost never do.

``dad-paper`` replaces the former ``dad-first`` variant: with both filters off
(``traj_pwr_filter=None, rollout_err_filter=None``) and ``iterations=10`` it is the same
loop, up to the repeated ``(x_0, x_1)`` pair.
"""

from __future__ import annotations

import time
from typing import ClassVar

import numpy as np

import dadbench.seeding as seeding
from dadbench.learners.aggregate import check_refresh, refit
from dadbench.learners.base import (
    NON_NEGATIVE_INT,
    POSITIVE,
    POSITIVE_INT,
    REFRESH,
    IterativeLearner,
    Learner,
    register,
)
from dadbench.model.dynamics import make_targets, model_input
from dadbench.model.metrics import normalized_error_pct
from dadbench.model.rollout import held_steps


def traj_power(trajs: np.ndarray) -> float:
    """The release's ``mean_traj_pwr``: ``mean_k sqrt(mean_t ||x_t||^2)``.

    Parameters
    ----------
    trajs : (K, T, d) array
        Trajectories.

    Returns
    -------
    float
    """
    return float(np.mean(np.sqrt(np.mean(np.sum(trajs**2, axis=-1), axis=1))))


def rollout_error(pred: np.ndarray, truth: np.ndarray, offset: int = 0) -> float:
    """Mean over trajectories of the RMS rollout error.

    Parameters
    ----------
    pred : (K, T, d) array
        Rollouts.
    truth : (K, T, d) array
        True trajectories.
    offset : int
        0: prediction at ``t`` against truth at ``t``, ``t = 1..T-1``; 1: the release's
        ``rms(Xpred[:-1] - Xs[1:])``.

    Returns
    -------
    float
    """
    T = pred.shape[1]
    a = pred[:, 1:] if offset == 0 else pred[:, : T - 1]
    err = np.sum((a - truth[:, 1:]) ** 2, axis=-1)
    return float(np.mean(np.sqrt(np.mean(err, axis=1))))


def paper_pairs(pred: np.ndarray, diverged_at: np.ndarray, train: np.ndarray, *,
                power: float, pwr_filter: float | None, err_filter: float | None,
                offset: int = 0):
    """Which pairs ``(x_hat_t, x_{t+1})``, ``t = 0..T-2``, one iteration keeps.

    Parameters
    ----------
    pred : (K, T, d) array
        Full-horizon rollouts from ``x_0``.
    diverged_at : (K,) int array
        Their divergence steps (-1: none).
    train : (K, T, d) array
        The true trajectories.
    power : float
        The trajectories' mean state norm (:func:`traj_power`).
    pwr_filter : float or None
        Threshold scale of the state norm (``None``: that filter off).
    err_filter : float or None
        Threshold scale of the mean rollout error (``None``: that filter off).
    offset : int
        As :func:`rollout_error`.

    Returns
    -------
    keep : (K, T-1) bool array
    info : dict
        ``rollout_error``, ``kept``, ``candidates``.
    """
    K, T, d = train.shape
    hat = pred[:, : T - 1]
    err = np.linalg.norm(hat - train[:, offset : T - 1 + offset], axis=-1)  # (K, T-1)
    mean_err = rollout_error(pred, train, offset)
    keep = np.ones((K, T - 1), dtype=bool)
    keep[:, 1:] = ~held_steps(diverged_at, T - 2)
    keep &= np.all(np.isfinite(hat), axis=-1)
    if pwr_filter is not None:
        keep &= err < float(pwr_filter) * power
    if err_filter is not None:
        keep &= err < float(err_filter) * mean_err
    return keep, {"rollout_error": mean_err, "kept": int(keep.sum()),
                  "candidates": int(keep.size)}


@register
class DaDPaper(IterativeLearner):
    """The authors' released DaD loop (module docstring), off-by-one fixed.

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
        DaD iterations (the release's ``dagger_iters = 20``).
    traj_pwr_filter : float or None
        Keep a pair only if its error is below this times the mean state norm (1.0).
    rollout_err_filter : float or None
        ... and below this times the iteration's mean rollout error (1.5).
    max_train_size : int or None
        Refit on a uniform subsample of at most this many aggregate rows (the release:
        200_000); ``None``: every row.
    refresh : float in (0, 1]
        As for :class:`~dadbench.learners.dad.DaD` (a forest base's share of trees refit
        each iteration; 1, the release's behaviour, refits everything).

    Attributes
    ----------
    As :class:`~dadbench.learners.dad.DaD`; ``history_`` entries add ``kept`` /
    ``candidates`` (pairs that passed the filter) and ``rollout_error`` (absolute units);
    ``aggregate_size`` is the rows the refit used, ``pairs_seen`` all rows aggregated.
    """

    name = "dad-paper"
    description = ("DaD as the authors released it: x_0 rollouts, two-threshold filter, "
                   "20 iterations (off-by-one fixed)")
    _parameter_constraints = {
        **Learner._parameter_constraints,
        "iterations": [NON_NEGATIVE_INT],
        "traj_pwr_filter": [POSITIVE, None],
        "rollout_err_filter": [POSITIVE, None],
        "max_train_size": [POSITIVE_INT, None],
        "refresh": [REFRESH],
    }
    #: 1 brings back the release's off-by-one (filter and selection) for measurement.
    _released_offset: ClassVar[int] = 0

    def __init__(self, *, base="rff", base_params=None, target="next", tune="one-step-cv",
                 iterations=20, traj_pwr_filter=1.0, rollout_err_filter=1.5,
                 max_train_size=None, refresh=1.0, random_state=0):
        self.base = base
        self.base_params = base_params
        self.target = target
        self.tune = tune
        self.iterations = iterations
        self.traj_pwr_filter = traj_pwr_filter
        self.rollout_err_filter = rollout_err_filter
        self.max_train_size = max_train_size
        self.refresh = refresh
        self.random_state = random_state

    def fit(self, train, val=None, *, train_inputs=None, val_inputs=None, progress=None,
            on_iteration=None):
        """Fit on ``train``, select on ``val`` (as :meth:`DaD.fit <dadbench.learners.dad.DaD.fit>`).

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
            ``on_iteration(iteration, model)``, called after every iterate.

        Returns
        -------
        DaDPaper
            self.
        """
        train, val, U_tr, U_va = self._check_data(train, val, train_inputs, val_inputs,
                                                  need_val=True)
        t0 = time.perf_counter()
        reg, X0, Y0 = self._fit_single_step(train, val, U_tr, U_va)
        check_refresh(self, reg)
        self.iterate(reg, X0, Y0, (train, val, U_tr, U_va), t0, on_iteration=on_iteration,
                  progress=progress)
        self.finish(t0)
        return self

    def iterate(self, reg, X0, Y0, data, t0, *, on_iteration=None, progress=None,
             patience=None, floor=None):
        """The DaD iterations from the fitted iterate 0 ``reg`` (on pairs X0, Y0).

        Leaves ``history_`` and the selection (:meth:`_offer`) for :meth:`finish`. Stops
        early once ``patience`` iterations pass without a validation error below the best so
        far (and below ``floor``, another variant's best, when given).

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
        on_iteration : callable or None
            As in :meth:`fit`.
        progress : callable or None
            Progress callback.
        patience : int or None
            Iterations without improvement before stopping (``None``: never early).
        floor : float or None
            Another variant's best validation error.
        """
        train, val, U_tr, U_va = data
        off = int(self._released_offset)
        rng = seeding.rng(self.random_state, "dad-paper", "aggregate")
        cap = None if self.max_train_size is None else int(self.max_train_size)
        incremental = (cap is None and bool(getattr(reg, "incremental", False))
                       and hasattr(reg, "partial_fit"))
        agg_X, agg_Y = [X0], [Y0]
        power = traj_power(train)
        model = self._wrap(reg)

        def score(model):
            ro = model.simulate(train, U_tr)
            va = model.simulate(val, U_va).states
            sel = (normalized_error_pct(va, val) if off == 0 else
                   rollout_error(va, val, off))
            return ro, {"train_nrmse_pct": normalized_error_pct(ro.states, train),
                        "val_nrmse_pct": normalized_error_pct(va, val)}, sel

        def loss(reg):
            if incremental and hasattr(reg, "training_loss"):
                return reg.training_loss()
            X, Y = np.concatenate(agg_X), np.concatenate(agg_Y)
            P = np.asarray(reg.predict(X)).reshape(Y.shape)
            return float(np.mean(np.sum((P - Y) ** 2, axis=1)))

        ro, scores, _ = score(model)
        self._start(model, {"iteration": 0, **scores, "aggregate_loss": loss(reg),
                            "aggregate_size": len(X0), "added": len(X0),
                            "fit_seconds": time.perf_counter() - t0})
        if off:  # the release selects on its own (shifted) error, iterate 0 included
            self._selection["val"] = rollout_error(model.simulate(val, U_va).states, val,
                                                   off)
        if floor is not None and floor < self._selection["val"]:
            self._selection["val"] = floor  # only an iterate beating the family's best counts
        if on_iteration is not None:
            on_iteration(0, model)
        bar = progress.task("DaD iterations", total=int(self.iterations)) if progress else None
        for it in range(1, int(self.iterations) + 1):
            t1 = time.perf_counter()
            keep, info = paper_pairs(ro.states, ro.diverged_at, train, power=power,
                                     pwr_filter=self.traj_pwr_filter,
                                     err_filter=self.rollout_err_filter, offset=off)
            Xh = model_input(ro.states[:, :-1][keep], None if U_tr is None else U_tr[keep])
            Yh = make_targets(Xh, train[:, 1:][keep], self.target)
            agg_X.append(Xh)
            agg_Y.append(Yh)
            if incremental:
                reg.partial_fit(Xh, Yh)
                agg_X, agg_Y = [X0], [Y0]  # the normal equations hold the aggregate
                n_agg = seen = int(reg.n_samples_)
            else:
                X, Y = np.concatenate(agg_X), np.concatenate(agg_Y)
                seen = len(X)
                if cap is not None and len(X) > cap:
                    idx = rng.choice(len(X), cap, replace=False)
                    X, Y = X[idx], Y[idx]
                reg = refit(self, reg, X, Y, iteration=it)
                model = self._wrap(reg)
                n_agg = len(X)
            ro, scores, sel = score(model)
            rec = {"iteration": it, **scores,
                   "aggregate_loss": loss(reg),
                   "aggregate_size": n_agg, "pairs_seen": seen, "added": int(len(Xh)),
                   "fit_seconds": time.perf_counter() - t1, **info}
            self.history_.append(rec)
            if on_iteration is not None:
                on_iteration(it, model)
            best = self._offer(it, model, sel)
            if bar:
                bar.advance(val=f"{scores['val_nrmse_pct']:.2f}%", best=f"{best:.4g}")
            if patience is not None and it - self._selection["it"] >= int(patience):
                break
        if bar:
            bar.close()
