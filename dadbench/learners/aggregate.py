"""The capped aggregate of DaD pairs for base regressors that refit from scratch.

Also the refit itself (:func:`refit`, with the rolling forest of ``refresh < 1``).
"""

from __future__ import annotations

import copy
import math

import numpy as np

from dadbench.errors import DadbenchError


class Reservoir:
    """A uniform random subset, without replacement, of at most ``room`` rows of all added.

    Bottom-k sampling: each row gets a U(0, 1) key on arrival and the ``room`` smallest
    keys are kept. Unlike re-subsampling the previous subset, this keeps every iteration's
    pairs in proportion to their number.

    Parameters
    ----------
    room : int
        Most rows kept.
    d_in : int
        Width of the inputs X.
    d_out : int
        Width of the targets Y.
    """

    def __init__(self, room: int, d_in: int, d_out: int):
        self.room = int(room)
        self.X = np.empty((0, d_in))
        self.Y = np.empty((0, d_out))
        self.keys = np.empty(0)
        self.seen = 0

    def add(self, X, Y, rng: np.random.Generator) -> None:
        """Offer rows (X, Y); the kept subset stays uniform over every row ever added.

        Parameters
        ----------
        X : (n, d_in) array
            Inputs.
        Y : (n, d_out) array
            Targets.
        rng : numpy.random.Generator
            Draws the rows' keys.
        """
        self.seen += len(X)
        keys = np.concatenate([self.keys, rng.random(len(X))])
        AX = np.concatenate([self.X, X])
        AY = np.concatenate([self.Y, Y])
        if len(keys) > self.room:
            keep = np.sort(np.argpartition(keys, self.room)[: self.room]) if self.room else \
                np.empty(0, dtype=np.int64)
            AX, AY, keys = AX[keep], AY[keep], keys[keep]
        self.X, self.Y, self.keys = AX, AY, keys


def check_refresh(learner, reg) -> None:
    """``refresh < 1`` needs a forest base (iterate 0 ``reg`` has ``estimators_``).

    Parameters
    ----------
    learner : Learner
        Has ``refresh`` and ``base``.
    reg : estimator
        The fitted iterate 0.

    Raises
    ------
    DadbenchError
        When ``refresh < 1`` and ``reg`` is no forest.
    """
    refresh = float(getattr(learner, "refresh", 1.0))
    if refresh < 1.0 and not (hasattr(reg, "estimators_") and hasattr(reg, "get_params")
                              and "n_estimators" in reg.get_params()):
        raise DadbenchError(f"refresh={refresh:g} refits part of a forest each iteration, and "
                            f"the base {learner.base!r} is not a forest: use a forest base "
                            "(for example sklearn.ensemble:ExtraTreesRegressor) or refresh=1")


def refit(learner, reg, X: np.ndarray, Y: np.ndarray, *, iteration: int):
    """The base regressor of DaD iteration ``iteration``, fit on the aggregate ``(X, Y)``.

    ``learner.refresh == 1`` (the default): a new regressor fit from scratch, as Algorithm 1
    says. ``refresh < 1`` on a forest (a fitted ``estimators_`` list, such as
    ``ExtraTreesRegressor``): only ``ceil(refresh * n_trees)`` new trees are fit on the
    aggregate (seeded by the iteration) and replace the oldest trees of the current
    forest ``reg``, so every tree is at most ``ceil(1 / refresh)`` iterations old and an
    iteration costs that share of a full refit.

    Parameters
    ----------
    learner : Learner
        Gives ``refresh``, the base and its parameters.
    reg : estimator
        The current regressor.
    X : (n, d_in) array
        Aggregate inputs.
    Y : (n, d_out) array
        Aggregate targets.
    iteration : int
        The DaD iteration (seeds the new trees).

    Returns
    -------
    estimator
        Fitted.
    """
    refresh = float(getattr(learner, "refresh", 1.0))
    new = learner._new_regressor(learner.base_params_)
    if refresh >= 1.0:
        return new.fit(X, Y)
    trees = reg.estimators_  # check_refresh made sure that reg is a forest
    k = min(len(trees), max(1, math.ceil(refresh * len(trees))))
    seed = int(learner.random_state or 0) + 1_000_003 * int(iteration)
    new.set_params(n_estimators=k, random_state=seed % (2**32))
    new.fit(X, Y)
    out = copy.copy(reg)  # the kept trees are shared, never modified
    out.estimators_ = list(trees[k:]) + list(new.estimators_)
    return out
