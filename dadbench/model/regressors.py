"""Base regressors: RFF ridge (the paper's eq. 7-9), linear ridge, or any scikit-learn one.

A base regressor is any object with ``fit(X, Y)`` and ``predict(X)``. The two built-in
ones solve ridge regression through normal equations accumulated incrementally::

    G += Phi^T Phi,   B += Phi^T Y          (chunk by chunk, O(p^2) memory)
    (G + N * lam * I') C = B               (Cholesky; the intercept is not penalised)

which is eq. 7, ``1/N * 1/2 ||C Phi - X||^2 + lam/2 ||C||^2``, multiplied through by N.
:meth:`NormalEquationRidge.partial_fit` adds rows at the cost of those rows only; this is
what makes DaD's aggregation cheap.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import scipy.linalg
from scipy.linalg.blas import dsyrk as _dsyrk
from sklearn.base import BaseEstimator, RegressorMixin, clone
from sklearn.multioutput import MultiOutputRegressor
from sklearn.utils.validation import check_is_fitted, validate_data

from dadbench.errors import DadbenchError, InvalidParameterError, unknown_name
from dadbench.model.imports import import_regressor_class
from dadbench.registry import Registry

#: Rows per block of the Gram accumulation. A (2048, 1001) float64 block is 16 MB, against
#: 65 MB for 8192 rows: the feature build writes less far-away memory and the symmetric
#: rank-k update ``P.T @ P`` still runs at full speed (``benchmarks/perf``).
GRAM_CHUNK = 2048
#: Rows per block of :meth:`NormalEquationRidge.predict` (features then ``P @ C``).
_PREDICT_CHUNK = 1024
#: Rows per block of the RFF projection and float32 trig inside :meth:`RFFRidge.raw_features`.
_TRIG_BLOCK = 256


@functools.lru_cache(maxsize=4)
def _upper_mask(p: int) -> np.ndarray:
    mask = np.triu(np.ones((p, p), dtype=bool))
    mask.flags.writeable = False
    return mask


def symmetric_from_upper(U: np.ndarray) -> np.ndarray:
    """The symmetric matrix whose upper triangle (diagonal included) is ``U``'s.

    The same numbers as ``np.triu(U) + np.triu(U, 1).T`` (signed zeros included: ``+ 0.0``
    makes a ``-0.0`` one as that sum does), in one contiguous copy and one masked copy
    instead of two masked copies and a strided add (about 4x faster at p = 1001;
    ``tests/test_ensemble_speed.py`` checks it bit for bit).

    Parameters
    ----------
    U : (p, p) array
        Its strictly lower triangle is ignored (a Fortran-order view reads fastest).

    Returns
    -------
    (p, p) array
        A new C-order array.
    """
    G = np.array(U.T, order="C")  # G's strictly lower triangle is U's strictly upper one
    np.copyto(G, U, where=_upper_mask(U.shape[0]))
    G += 0.0
    return G


class NormalEquationRidge(RegressorMixin, BaseEstimator):
    """Ridge regression on a feature map, solved through accumulated normal equations.

    Subclasses define the feature map (:meth:`_init_map`, :meth:`raw_features`); inputs
    are standardized per column first (:meth:`standardize`).

    Attributes
    ----------
    coef_ : (p, d_out)   weights, the last row is the intercept
    gram_ : (p, p)       accumulated Phi^T Phi
    moment_ : (p, d_out) accumulated Phi^T Y
    n_samples_ : int     rows accumulated
    n_features_in_ : int  input columns
    n_features_out_ : int  features p (the intercept column included)
    mean_, scale_ : (``n_features_in_``,)  the standardization
    """

    incremental = True

    def _init_map(self, X: np.ndarray) -> None:
        """Set the feature map from the training inputs X (n, d_in)."""
        raise NotImplementedError

    def _init_standardization(self, X: np.ndarray) -> None:
        """Column means and scales of X (a constant column keeps scale 1)."""
        alpha = self.alpha
        if isinstance(alpha, bool) or not isinstance(alpha, int | float | np.number) \
                or not (np.isfinite(alpha) and alpha >= 0):
            raise InvalidParameterError(f"alpha must be a finite number >= 0, got {alpha!r}")
        self.n_features_in_ = X.shape[1]
        self.mean_ = X.mean(axis=0)
        std = X.std(axis=0)
        self.scale_ = np.where(std > 1e-12, std, 1.0)

    def standardize(self, X) -> np.ndarray:
        """``(X - mean_) / scale_`` in float64.

        Parameters
        ----------
        X : (n, d_in) array
            Inputs.

        Returns
        -------
        (n, d_in) array
        """
        return (np.asarray(X, dtype=np.float64) - self.mean_) / self.scale_

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        return tags

    #: ``raw_features() == gain * features()``: a map may leave a common scale factor out
    #: of its hot loop and fold it into the Gram update (syrk's alpha) and the prediction
    #: (the weights) instead, saving one pass over every feature block.
    gain = 1.0

    def raw_features(self, X: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """``gain`` times the feature matrix, into ``out`` if given.

        Parameters
        ----------
        X : (n, d_in) array
            Inputs.
        out : (n, p) array or None
            Preallocated output.

        Returns
        -------
        (n, p) array
        """
        raise NotImplementedError

    def features(self, X: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Feature matrix with a trailing column of ones (into ``out`` if given).

        Parameters
        ----------
        X : (n, d_in) array
            Inputs.
        out : (n, p) array or None
            Preallocated output.

        Returns
        -------
        (n, p) array
        """
        out = self.raw_features(X, out)
        if self.gain != 1.0:
            out *= 1.0 / self.gain
            out[:, -1] = 1.0
        return out

    # -- accumulation ---------------------------------------------------------------
    def gram_block(self, blk: np.ndarray, A: np.ndarray | None = None) -> np.ndarray:
        """Add a block to the upper triangle of an augmented Gram matrix, in place.

        One symmetric rank-k update (syrk) per block gives Phi^T Phi and Phi^T Y together
        in place: no (p, p) temporary or add pass per block, and no separate thin Phi^T Y
        product re-reading the block from memory. ``gain`` is divided out by syrk's alpha.

        Parameters
        ----------
        blk : (rows, q) array
            The block ``gain * [Phi | Y]``.
        A : (q, q) array or None
            The augmented Gram matrix, Fortran order (``None``: a new zero one).

        Returns
        -------
        (q, q) array
            ``A``.
        """
        if A is None:
            A = np.zeros((blk.shape[1], blk.shape[1]), order="F")
        return _dsyrk(1.0 / (self.gain * self.gain), blk.T, beta=1.0, c=A, trans=0,
                      lower=0, overwrite_c=1)

    def split_gram(self, A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Phi^T Phi, Phi^T Y) from the upper triangle of an augmented Gram matrix.

        Parameters
        ----------
        A : (q, q) array
            From :meth:`gram_block`.

        Returns
        -------
        G : (p, p) array
        B : (p, d_out) array
        """
        p = self.n_features_out_
        return symmetric_from_upper(A[:p, :p]), np.array(A[:p, p:])

    def accumulate(self, X: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """Normal-equation terms of a block.

        Parameters
        ----------
        X : (n, d_in) array
            Inputs.
        Y : (n, d_out) array
            Targets.

        Returns
        -------
        G : (p, p) array
            Phi^T Phi.
        B : (p, d_out) array
            Phi^T Y.
        yy : float
            sum ||Y||^2.
        """
        X = np.asarray(X, dtype=np.float64)
        Y = np.asarray(Y, dtype=np.float64).reshape(len(X), -1)
        p = self.n_features_out_
        q = p + Y.shape[1]
        buf = np.empty((min(GRAM_CHUNK, len(X)), q))  # one gain * [features | targets] block
        A = np.zeros((q, q), order="F")
        for s in range(0, len(X), GRAM_CHUNK):
            blk = buf[: len(X[s : s + GRAM_CHUNK])]
            self.raw_features(X[s : s + GRAM_CHUNK], out=blk[:, :p])
            np.multiply(Y[s : s + GRAM_CHUNK], self.gain, out=blk[:, p:])
            A = self.gram_block(blk, A)
        G, B = self.split_gram(A)
        return G, B, float(np.sum(Y * Y))

    def _check_xy(self, X, Y, *, reset: bool):
        X, Y = validate_data(self, X, Y, reset=reset, multi_output=True, y_numeric=True,
                             dtype=np.float64, ensure_min_samples=1 if reset else 0)
        return X, np.asarray(Y, dtype=np.float64)

    def fit(self, X, Y):
        """Fit on inputs X and targets Y.

        Parameters
        ----------
        X : (n, d_in) array
            Inputs.
        Y : (n,) or (n, d_out) array
            Targets.

        Returns
        -------
        NormalEquationRidge
            self.
        """
        X, Y = self._check_xy(X, Y, reset=True)
        self._init_map(X)
        self._single_output_ = Y.ndim == 1
        d_out = 1 if Y.ndim == 1 else Y.shape[1]
        p = self.n_features_out_
        self.gram_ = np.zeros((p, p))
        self.moment_ = np.zeros((p, d_out))
        self.yy_ = 0.0
        self.n_samples_ = 0
        return self.partial_fit(X, Y)

    def partial_fit(self, X, Y):
        """Add rows (X, Y) to the normal equations and re-solve.

        Parameters
        ----------
        X : (n, d_in) array
            Inputs.
        Y : (n,) or (n, d_out) array
            Targets.

        Returns
        -------
        NormalEquationRidge
            self.
        """
        if not hasattr(self, "gram_"):
            return self.fit(X, Y)
        X, Y = self._check_xy(X, Y, reset=False)
        if len(X):
            G, B, yy = self.accumulate(X, Y)
            return self.add_terms(G, B, yy, len(X))
        return self.add_terms(None, None, 0.0, 0)

    def add_terms(self, G, B, yy: float, n: int):
        """Add normal-equation terms of ``n`` rows and re-solve.

        It is what :meth:`partial_fit` does after :meth:`accumulate`.

        Parameters
        ----------
        G : (p, p) array or None
            Phi^T Phi of the rows (None when n = 0).
        B : (p, d_out) array or None
            Phi^T Y of the rows (None when n = 0).
        yy : float
            sum ||Y||^2 of the rows.
        n : int
            Number of rows.
        """
        if n:
            self.gram_ += G
            self.moment_ += B
            self.yy_ += yy
            self.n_samples_ += int(n)
        self.coef_ = self.solve(self.gram_, self.moment_, self.n_samples_)
        return self

    def solve(self, G: np.ndarray, B: np.ndarray, n: int, alpha: float | None = None) -> np.ndarray:
        """Solve ``(G + n * alpha * I') C = B`` by Cholesky (intercept unpenalised).

        Parameters
        ----------
        G : (p, p) array
            Phi^T Phi.
        B : (p, d_out) array
            Phi^T Y.
        n : int
            Number of rows.
        alpha : float or None
            The penalty (default: ``self.alpha``).

        Returns
        -------
        (p, d_out) array
            C.
        """
        lam = float(self.alpha if alpha is None else alpha)
        A = G.copy()
        idx = np.arange(A.shape[0] - 1)
        A[idx, idx] += max(n, 1) * lam
        A[-1, -1] += 1e-12 * max(n, 1)
        try:
            c, low = scipy.linalg.cho_factor(A, lower=False, check_finite=False)
            return scipy.linalg.cho_solve((c, low), B, check_finite=False)
        except np.linalg.LinAlgError:
            return scipy.linalg.lstsq(A, B, check_finite=False)[0]

    def penalty(self, W: np.ndarray) -> float:
        """``alpha * ||W'||^2``, W' = W without the unpenalised intercept row.

        Parameters
        ----------
        W : (p, d_out) array
            Weights.

        Returns
        -------
        float
        """
        return float(self.alpha) * float(np.sum(W[:-1] ** 2))

    def loss_from_terms(self, C, G, B, yy, n) -> float:
        """Mean squared residual sum over outputs, from normal-equation terms only.

        Parameters
        ----------
        C : (p, d_out) array
            Weights.
        G : (p, p) array
            Phi^T Phi.
        B : (p, d_out) array
            Phi^T Y.
        yy : float
            sum ||Y||^2.
        n : int
            Number of rows.

        Returns
        -------
        float
        """
        val = np.einsum("ij,ij->", C, G @ C) - 2.0 * np.einsum("ij,ij->", C, B) + yy
        return float(max(val, 0.0) / max(n, 1))

    def training_loss(self) -> float:
        """Mean ||C Phi - Y||^2 over all accumulated rows (no pass over the data)."""
        return self.loss_from_terms(self.coef_, self.gram_, self.moment_, self.yy_,
                                    self.n_samples_)

    def predict(self, X):
        """Predictions for inputs X.

        Parameters
        ----------
        X : (n, d_in) array
            Inputs.

        Returns
        -------
        (n,) or (n, d_out) array
        """
        check_is_fitted(self, "coef_")
        return self.predict_rows(validate_data(self, X, reset=False, dtype=np.float64))

    def predict_rows(self, X: np.ndarray):
        """:meth:`predict` without scikit-learn's input checks: the rollout's hot path.

        :meth:`predict` is these checks followed by this, so both give the same numbers;
        :meth:`DynamicsModel.rollout <dadbench.model.dynamics.DynamicsModel.rollout>`
        calls this once it has checked the rollout's inputs itself.

        Parameters
        ----------
        X : (n, d_in) float64 array
            Finite inputs of the fitted width (not checked).

        Returns
        -------
        (n,) or (n, d_out) array
        """
        n = len(X)
        C = self.raw_coef()
        if n <= _PREDICT_CHUNK:
            out = self.raw_features(X) @ C
        else:  # block-wise, so each feature block is still in cache for its product
            out = np.empty((n, C.shape[1]))
            buf = np.empty((_PREDICT_CHUNK, self.n_features_out_))
            for s in range(0, n, _PREDICT_CHUNK):
                e = min(n, s + _PREDICT_CHUNK)
                np.matmul(self.raw_features(X[s:e], out=buf[: e - s]), C, out=out[s:e])
        return out[:, 0] if self._single_output_ else out

    def raw_coef(self) -> np.ndarray:
        """Weights for raw features: ``raw_features(X) @ raw_coef() == features(X) @ coef_``."""
        return self.coef_ if self.gain == 1.0 else self.coef_ * (1.0 / self.gain)


class RFFRidge(NormalEquationRidge):
    """Ridge regression on random Fourier features of a Gaussian kernel (paper eq. 7-9).

    ``phi(x) = [cos(W^T z) / sqrt(m), sin(W^T z) / sqrt(m), 1]`` with ``z`` the
    standardized input and ``W ~ N(0, 1/sigma^2)``, ``m = n_features`` frequencies. The
    projection is computed in float64, the trig in float32 (faster; its measured accuracy:
    ``docs/measured.md``, checked by tests/test_fastpaths.py), and the Gram matrix is
    accumulated in float64. The hot paths use the raw features ``sqrt(m) * phi``
    (:attr:`gain`).

    Parameters
    ----------
    n_features : int
        Number of random frequencies m (features = 2m + 1).
    sigma : float
        Kernel bandwidth in standardized input units.
    alpha : float
        Ridge penalty lambda of eq. 7.
    random_state : int
        Seed of the frequencies.
    """

    def __init__(self, *, n_features: int = 500, sigma: float = 1.0, alpha: float = 1e-4,
                 random_state: int = 0):
        self.n_features = n_features
        self.sigma = sigma
        self.alpha = alpha
        self.random_state = random_state

    def _init_map(self, X):
        if int(self.n_features) < 1:
            raise InvalidParameterError(f"n_features must be positive, got {self.n_features}")
        if not float(self.sigma) > 0:
            raise InvalidParameterError(f"sigma must be positive, got {self.sigma}")
        self._init_standardization(X)
        rng = np.random.default_rng(self.random_state)
        self.omega_unit_ = rng.standard_normal((X.shape[1], int(self.n_features)))
        self.omega_ = self.omega_unit_ / float(self.sigma)
        self.n_features_out_ = 2 * int(self.n_features) + 1

    @property
    def gain(self) -> float:
        """``sqrt(m)``, the factor of the raw features over the features."""
        return float(np.sqrt(self.omega_.shape[1]))

    def raw_features(self, X, out=None):
        """``[cos(W^T z), sin(W^T z), sqrt(m)]``: the features times ``gain = sqrt(m)``.

        Parameters
        ----------
        X : (n, d_in) array
            Inputs.
        out : (n, 2m + 1) array or None
            Preallocated output.

        Returns
        -------
        (n, 2m + 1) array
        """
        Z = self.standardize(X)
        m = self.omega_.shape[1]
        if out is None:
            out = np.empty((len(Z), 2 * m + 1))
        # Blocks of _TRIG_BLOCK rows, so the projection stays in cache; the trig runs in
        # float32 and writes float64 straight into the output (one cast per value, no
        # scratch buffer and no scaling pass: 1/sqrt(m) is folded into the Gram update and
        # the weights, see NormalEquationRidge.gain).
        for s in range(0, len(Z), _TRIG_BLOCK):
            e = min(len(Z), s + _TRIG_BLOCK)
            proj = (Z[s:e] @ self.omega_).astype(np.float32)
            np.cos(proj, out=out[s:e, :m])
            np.sin(proj, out=out[s:e, m : 2 * m])
        out[:, -1] = np.sqrt(m)
        return out


class LinearRidge(NormalEquationRidge):
    """Ridge regression on the raw (standardized) state plus an intercept.

    Parameters
    ----------
    alpha : float
        Ridge penalty.
    """

    def __init__(self, *, alpha: float = 1e-6):
        self.alpha = alpha

    def _init_map(self, X):
        self._init_standardization(X)
        self.n_features_out_ = X.shape[1] + 1

    def raw_features(self, X, out=None):
        """The standardized inputs and a column of ones.

        Parameters
        ----------
        X : (n, d_in) array
            Inputs.
        out : (n, d_in + 1) array or None
            Preallocated output.

        Returns
        -------
        (n, d_in + 1) array
        """
        Z = self.standardize(X)
        if out is None:
            return np.hstack([Z, np.ones((len(Z), 1))])
        out[:, :-1] = Z
        out[:, -1] = 1.0
        return out


#: The built-in base regressors, by name (``--base``).
REGRESSORS: Registry = Registry("base regressor")
REGRESSORS.register("rff", RFFRidge, description="ridge on 500 random Fourier features, "
                    "Gaussian kernel (paper eq. 7-9)")
REGRESSORS.register("linear", LinearRidge, description="ridge on the raw state (a linear model)")


def _is_multioutput(est) -> bool:
    try:
        return bool(est.__sklearn_tags__().target_tags.multi_output)
    except AttributeError:
        return True


def make_regressor(base: Any = "rff", params: dict[str, Any] | None = None, *,
                   random_state: int | None = None):
    """Build a base regressor.

    Parameters
    ----------
    base : str or estimator
        ``"rff"``, ``"linear"``, an import path ``"package.module:Class"``, or an object
        with ``fit`` and ``predict`` (used as given, after ``sklearn.base.clone``).
    params : dict
        Keyword arguments for the regressor's constructor.
    random_state : int, optional
        Passed when the regressor takes ``random_state`` and it is not in ``params``.

    Returns
    -------
    estimator
        Unfitted; a single-output scikit-learn estimator comes wrapped in
        ``MultiOutputRegressor``.

    Raises
    ------
    DadbenchError
        An unknown name, parameters the class does not take, or no fit/predict.
    """
    params = dict(params or {})
    if not isinstance(base, str):
        est = clone(base) if hasattr(base, "get_params") else base
        if params:
            est.set_params(**params)
    else:
        if base in REGRESSORS:
            cls = REGRESSORS.get(base)
        elif ":" in base or "." in base:
            cls = import_regressor_class(base)  # checked before anything is called
        else:
            raise unknown_name("base regressor", base, [*REGRESSORS.names(), "module:Class"])
        try:
            est = cls(**params)
        except TypeError as exc:
            raise DadbenchError(
                f"base regressor {base!r} does not accept these parameters ({exc}): "
                "check the --base-param names"
            ) from None
    if not (callable(getattr(est, "fit", None)) and callable(getattr(est, "predict", None))):
        raise DadbenchError(f"base regressor {base!r} has no fit/predict methods: name a "
                            "regressor class")
    if random_state is not None and hasattr(est, "get_params"):
        if "random_state" in est.get_params(deep=False) and "random_state" not in params:
            est.set_params(random_state=random_state)
    if hasattr(est, "get_params") and not isinstance(est, NormalEquationRidge) \
            and not _is_multioutput(est):
        est = MultiOutputRegressor(est)
    return est


def base_name(base: Any) -> str:
    """The name of a base in run records: itself for a string, else ``module:Class``.

    Parameters
    ----------
    base : str or estimator
        The base.

    Returns
    -------
    str
    """
    if isinstance(base, str):
        return base
    return f"{type(base).__module__}:{type(base).__name__}"
