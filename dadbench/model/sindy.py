"""Discrete-time SINDy (pysindy) as a base regressor: ``--base sindy``.

:class:`SINDyRegressor` is ``ps.DiscreteSINDy`` with a polynomial library (``degree``),
optionally plus a Fourier library (``n_frequencies`` > 0), and sparse regression by
sequentially thresholded least squares (``ps.STLSQ``: ``threshold``, ``alpha``). It sees
what every base sees: inputs ``X = [x_t, u_t]`` and targets ``Y`` (the next state or its
delta, as the learner asks).

Solvers
    ``solver="gram"`` (the default) builds the library matrix Theta with numpy, block by
    block, accumulates ``Theta^T Theta`` and ``Theta^T Y`` and runs pysindy's STLSQ loop on
    them (:mod:`dadbench.model.stlsq`). Rows can then be added
    (:meth:`~SINDyRegressor.partial_fit`, ``incremental``: DaD's aggregate costs the new
    rows and one STLSQ solve per iteration), and the tuning grid shares one Gram of the
    largest library per fold (:meth:`~SINDyRegressor.grid_fitter`). ``solver="pysindy"``
    is the plain path: ``DiscreteSINDy.fit`` on the rows, refit from scratch by DaD. The
    two agree to rounding, with the same sparsity (``tests/test_sindy_gram.py``); the
    measured speed-up is in ``docs/measured.md`` (``python -m benchmarks.sindy_speed``).

Controlled tasks
    The columns of ``X`` beyond the targets' width are pysindy's control input ``u``
    (SINDYc, ``fit(x, t=1, x_next=Y, u=u)``). pysindy applies the library to ``[x, u]``
    jointly, so the coefficients are the same as for the columns taken uniformly
    (``tests/test_sindy.py`` checks both against pysindy called directly).

No standardization is added: the coefficients are pysindy's on the same arrays
(``normalize_columns`` is STLSQ's own option). :meth:`~SINDyRegressor.predict` builds the
library terms with numpy (pysindy's ``predict`` has a fixed cost per call, through its
axis-labelled arrays, and a rollout calls it once per step); it is tested equal to
pysindy's ``predict``.

Library size
    A library with more terms than training rows, or more than :data:`MAX_TERMS`, is a
    one-line error naming the fix (lower the degree). The ceiling was set on pysindy's
    fit time (``docs/measured.md``); degree 3 over 21 columns (2,024 terms) is refused.

Tuning
    :meth:`~SINDyRegressor.tuning_grid` declares ``threshold`` x ``degree`` for the
    learners' ``tune=`` search (:func:`dadbench.model.tuning.tune_grid`), degrees whose
    library is too large for the data left out.
"""

from __future__ import annotations

import warnings

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils.metaestimators import available_if
from sklearn.utils.validation import check_is_fitted, validate_data

from dadbench.errors import DadbenchError, InvalidParameterError
from dadbench.model.regressors import REGRESSORS
from dadbench.model.sindy_library import (
    MAX_TERMS,
    check_library_size,
    import_pysindy,
    library_matrix,
    n_library_terms,
    term_key,
    term_plan,
)
from dadbench.model.stlsq import gram_terms, stlsq

#: The tuning grid: STLSQ thresholds (coefficient units; inputs unscaled), degrees.
THRESHOLD_GRID = (1e-4, 1e-3, 1e-2, 3e-2, 0.1)
DEGREE_GRID = (1, 2, 3)
#: The STLSQ implementations (the ``solver`` parameter); the first is the default.
SOLVERS = ("gram", "pysindy")
NON_FINITE = ("the SINDy fit gave non-finite coefficients: lower the degree or raise "
              "alpha (--base-param alpha=...)")


def _positive_int(name: str, value, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
        raise InvalidParameterError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def _non_negative(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.number) \
            or not (np.isfinite(value) and value >= 0):
        raise InvalidParameterError(f"{name} must be a finite number >= 0, got {value!r}")
    return float(value)


class SINDyRegressor(RegressorMixin, BaseEstimator):
    """Discrete-time SINDy: ``Y ~ Theta([x, u]) @ coef_.T``, sparse by STLSQ.

    Parameters
    ----------
    degree : int
        Degree of the polynomial library (the constant term included).
    n_frequencies : int
        Fourier terms ``sin(k x_j), cos(k x_j)``, k = 1..n_frequencies, added to the
        polynomials (0: none).
    threshold : float
        STLSQ's threshold: coefficients below it in magnitude are zeroed.
    alpha : float
        STLSQ's ridge penalty.
    max_iter : int
        STLSQ's most iterations.
    normalize_columns : bool
        STLSQ's option to scale the library columns to unit norm before thresholding.
    solver : {"gram", "pysindy"}
        ``"gram"``: STLSQ on accumulated ``Theta^T Theta`` and ``Theta^T Y``
        (:mod:`dadbench.model.stlsq`), incremental (``partial_fit``); ``"pysindy"``:
        ``DiscreteSINDy.fit`` on the rows, the plain reference. Equal to rounding.

    Attributes
    ----------
    coef_ : (d_out, n_terms)  the coefficients
    library_ : the fitted pysindy feature library (term order and names)
    model_ : the fitted ``pysindy.DiscreteSINDy`` (``solver="pysindy"`` only)
    gram_, moment_ : ``Theta^T Theta`` (n_terms, n_terms), ``Theta^T Y`` (n_terms, d_out)
        (``solver="gram"`` only)
    n_samples_ : int  rows fit (``fit`` plus every ``partial_fit``)
    n_terms_ : int
    n_control_features_ : int  columns passed as pysindy's ``u``
    n_iter_ : int  STLSQ iterations run
    fit_warnings_ : list of str, pysindy's warnings during the fit (e.g. a threshold that
        eliminated every coefficient), the same text from either solver
    """

    #: Modules besides this one whose code a fit depends on (hashed into the tuning memo's
    #: key, :func:`dadbench.model.tuning_cache.shared_tune_grid`).
    memo_sources = ("dadbench.model.sindy_library", "dadbench.model.stlsq")

    def __init__(self, *, degree: int = 2, n_frequencies: int = 0, threshold: float = 0.1,
                 alpha: float = 0.05, max_iter: int = 20, normalize_columns: bool = False,
                 solver: str = "gram"):
        self.degree = degree
        self.n_frequencies = n_frequencies
        self.threshold = threshold
        self.alpha = alpha
        self.max_iter = max_iter
        self.normalize_columns = normalize_columns
        self.solver = solver

    @property
    def incremental(self) -> bool:
        """Whether DaD adds its pairs with :meth:`partial_fit` (``solver="gram"``)."""
        return self.solver == "gram"

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        return tags

    @classmethod
    def tuning_grid(cls, *, n_columns: int, n_rows: int, fixed: dict) -> dict[str, list]:
        """The search grid of the learners' ``tune=``: ``threshold`` x ``degree``.

        Only the degrees whose library fits ``n_rows`` rows and :data:`MAX_TERMS`.

        Parameters
        ----------
        n_columns : int
            Input columns (states and inputs).
        n_rows : int
            Rows of the smallest fit of the search.
        fixed : dict
            The base parameters the user gave (``n_frequencies`` sizes the library).

        Returns
        -------
        dict
            Parameter name -> values.
        """
        nf = int(fixed.get("n_frequencies", 0))
        degrees = [d for d in DEGREE_GRID
                   if n_library_terms(n_columns, d, nf) <= min(n_rows, MAX_TERMS)]
        return {"degree": degrees or [1], "threshold": list(THRESHOLD_GRID)}

    @classmethod
    def grid_fitter(cls, X, Y, row_sets, *, points, fixed):
        """The fits of a grid search, sharing one Gram per row set.

        :func:`~dadbench.model.tuning.tune_grid` fits each grid point on each row set
        (``row_sets[k]``: the rows of fold k's fit, or all rows). Here the library of the
        largest degree and frequency count among the ``points`` is accumulated once per
        row set, and each point's STLSQ runs on the sub-block of its own terms (a smaller
        library's terms are among the larger one's). Returns ``fitted(point, k)``, equal
        to ``SINDyRegressor(**fixed, **point).fit(X[row_sets[k]], Y[row_sets[k]])`` to
        rounding (tested), or ``None`` when a point asks for ``solver="pysindy"`` (the
        plain fits are then the search).
        """
        regs = [cls(**{**fixed, **pt}) for pt in points]
        for reg in regs:
            reg._check_params()
        if any(reg.solver != "gram" for reg in regs):
            return None
        ps = import_pysindy()
        X = np.asarray(X, dtype=np.float64)
        Y = np.asarray(Y, dtype=np.float64)
        Y2 = Y.reshape(len(X), -1)
        union = cls(degree=max(int(r.degree) for r in regs),
                    n_frequencies=max(int(r.n_frequencies) for r in regs))
        union.library_ = union.make_library(ps).fit(X[:1])
        union._terms = term_plan(union.library_)
        where = {term_key(t): i for i, t in enumerate(union._terms)}
        terms: dict[int, tuple] = {}

        def fitted(point, k):
            reg = cls(**{**fixed, **point})
            rows = X[row_sets[k]]
            reg._begin(ps, rows, Y2[:0], single_output=Y.ndim == 1)
            if k not in terms:
                terms[k] = (*gram_terms(union._terms, rows, Y2[row_sets[k]]), len(rows))
            G, B, yy, nonzero, n = terms[k]
            idx = np.array([where[term_key(t)] for t in reg._terms])
            reg.n_features_in_ = X.shape[1]
            return reg.add_terms(G[np.ix_(idx, idx)], B[idx], yy, nonzero, n, reset=True)
        return fitted

    def make_library(self, ps):
        """The pysindy feature library of these parameters."""
        lib = ps.PolynomialLibrary(degree=int(self.degree))
        if int(self.n_frequencies) > 0:
            lib = lib + ps.FourierLibrary(n_frequencies=int(self.n_frequencies))
        return lib

    def make_optimizer(self, ps):
        """The pysindy STLSQ optimizer of these parameters."""
        return ps.STLSQ(threshold=float(self.threshold), alpha=float(self.alpha),
                        max_iter=int(self.max_iter),
                        normalize_columns=bool(self.normalize_columns))

    def _check_params(self) -> None:
        _positive_int("degree", self.degree, 1)
        _positive_int("n_frequencies", self.n_frequencies, 0)
        _positive_int("max_iter", self.max_iter, 1)
        _non_negative("threshold", self.threshold)
        _non_negative("alpha", self.alpha)
        if self.solver not in SOLVERS:
            raise InvalidParameterError(f"solver must be one of {', '.join(SOLVERS)}, got "
                                        f"{self.solver!r}")

    def _begin(self, ps, X: np.ndarray, Y2: np.ndarray, *, single_output: bool) -> None:
        """Check the library against the rows X, and set the fitted library's plan."""
        check_library_size(X.shape[1], len(X), int(self.degree), int(self.n_frequencies))
        d = Y2.shape[1] if Y2.shape[1] else None
        self._single_output_ = bool(single_output)
        if d is not None:
            self.n_control_features_ = int(X.shape[1] - d if X.shape[1] > d else 0)
        for name in ("model_", "gram_", "moment_", "yy_", "nonzero_"):
            self.__dict__.pop(name, None)
        self.library_ = self.make_library(ps).fit(X[:1])
        self._terms = term_plan(self.library_)

    def fit(self, X, Y):
        """Fit on inputs X (n, d_in) and targets Y (n,) or (n, d_out); returns self."""
        self._check_params()
        ps = import_pysindy()
        X, Y = validate_data(self, X, Y, multi_output=True, y_numeric=True, dtype=np.float64)
        Y = np.asarray(Y, dtype=np.float64)
        Y2 = Y.reshape(len(X), -1)
        self._begin(ps, X, Y2, single_output=Y.ndim == 1)
        if self.solver == "pysindy":
            return self._fit_pysindy(ps, X, Y2)
        return self.add_terms(*gram_terms(self._terms, X, Y2), len(X), reset=True)

    def _fit_pysindy(self, ps, X: np.ndarray, Y2: np.ndarray):
        """The plain path: ``DiscreteSINDy.fit`` on the rows."""
        n_u = self.n_control_features_
        model = ps.DiscreteSINDy(feature_library=self.make_library(ps),
                                 optimizer=self.make_optimizer(ps))
        with warnings.catch_warnings(record=True) as caught, np.errstate(all="ignore"):
            warnings.simplefilter("always")
            model.fit(X[:, : X.shape[1] - n_u], t=1, x_next=Y2,
                      u=X[:, X.shape[1] - n_u :] if n_u else None)
        self.model_ = model
        self.library_ = model.feature_library
        self._terms = term_plan(model.feature_library)
        self.n_samples_ = len(X)
        # history_[0] is the initial guess
        return self._set_coef(model.optimizer.coef_, len(model.optimizer.history_) - 1,
                              [str(w.message).splitlines()[0] for w in caught])

    def add_terms(self, G, B, yy, nonzero, n: int, *, reset: bool = False):
        """Add the sufficient statistics of ``n`` rows to this fit and re-solve STLSQ.

        Parameters
        ----------
        G, B, yy, nonzero
            The rows' statistics, as :func:`~dadbench.model.stlsq.gram_terms` returns them.
        n : int
            Their number of rows.
        reset : bool
            Replace the fit's statistics instead of adding to them.

        Returns
        -------
        SINDyRegressor
            ``self``.
        """
        if reset:
            self.gram_, self.moment_ = np.array(G, dtype=np.float64), np.array(B, dtype=np.float64)
            self.yy_, self.nonzero_ = np.array(yy, dtype=np.float64), np.array(nonzero, bool)
            self.n_samples_ = int(n)
        elif n:
            self.gram_ += G
            self.moment_ += B
            self.yy_ += yy
            self.nonzero_ |= nonzero
            self.n_samples_ += int(n)
        with np.errstate(all="ignore"):
            if not (np.all(np.isfinite(self.gram_)) and np.all(np.isfinite(self.moment_))):
                raise DadbenchError(NON_FINITE)
            coef, n_iter, messages = stlsq(
                self.gram_, self.moment_, self.nonzero_, threshold=float(self.threshold),
                alpha=float(self.alpha), max_iter=int(self.max_iter),
                normalize_columns=bool(self.normalize_columns))
        return self._set_coef(coef, n_iter, messages)

    def _set_coef(self, coef, n_iter: int, messages: list[str]):
        coef = np.array(coef, dtype=np.float64)
        if not np.all(np.isfinite(coef)):
            raise DadbenchError(NON_FINITE)
        self.coef_ = coef
        self.n_terms_ = coef.shape[1]
        self.n_iter_ = int(n_iter)
        self.fit_warnings_ = sorted(set(messages))
        return self

    @available_if(lambda self: self.solver == "gram")
    def partial_fit(self, X, Y):
        """Add rows to the sufficient statistics and re-solve STLSQ; the first call fits.

        Only with ``solver="gram"``.

        Parameters
        ----------
        X : (n, d_in) array
            Inputs.
        Y : (n,) or (n, d_out) array
            Targets.

        Returns
        -------
        SINDyRegressor
            ``self``.
        """
        if not hasattr(self, "gram_"):
            return self.fit(X, Y)
        if len(X) == 0:  # nothing to add (scikit-learn refuses an empty Y)
            validate_data(self, X, reset=False, dtype=np.float64, ensure_min_samples=0)
            return self
        X, Y = validate_data(self, X, Y, reset=False, multi_output=True, y_numeric=True,
                             dtype=np.float64, ensure_min_samples=0)
        Y2 = np.asarray(Y, dtype=np.float64).reshape(len(X), -1)
        if Y2.shape[1] != self.moment_.shape[1]:
            raise ValueError(f"Y has {Y2.shape[1]} outputs, the fit {self.moment_.shape[1]}")
        return self.add_terms(*gram_terms(self._terms, X, Y2), len(X))

    @available_if(lambda self: self.solver == "gram")
    def training_loss(self) -> float:
        """Mean ``||Theta c - y||^2`` (summed over outputs) over every row fit.

        From the sufficient statistics (no pass over the rows); ``solver="gram"`` only.

        Returns
        -------
        float
            The mean squared residual.
        """
        check_is_fitted(self, "gram_")
        C = self.coef_
        val = np.einsum("ij,ij->", C @ self.gram_, C) - 2.0 * np.einsum(
            "ij,ji->", C, self.moment_) + float(np.sum(self.yy_))
        return float(max(val, 0.0) / max(self.n_samples_, 1))

    def features(self, X) -> np.ndarray:
        """The library matrix Theta(X) (n, n_terms), term by term as pysindy builds it."""
        return library_matrix(self._terms, X)

    def predict(self, X):
        """Predictions (n,) or (n, d_out) for inputs X (n, d_in)."""
        check_is_fitted(self, "coef_")
        X = validate_data(self, X, reset=False, dtype=np.float64)
        out = self.features(X) @ self.coef_.T
        return out[:, 0] if self._single_output_ else out

    def equations(self, precision: int = 3) -> list[str]:
        """The right-hand sides, one per output, as pysindy's ``equations`` writes them."""
        check_is_fitted(self, "coef_")
        n_u = self.n_control_features_
        names = [f"x{i}[k]" for i in range(self.n_features_in_ - n_u)] + [
            f"u{i}[k]" for i in range(n_u)]
        feats = self.library_.get_feature_names(names)
        out = []
        for row in self.coef_:
            terms = [f"{c: .{precision}f} {name}" for c, name in zip(row, feats, strict=True)
                     if np.round(c, precision) != 0]
            out.append(" + ".join(terms) or f"{0: .{precision}f}")
        return out


REGRESSORS.register("sindy", SINDyRegressor, description="discrete-time SINDy (pysindy): "
                    "polynomial library, STLSQ; threshold and degree tuned (extra: sindy)")
