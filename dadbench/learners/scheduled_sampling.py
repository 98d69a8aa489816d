"""Scheduled sampling (Bengio, Vinyals, Jaitly & Shazeer 2015), over any base regressor.

"Scheduled Sampling for Sequence Prediction with Recurrent Neural Networks", NeurIPS.

Training inputs along each training trajectory mix the true state with the model's own
previous prediction. At iteration ``i`` (``1..N``, ``N = iterations``), along every
training trajectory ``k``, the input at step ``t`` is::

    z_0 = x_0;   z_t = x_hat_t with probability p_i, else x_t      (t = 1..T-2)
    x_hat_t = f_{i-1}(z_{t-1}, u_{t-1})                            (the previous model)

and the pair ``([z_t, u_t], x_{t+1})`` is a training pair: the target is always the true
next state. A coin per (trajectory, step) from ``dadbench.seeding.rng(random_state,
"scheduled-sampling", "coins", i)``. The mixed sequences are computed by the one shared
batched rollout (:func:`dadbench.model.rollout.rollout`) over all trajectories at once:
its one-step ``predict`` swaps in the true state where the coin says so
(:func:`mixed_inputs`). ``p = 0`` is teacher forcing (exactly the single-step pairs),
``p = 1`` a free-run rollout from ``x_0`` (the inputs of DaD's Algorithm 1).

The schedule
------------
Bengio et al. decay the teacher-forcing probability ``eps_i = 1 - p_i`` with the
training step by one of three shapes (their section 2.4): linear ``eps_i = max(eps,
k - c i)``, exponential ``eps_i = k^i`` and inverse sigmoid ``eps_i = k / (k + exp(i /
k))``. Here the step is the iteration ``i`` and each shape is rescaled to run from
``eps_0 = 1`` (iterate 0, the single-step model) to ``eps_N = 1 - final_rate``:
``p_i = final_rate * g(i / N)`` with

* ``"linear"``: ``g(r) = r``;
* ``"exponential"``: ``g(r) = (1 - 0.01^r) / 0.99`` (``eps`` falls geometrically, by a
  factor 100 over the run, then is rescaled: most of the rise comes early);
* ``"inverse-sigmoid"``: ``g(r) = (s(10 (r - 1/2)) - s(-5)) / (s(5) - s(-5))``,
  ``s`` the logistic function (slow start, fast middle, slow end).

Training set
------------
As published, scheduled sampling trains on the current mixture: ``aggregate=False``
refits the base on the iteration's mixed pairs only. ``aggregate=True`` (the default,
measured below) keeps every iteration's pairs, as DaD does (an incremental base adds the
new rows to its normal equations; any other base is refit on a capped aggregate, the
single-step pairs always kept: :class:`~dadbench.learners.aggregate.Reservoir`).

Selection and defaults
----------------------
Iterate 0 is the single-step model (tuned by ``tune``; later iterates keep its base
parameters); the returned model is the iterate with the lowest **validation** multi-step
error (:class:`~dadbench.learners.base.IterativeLearner`), exactly as DaD's. The
defaults, ``schedule="exponential"``, ``final_rate=1``, ``iterations=5``,
``aggregate=True``, are the row of ``results/scheduled_sampling.md``
(``benchmarks/scheduled_sampling.py``: pendulum and cartpole, seeds 0 and 1, default K)
with the lowest mean validation change against iterate 0, never the test error (the
numbers: ``docs/measured.md``).

A prediction that leaves the model's bound box holds (the rollout's rule); from that
step on, pairs whose input would be a prediction of that trajectory are dropped (those
whose input is a true state are kept).
"""

from __future__ import annotations

import time

import numpy as np

from dadbench.learners.aggregate import Reservoir, refit
from dadbench.learners.base import (
    NON_NEGATIVE_INT,
    Constraint,
    IterativeLearner,
    Learner,
    one_of,
    register,
)
from dadbench.model.dynamics import make_targets, model_input
from dadbench.model.rollout import held_steps, rollout
from dadbench.seeding import rng as named_rng

SCHEDULES = ("linear", "exponential", "inverse-sigmoid")


def sampling_rate(schedule: str, i: int, n: int, final_rate: float) -> float:
    """``p_i``: the probability that iteration ``i`` of ``n`` feeds the model its own prediction.

    ``p_0 = 0``, ``p_n = final_rate``; see the module docstring.

    Parameters
    ----------
    schedule : {"exponential", "linear", "inverse-sigmoid"}
        The shape.
    i : int
        The iteration.
    n : int
        Iterations in all.
    final_rate : float
        ``p_n``.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        An unknown schedule.
    """
    if n <= 0 or i <= 0:
        return 0.0
    r = min(float(i) / float(n), 1.0)
    if schedule == "linear":
        g = r
    elif schedule == "exponential":
        g = (1.0 - 0.01 ** r) / 0.99
    elif schedule == "inverse-sigmoid":
        def s(z):
            return 1.0 / (1.0 + np.exp(-z))
        g = (s(10.0 * (r - 0.5)) - s(-5.0)) / (s(5.0) - s(-5.0))
    else:
        raise ValueError(f"schedule must be one of {', '.join(SCHEDULES)}, got {schedule!r}")
    return float(final_rate) * float(g)


def mixed_inputs(model, trajs: np.ndarray, use_pred: np.ndarray,
                 inputs: np.ndarray | None = None):
    """The scheduled-sampling inputs ``z_t`` along trajectories ``trajs``.

    One shared batched rollout over all trajectories: its one-step function replaces its
    input by the true state where ``use_pred`` is False.

    Parameters
    ----------
    model : DynamicsModel
        The previous iterate.
    trajs : (K, T, d) array
        Training trajectories.
    use_pred : (K, T-1) bool array
        Where ``z_t`` is the model's prediction ``x_hat_t = model(z_{t-1}, u_{t-1})``
        instead of the true ``x_t`` (column 0 is ignored: ``z_0 = x_0``).
    inputs : (K, T-1, n_u) array or None
        The recorded inputs.

    Returns
    -------
    Z : (K, T-1, d) array
        The inputs ``z_0 .. z_{T-2}``.
    valid : (K, T-1) bool array
        False where ``z_t`` would be a held (diverged) prediction.
    """
    K, T, d = trajs.shape
    steps = T - 2  # predictions x_hat_1 .. x_hat_{T-2} are inputs; x_{T-1} is only a target
    mask = np.asarray(use_pred, dtype=bool).copy()
    mask[:, 0] = False
    n_u = 0 if inputs is None else inputs.shape[-1]
    # the rollout hands its one-step function each active row's "input" of step t-1 -> t:
    # [u_{t-1}, use_pred_{t-1}, x_{t-1}], so the function knows which state to start from
    aug = np.concatenate([np.zeros((K, T - 1, 0)) if inputs is None else inputs[:, :T - 1],
                          mask[..., None].astype(np.float64), trajs[:, :T - 1]], axis=-1)

    def step(cur, a):
        z = np.where(a[:, n_u:n_u + 1] > 0.5, cur, a[:, n_u + 1:])
        return model.predict(z, a[:, :n_u] if n_u else None)

    Z = np.array(trajs[:, :T - 1])
    if steps < 1:
        return Z, np.ones((K, T - 1), dtype=bool)
    ro = rollout(step, trajs[:, 0], steps, inputs=aug[:, :steps], bounds=model.bounds)
    pred = ro.states[:, 1:]  # x_hat_1 .. x_hat_{T-2}
    m = mask[:, 1:]
    Z[:, 1:][m] = pred[m]
    valid = np.ones((K, T - 1), dtype=bool)
    valid[:, 1:] = ~(m & held_steps(ro.diverged_at, steps))
    return Z, valid


def mixed_pairs(model, trajs, use_pred, inputs=None):
    """Training pairs of one iteration, the valid and finite ones only.

    Parameters
    ----------
    model : DynamicsModel
        The previous iterate.
    trajs : (K, T, d) array
        Training trajectories.
    use_pred : (K, T-1) bool array
        As :func:`mixed_inputs`.
    inputs : (K, T-1, n_u) array or None
        The recorded inputs.

    Returns
    -------
    X : (n, d + n_u) array
        Regressor inputs ``[z_t, u_t]``.
    Y : (n, d) array
        True next states ``x_{t+1}``.
    """
    Z, valid = mixed_inputs(model, trajs, use_pred, inputs)
    d = trajs.shape[-1]
    X = Z[valid]
    if inputs is not None:
        X = model_input(X, inputs[valid])
    Y = trajs[:, 1:][valid]
    ok = np.all(np.isfinite(X), axis=1)
    return X[ok], Y[ok].reshape(-1, d)


@register
class ScheduledSampling(IterativeLearner):
    """Scheduled sampling over any base regressor (Bengio et al. 2015).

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
        Iterations N (default 5); iteration ``i`` samples the model's predictions with probability
        ``p_i`` (:func:`sampling_rate`).
    schedule : {"exponential", "linear", "inverse-sigmoid"}
        Bengio et al.'s decay shapes of the teacher-forcing probability ``1 - p_i``.
    final_rate : float in [0, 1]
        ``p_N``, the probability of the model's own prediction at the last iteration.
    aggregate : bool
        True (default): refit on all iterations' pairs (as DaD); False: on the
        iteration's mixed pairs only (as published).
    max_aggregate : int
        Row cap of the aggregate for a non-incremental base.

    Attributes
    ----------
    model_, single_step_model_, best_iteration_, fit_seconds_
        As for :class:`~dadbench.learners.base.IterativeLearner`.
    history_ : per-iteration dicts: train / val multi-step error in %, ``sampling_rate``
        (``p_i``), ``added`` (pairs of the iteration), ``aggregate_size``, seconds
    """

    name = "scheduled-sampling"
    description = ("scheduled sampling (Bengio et al. 2015): inputs mix the model's own "
                   "predictions in on a rising schedule; best iterate on validation")
    _parameter_constraints = {
        **Learner._parameter_constraints,
        "iterations": [NON_NEGATIVE_INT],
        "schedule": [one_of(*SCHEDULES)],
        "final_rate": [Constraint("a probability in [0, 1]",
                                  lambda v: 0.0 <= float(v) <= 1.0)],
        "aggregate": [bool],
        "max_aggregate": [Constraint("positive", lambda v: int(v) >= 1)],
    }

    def __init__(self, *, base="rff", base_params=None, target="next", tune="one-step-cv",
                 iterations=5, schedule="exponential", final_rate=1.0, aggregate=True,
                 max_aggregate=200_000, random_state=0):
        self.base = base
        self.base_params = base_params
        self.target = target
        self.tune = tune
        self.iterations = iterations
        self.schedule = schedule
        self.final_rate = final_rate
        self.aggregate = aggregate
        self.max_aggregate = max_aggregate
        self.random_state = random_state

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
            ``on_iteration(iteration, model)``, called after every iterate.

        Returns
        -------
        ScheduledSampling
            self.
        """
        train, val, U_tr, U_va = self._check_data(train, val, train_inputs, val_inputs,
                                                  need_val=True)
        t0 = time.perf_counter()
        reg, X0, Y0 = self._fit_single_step(train, val, U_tr, U_va)
        model = self._wrap(reg)
        self._start(model, {"iteration": 0, "sampling_rate": 0.0, "added": int(len(X0)),
                            "aggregate_size": int(len(X0)),
                            **self._scores(model, train, val, U_tr, U_va),
                            "fit_seconds": time.perf_counter() - t0})
        if on_iteration is not None:
            on_iteration(0, model)
        incremental = bool(getattr(reg, "incremental", False)) and hasattr(reg, "partial_fit")
        pool = Reservoir(max(0, int(self.max_aggregate) - len(X0)), X0.shape[1], Y0.shape[1])
        seed = int(self.random_state or 0)
        n = int(self.iterations)
        K, T, _ = train.shape
        bar = progress.task("scheduled sampling", total=n) if progress else None
        for it in range(1, n + 1):
            t1 = time.perf_counter()
            p = sampling_rate(self.schedule, it, n, float(self.final_rate))
            coins = named_rng(seed, "scheduled-sampling", "coins", it).random((K, T - 1))
            X, Xn = mixed_pairs(model, train, coins < p, U_tr)
            Y = make_targets(X, Xn, self.target)
            if not self.aggregate:
                reg = self._new_regressor(self.base_params_).fit(X, Y)
                size = len(X)
            elif incremental:
                reg.partial_fit(X, Y)
                size = int(reg.n_samples_)
            else:
                pool.add(X, Y, named_rng(seed, "scheduled-sampling", "reservoir", it))
                reg = refit(self, reg, np.concatenate([X0, pool.X]),
                            np.concatenate([Y0, pool.Y]), iteration=it)
                size = len(X0) + len(pool.X)
            model = self._wrap(reg)
            rec = {"iteration": it, "sampling_rate": p, "added": int(len(X)),
                   "aggregate_size": int(size),
                   **self._scores(model, train, val, U_tr, U_va),
                   "fit_seconds": time.perf_counter() - t1}
            self.history_.append(rec)
            if on_iteration is not None:
                on_iteration(it, model)
            best = self._offer(it, model, rec["val_nrmse_pct"])
            if bar:
                bar.advance(val=f"{rec['val_nrmse_pct']:.2f}%", best=f"{best:.2f}%")
        if bar:
            bar.close()
        self.finish(t0)
        return self
