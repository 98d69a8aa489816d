"""DaD, Data as Demonstrator (Venkatraman, Hebert & Bagnell 2015, Algorithm 1).

Each iteration rolls the current model out on the training trajectories, pairs every
predicted state ``x_hat_t`` with the *true* next state ``x_{t+1}`` (the data
"demonstrates" the correction), aggregates the pairs with everything seen so far, and
refits. The returned model is the iterate with the lowest multi-step error on the
**validation** trajectories; iterate 0, the single-step model, is a candidate, so DaD is
never worse than single-step on validation.

Options beyond the plain algorithm (the paper's own remarks, measured in the README):

* ``starts="every"``: start rollouts at every ``stride``-th step of each training
  trajectory, not only at ``x_0`` ("better utilization of the dataset can be achieved by
  starting at other points");
* ``horizon``: roll out at most this many steps from each start (``None``: to the end);
* ``truncate``: drop a rollout's pairs from the first step whose deviation from the truth
  exceeds ``truncate`` times the iteration's median deviation (the paper's "thresholding
  or filtering step" for large late-horizon corrections).

Non-finite or diverged predictions are never aggregated.

Aggregation and its memory cap
------------------------------
Base regressors with ``partial_fit`` and ``incremental = True`` (RFF and linear ridge)
add only the new rows to their normal equations: memory stays O(features^2) whatever the
aggregate size, and no cap applies. For these, one iteration is :func:`dad_terms`: the
rollout runs on the regressor's own feature map, and each predicted state's feature block
serves both the next prediction and the Gram update, so no pair is ever materialized and
no state is featurized twice (tested equal to :func:`dad_pairs` + ``partial_fit``, which
runs when ``truncate`` is set). Every other regressor (trees, forests, k-NN, any
sklearn regressor) is refit from scratch on the aggregate each iteration, and the
aggregate is capped at ``max_aggregate`` rows (default 200 000, the authors' own
subsampling level): the original single-step pairs are always kept, and of the DaD pairs
a uniform random subset of ``max_aggregate - n_original`` is kept *over all iterations so
far* (bottom-k sampling, :class:`_Reservoir`), so no iteration's corrections are thinned
more than another's. Rows are (d_in + d_out) float64, so the cap bounds the aggregate at
``max_aggregate * (d_in + d_out) * 8`` bytes (16 MB for cartpole); the refit time of the
base regressor is usually what the cap really limits. ``history_`` records
``aggregate_size`` (rows used) and ``pairs_seen``.

Defaults, chosen by measurement
-------------------------------
``results/dad_variants.md`` (``benchmarks/dad_variants.py``: 5 seeds, pendulum-v0,
cartpole-v0 and helicopter-v0, 200 trajectories per task, RFF base tuned by one-step CV,
up to 15 iterations; test error %, mean over seeds, change against single-step on the
same data):

==========================  ==============  ==============  ==============
variant                      pendulum        cartpole        helicopter
==========================  ==============  ==============  ==============
single-step (one-step-cv)    6.36            21.94           51.67
single-step (multi-step-val) 5.19  (-17 %)   22.05  (+0 %)   41.21  (-20 %)
naive Alg. 1 (x_0, H=T)      6.36  (-0 %)    21.94  (+0 %)   38.89  (-25 %)
naive Alg. 1, trunc 3        6.36  (+0 %)    19.03  (-12 %)  36.90  (-28 %)
every step, H=3  (default)   3.19  (-48 %)   16.86  (-22 %)  32.09  (-38 %)
every step, H=3, trunc 3     3.96  (-38 %)   16.28  (-24 %)  32.10  (-38 %)
every step, H=5              4.01  (-40 %)   17.90  (-17 %)  36.74  (-29 %)
every step, H=10             6.36  (+0 %)    22.08  (+1 %)   40.23  (-22 %)
every 2nd step, H=5          3.63  (-44 %)   16.00  (-26 %)  31.88  (-38 %)
every step, H=5, trunc 3     3.88  (-42 %)   16.30  (-24 %)  36.77  (-29 %)
every step, H=5, residual    4.33  (-37 %)   17.21  (-20 %)  38.18  (-26 %)
every step, H=5, tune ms     5.46  (-21 %)   21.12  (-2 %)   41.21  (-20 %)
==========================  ==============  ==============  ==============

* ``starts="every"``: the naive Algorithm 1 (rollouts from ``x_0`` over the whole
  trajectory) never produced an iterate better than iterate 0 on validation, in any of
  the 10 pendulum and cartpole runs (its validation-selected model *is* the single-step model); restarting from
  every step cut the error by 20-50 %. On the LQR-controlled helicopter the naive
  version does help (-25 %), but restarts with H=3 help more (-38 %).
* ``horizon=3``: error grows with the horizon on all three tasks (H=3 < H=5 < H=10; at H=10
  no iterate beat iterate 0 on pendulum, and cartpole lost its gain), matching the
  failure of the naive whole-trajectory rollout. Stride 2 with H=5 is as good on
  cartpole and the helicopter and slightly worse on pendulum; the differences between the short-horizon
  restart variants are within the seed-to-seed spread (std 1.5-4 points).
* ``iterations=10``: with H=3 the validation-selected iteration was at most 8 in all 15
  runs (mean 1-4), and DaD's iterations do not depend on N, so N=10 returns exactly the
  model that 15 iterations returned. Longer horizons kept improving to iteration 15.
* ``truncate=None``: at H=3, truncating at 3x the median deviation cost 0.8 points on
  pendulum and gained 0.6 on cartpole; at H=5 it helped a little on both. It rescues the
  naive rollout on cartpole (-12 %) but not on pendulum. It stays an option.
* ``target="next"``: residual targets were worse than next-state targets for DaD on all
  three tasks (and the calibrated tasks' single-step baseline is the next-state model).
* The multi-step-tuned start ("tune ms") is a stronger single-step model on pendulum,
  but DaD gains less from it, and on cartpole it selects a sigma that DaD cannot improve:
  one-step-CV tuning stays the default for DaD, and ``single-step-ms`` is the strong
  baseline to compare with.

Cost: each iteration adds ``K_train * (T - 2) * min(H, T - 2)`` rows, and the Gram update
is rows x p^2 (p = 1001 for m = 500): 67k rows per iteration on a 1000-trajectory task
with H=3. Measured with these defaults on the full 1000-trajectory tasks (seed 0, 2 BLAS
threads, shared machine): cartpole-v0 fit 44 s (of which 32 s is the one-step-CV grid
search, about 1 s per DaD iteration), test 13.3 % against single-step 18.7 %;
pendulum-v0 fit 16 s, test 3.4 % against 7.1 %.
"""

from __future__ import annotations

import copy
import time

import numpy as np

from dadbench.errors import DadbenchError
from dadbench.learners.base import Learner
from dadbench.model.metrics import normalized_error_pct
from dadbench.model.regressors import NormalEquationRidge
from dadbench.model.rollout import make_targets


def dad_pairs(model, train: np.ndarray, *, inputs: np.ndarray | None = None,
              starts: str = "every", stride: int = 1, horizon: int | None = None,
              truncate: float | None = None):
    """The corrections one DaD iteration aggregates.

    Rolls ``model`` out from the chosen start points of ``train`` (K, T, d), replaying
    the recorded ``inputs`` (K, T-1, n_u) of a controlled task, and pairs each prediction
    ``x_hat_{s+j}`` (j >= 1), with its recorded input ``u_{s+j}``, with the true
    ``x_{s+j+1}`` (the controlled DaD of Venkatraman et al. 2016).

    Returns
    -------
    X_hat : (n, d + n_u) predicted states and their inputs ``[x_hat, u]`` (regressor input)
    X_next : (n, d) true next states
    info : dict with counts (starts, kept, dropped by divergence / truncation)
    """
    K, T, d = train.shape
    s_idx, H = _plan(T, starts, stride, horizon)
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
    # a diverged row holds its last state from diverged_at on: exclude those steps
    valid &= ~((div[:, :, None] >= 0) & (j[None, None, :] >= div[:, :, None]))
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


def _plan(T: int, starts: str, stride: int, horizon: int | None) -> tuple[np.ndarray, int]:
    """Start steps and rollout horizon of one DaD iteration on trajectories of length T."""
    if starts == "first":
        s_idx = np.array([0])
    elif starts == "every":
        s_idx = np.arange(0, T - 2, max(1, int(stride)))
    else:
        raise DadbenchError(f"starts must be 'first' or 'every', got {starts!r}")
    return s_idx, (T - 2 if horizon is None else min(int(horizon), T - 2))


def dad_terms(model, train: np.ndarray, *, inputs: np.ndarray | None = None,
              starts: str = "every", stride: int = 1, horizon: int | None = None):
    """The normal-equation terms of the pairs :func:`dad_pairs` returns, without building
    the pairs: the fast path of one DaD iteration on a normal-equation base regressor
    (:class:`~dadbench.model.regressors.NormalEquationRidge`, target ``next`` or ``delta``).

    The rollout is done here, step by step over blocks of start rows, on the regressor's
    own feature map: the features of each predicted state ``[x_hat_{s+j}, u_{s+j}]`` are
    built once, and serve both as that pair's rows of the Gram update (one syrk per block)
    and as the input of the next prediction. :func:`dad_pairs` followed by
    ``accumulate`` builds them twice (once in the rollout's ``predict``, once for the
    Gram). A row leaves the block when it diverges (the rollout's own rule) or has no
    true next state left. No truncation (use :func:`dad_pairs` for that).

    Returns
    -------
    G, B, yy, n : Phi^T Phi, Phi^T Y, sum ||Y||^2 and the number of pairs
    info : dict, as :func:`dad_pairs`
    """
    from dadbench.model.regressors import GRAM_CHUNK
    from dadbench.model.rollout import in_bounds, model_input

    reg = model.regressor
    K, T, d = train.shape
    s_idx, H = _plan(T, starts, stride, horizon)
    S = len(s_idx)
    p = reg.n_outputs_features_
    q = p + d
    if model.target not in ("next", "delta"):
        raise ValueError(f"target must be 'next' or 'delta', got {model.target!r}")
    delta = model.target == "delta"
    gain = reg.gain
    C = reg.raw_coef()
    flat_k, flat_s = np.divmod(np.arange(K * S), S)
    flat_s = s_idx[flat_s]
    A = np.zeros((q, q), order="F")
    buf = np.empty((min(GRAM_CHUNK, K * S), q))
    yy, n, n_div = 0.0, 0, 0
    for c0 in range(0, K * S, GRAM_CHUNK):
        k, s = flat_k[c0 : c0 + GRAM_CHUNK], flat_s[c0 : c0 + GRAM_CHUNK]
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


class DaD(Learner):
    """Data as Demonstrator over any base regressor.

    Parameters
    ----------
    base, base_params, target, tune, random_state
        As for :class:`~dadbench.learners.single_step.SingleStep` (iterate 0 is exactly
        that model).
    iterations : int
        Number of DaD iterations N (default 10; see "Defaults, chosen by measurement").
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

    Fitted attributes
    -----------------
    model_ : the returned (best-on-validation) model
    single_step_model_ : iterate 0
    best_iteration_ : int
    history_ : list of per-iteration dicts (train / val multi-step error in %,
        single-step loss on the aggregate, aggregate size, rows added, seconds)
    """

    name = "dad"
    #: use :func:`dad_terms` where it applies (tests switch it off to compare)
    _fused = True
    description = ("Data as Demonstrator (Algorithm 1), restarts from every step, "
                   "horizon 3 (measured defaults)")

    def __init__(self, *, base="rff", base_params=None, target="next", tune="one-step-cv",
                 iterations=10, starts="every", stride=1, horizon=3, truncate=None,
                 max_aggregate=200_000, random_state=0):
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
        self.random_state = random_state

    def _check_params(self):
        if int(self.iterations) < 0:
            raise DadbenchError(f"iterations must be >= 0, got {self.iterations}")
        if self.horizon is not None and int(self.horizon) < 1:
            raise DadbenchError(f"horizon must be a positive integer, got {self.horizon}")
        if int(self.stride) < 1:
            raise DadbenchError(f"stride must be a positive integer, got {self.stride}")
        if self.truncate is not None and not float(self.truncate) > 0:
            raise DadbenchError(f"truncate must be positive, got {self.truncate}")
        if int(self.max_aggregate) < 1:
            raise DadbenchError(f"max_aggregate must be positive, got {self.max_aggregate}")

    def _aggregate_loss(self, reg, X, Y) -> float:
        if hasattr(reg, "training_loss"):
            return reg.training_loss()
        P = np.asarray(reg.predict(X)).reshape(Y.shape)
        return float(np.mean(np.sum((P - Y) ** 2, axis=1)))

    def fit(self, train, val=None, *, train_inputs=None, val_inputs=None, progress=None,
            on_iteration=None):
        """Fit on ``train`` (K, T, d), select on ``val``; returns ``self``.

        ``train_inputs`` / ``val_inputs`` (K, T-1, n_u) are a controlled task's recorded
        inputs (``None`` for an autonomous task). ``on_iteration(iteration, model)``, if
        given, is called after iterate 0 and after each DaD iteration with the current
        model (for recordings; it may be updated in place later, so copy what you keep).
        """
        self._check_params()
        train, val, U_tr, U_va = self._check_data(train, val, train_inputs, val_inputs,
                                                  need_val=True)
        rng = np.random.default_rng(self.random_state + 104729)
        t0 = time.perf_counter()
        reg, X0, Y0 = self._fit_single_step(train, val, U_tr, U_va)
        incremental = bool(getattr(reg, "incremental", False)) and hasattr(reg, "partial_fit")
        agg_X, agg_Y = [X0], [Y0]
        pool = _Reservoir(max(0, int(self.max_aggregate) - len(X0)), X0.shape[1],
                          Y0.shape[1])
        model = self._wrap(reg)

        def record(it, seconds, info):
            rec = {
                "iteration": it,
                "train_nrmse_pct": normalized_error_pct(model.simulate(train, U_tr).states,
                                                        train),
                "val_nrmse_pct": normalized_error_pct(model.simulate(val, U_va).states, val),
                "aggregate_loss": self._aggregate_loss(
                    reg, *((None, None) if incremental else
                           (np.concatenate(agg_X), np.concatenate(agg_Y)))),
                "aggregate_size": int(reg.n_samples_ if incremental else
                                      sum(len(a) for a in agg_X)),
                "fit_seconds": seconds,
            }
            rec.update(info)
            return rec

        self.history_ = [record(0, time.perf_counter() - t0, {"added": int(len(X0))})]
        if on_iteration is not None:
            on_iteration(0, model)
        self.single_step_model_ = copy.deepcopy(model)
        best, best_val, best_it = self.single_step_model_, self.history_[0]["val_nrmse_pct"], 0
        bar = progress.task("DaD iterations", total=int(self.iterations)) if progress else None
        # the fused fast path (dad_terms) builds each rollout state's features once; it is
        # tested equal to dad_pairs + partial_fit, which every other case uses
        fused = (incremental and self._fused and self.truncate is None
                 and isinstance(reg, NormalEquationRidge))

        def iteration_done(it, t1, info):
            nonlocal best, best_val, best_it
            info["pairs_seen"] = int(len(X0) + pool.seen) if not incremental else None
            rec = record(it, time.perf_counter() - t1, info)
            self.history_.append(rec)
            if on_iteration is not None:
                on_iteration(it, model)
            if rec["val_nrmse_pct"] < best_val:
                best, best_val, best_it = copy.deepcopy(model), rec["val_nrmse_pct"], it
            if bar:
                bar.advance(val=f"{rec['val_nrmse_pct']:.2f}%", best=f"{best_val:.2f}%")

        for it in range(1, int(self.iterations) + 1):
            t1 = time.perf_counter()
            if fused:
                G, B, yy, n, info = dad_terms(model, train, inputs=U_tr, starts=self.starts,
                                              stride=self.stride, horizon=self.horizon)
                reg.add_terms(G, B, yy, n)
            else:
                Xh, Xn, info = dad_pairs(model, train, inputs=U_tr, starts=self.starts,
                                         stride=self.stride, horizon=self.horizon,
                                         truncate=self.truncate)
                Yh = make_targets(Xh, Xn, self.target)
                if incremental:
                    reg.partial_fit(Xh, Yh)
                else:
                    pool.add(Xh, Yh, rng)
                    agg_X, agg_Y = [X0, pool.X], [Y0, pool.Y]
                    reg = self._new_regressor(self.base_params_)
                    reg.fit(np.concatenate(agg_X), np.concatenate(agg_Y))
                    model = self._wrap(reg)
            iteration_done(it, t1, info)
        if bar:
            bar.close()
        self.model_ = best
        self.best_iteration_ = best_it
        self.fit_seconds_ = time.perf_counter() - t0
        return self


class _Reservoir:
    """A uniform random subset, without replacement, of at most ``room`` rows out of all
    rows ever added (bottom-k sampling: each row gets a U(0, 1) key on arrival and the
    ``room`` smallest keys are kept). Unlike re-subsampling the previous subset, this keeps
    every iteration's pairs in proportion to their number."""

    def __init__(self, room: int, d_in: int, d_out: int):
        self.room = int(room)
        self.X = np.empty((0, d_in))
        self.Y = np.empty((0, d_out))
        self.keys = np.empty(0)
        self.seen = 0

    def add(self, X, Y, rng: np.random.Generator) -> None:
        self.seen += len(X)
        keys = np.concatenate([self.keys, rng.random(len(X))])
        AX = np.concatenate([self.X, X])
        AY = np.concatenate([self.Y, Y])
        if len(keys) > self.room:
            keep = np.sort(np.argpartition(keys, self.room)[: self.room]) if self.room else \
                np.empty(0, dtype=np.int64)
            AX, AY, keys = AX[keep], AY[keep], keys[keep]
        self.X, self.Y, self.keys = AX, AY, keys
