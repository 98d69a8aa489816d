"""Discrete-time SINDy (pysindy) as a base regressor: ``--base sindy``.

:class:`SINDyRegressor` fits ``ps.DiscreteSINDy`` with a polynomial library (``degree``),
optionally plus a Fourier library (``n_frequencies`` > 0), and sparse regression by
sequentially thresholded least squares (``ps.STLSQ``: ``threshold``, ``alpha``). It sees
what every base sees: inputs ``X = [x_t, u_t]`` and targets ``Y`` (the next state or its
delta, as the learner asks).

Controlled tasks
    The columns of ``X`` beyond the targets' width are passed to pysindy as its control
    input ``u`` (SINDYc, ``fit(x, t=1, x_next=Y, u=u)``). pysindy applies the library to
    ``[x, u]`` jointly, so the coefficients are the same as for the columns taken
    uniformly (``tests/test_sindy.py`` checks both against pysindy called directly).

No standardization is added: the coefficients are exactly pysindy's on the same arrays
(``normalize_columns`` is STLSQ's own option). :meth:`~SINDyRegressor.predict` builds the
library terms with numpy (pysindy's ``predict`` costs about 25 ms per call whatever the
batch, through its axis-labelled arrays, and a rollout calls it once per step); it is
tested equal to pysindy's ``predict``.

Library size
    A library with more terms than training rows, or more than :data:`MAX_TERMS`, is a
    one-line error naming the fix (lower the degree). Measured here (one BLAS thread,
    20,000 rows, 21 targets): 253 terms (degree 2 over 21 columns) fit in 16 s, 496 terms
    in 33 s; degree 3 over 21 columns (2,024 terms) did not finish one STLSQ grid in
    15 min (``/work/shared/DESIGN.md``). A tuning grid costs about 16 fits.

Tuning
    :meth:`~SINDyRegressor.tuning_grid` declares ``threshold`` x ``degree`` for the
    learners' ``tune=`` search (:func:`dadbench.model.tuning.tune_grid`), degrees whose
    library is too large for the data left out.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils.validation import check_is_fitted, validate_data

from dadbench.errors import DadbenchError, InvalidParameterError
from dadbench.model.regressors import REGRESSORS

#: Most library terms a fit accepts (see the module docstring for the measurement).
MAX_TERMS = 500
#: The tuning grid: STLSQ thresholds (in coefficient units: the inputs are not scaled) and
#: polynomial degrees.
THRESHOLD_GRID = (1e-4, 1e-3, 1e-2, 3e-2, 0.1)
DEGREE_GRID = (1, 2, 3)
INSTALL_HINT = "pip install 'dadbench[sindy]' (or pip install pysindy)"


def import_pysindy():
    """The ``pysindy`` module, or a one-line error with the install hint."""
    try:
        import pysindy
    except ImportError:
        raise DadbenchError(f"base 'sindy' needs pysindy, which is not installed: "
                            f"{INSTALL_HINT}") from None
    return pysindy


def n_library_terms(n_columns: int, degree: int, n_frequencies: int = 0) -> int:
    """Terms of the library over ``n_columns`` inputs: the polynomials up to ``degree``
    (the constant included) and ``2 * n_frequencies`` sines and cosines per column."""
    return math.comb(int(n_columns) + int(degree), int(degree)) \
        + 2 * int(n_frequencies) * int(n_columns)


def check_library_size(n_columns: int, n_rows: int, degree: int, n_frequencies: int = 0):
    """A one-line error when the library is too large for ``n_rows`` training rows or
    above :data:`MAX_TERMS`."""
    p = n_library_terms(n_columns, degree, n_frequencies)
    what = (f"the SINDy library of degree {degree}"
            + (f" with {n_frequencies} Fourier frequencies" if n_frequencies else "")
            + f" over {n_columns} input columns has {p} terms")
    lower = (f"lower the degree (--base-param degree={degree - 1})" if degree > 1 else
             "drop the Fourier terms (--base-param n_frequencies=0)" if n_frequencies else "")
    if p > n_rows:
        fix = f"{lower} or use more trajectories" if lower else "use more trajectories"
        raise DadbenchError(f"{what}, more than the {n_rows} training rows: {fix}")
    if p > MAX_TERMS:
        raise DadbenchError(f"{what}, more than the {MAX_TERMS} that fit in minutes: "
                            f"{lower or 'use fewer state channels'}")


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

    Attributes
    ----------
    model_ : the fitted ``pysindy.DiscreteSINDy`` (``model_.print()`` shows the equations)
    coef_ : (d_out, n_terms)  its coefficients
    n_terms_ : int
    n_control_features_ : int  columns passed as pysindy's ``u``
    n_iter_ : int  STLSQ iterations run
    fit_warnings_ : list of str, pysindy's warnings during the fit (e.g. a threshold that
        eliminated every coefficient)
    """

    incremental = False

    def __init__(self, *, degree: int = 2, n_frequencies: int = 0, threshold: float = 0.1,
                 alpha: float = 0.05, max_iter: int = 20, normalize_columns: bool = False):
        self.degree = degree
        self.n_frequencies = n_frequencies
        self.threshold = threshold
        self.alpha = alpha
        self.max_iter = max_iter
        self.normalize_columns = normalize_columns

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        return tags

    @classmethod
    def tuning_grid(cls, *, n_columns: int, n_rows: int, fixed: dict) -> dict[str, list]:
        """The search grid of the learners' ``tune=``: ``threshold`` x ``degree``, the
        degrees whose library fits ``n_rows`` rows and :data:`MAX_TERMS` only."""
        nf = int(fixed.get("n_frequencies", 0))
        degrees = [d for d in DEGREE_GRID
                   if n_library_terms(n_columns, d, nf) <= min(n_rows, MAX_TERMS)]
        return {"degree": degrees or [1], "threshold": list(THRESHOLD_GRID)}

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

    def fit(self, X, Y):
        """Fit on inputs X (n, d_in) and targets Y (n,) or (n, d_out); returns self."""
        _positive_int("degree", self.degree, 1)
        _positive_int("n_frequencies", self.n_frequencies, 0)
        _positive_int("max_iter", self.max_iter, 1)
        _non_negative("threshold", self.threshold)
        _non_negative("alpha", self.alpha)
        ps = import_pysindy()
        X, Y = validate_data(self, X, Y, multi_output=True, y_numeric=True, dtype=np.float64)
        Y = np.asarray(Y, dtype=np.float64)
        self._single_output_ = Y.ndim == 1
        Y2 = Y.reshape(len(X), -1)
        check_library_size(X.shape[1], len(X), int(self.degree), int(self.n_frequencies))
        d = Y2.shape[1]
        n_u = X.shape[1] - d if X.shape[1] > d else 0
        model = ps.DiscreteSINDy(feature_library=self.make_library(ps),
                                 optimizer=self.make_optimizer(ps))
        with warnings.catch_warnings(record=True) as caught, np.errstate(all="ignore"):
            warnings.simplefilter("always")
            model.fit(X[:, : X.shape[1] - n_u], t=1, x_next=Y2,
                      u=X[:, X.shape[1] - n_u :] if n_u else None)
        coef = np.array(model.optimizer.coef_, dtype=np.float64)
        if not np.all(np.isfinite(coef)):
            raise DadbenchError("the SINDy fit gave non-finite coefficients: lower the "
                                "degree or raise alpha (--base-param alpha=...)")
        self.model_ = model
        self.coef_ = coef
        self.n_terms_ = coef.shape[1]
        self.n_control_features_ = int(n_u)
        self.n_iter_ = len(model.optimizer.history_) - 1  # history_[0] is the initial guess
        self.fit_warnings_ = sorted({str(w.message).splitlines()[0] for w in caught})
        self._terms = self._term_plan(model.feature_library)
        return self

    def _term_plan(self, lib) -> list:
        """The fitted library as (kind, column index array or (column, frequency)) rows,
        in pysindy's term order, for :meth:`features`."""
        libs = getattr(lib, "libraries", [lib])
        plan = []
        for sub in libs:
            if hasattr(sub, "powers_"):
                for row in sub.powers_:
                    plan.append(("poly", np.repeat(np.arange(len(row)), row)))
            else:  # FourierLibrary: per frequency, per column, sin then cos
                for k in range(1, sub.n_frequencies + 1):
                    for j in range(sub.n_features_in_):
                        if sub.include_sin:
                            plan.append(("sin", (j, k)))
                        if sub.include_cos:
                            plan.append(("cos", (j, k)))
        if len(plan) != self.n_terms_:
            raise AssertionError(f"library plan has {len(plan)} terms, pysindy {self.n_terms_}")
        return plan

    def features(self, X) -> np.ndarray:
        """The library matrix Theta(X) (n, n_terms), term by term as pysindy builds it."""
        X = np.asarray(X, dtype=np.float64)
        out = np.empty((len(X), len(self._terms)))
        for i, (kind, arg) in enumerate(self._terms):
            if kind == "poly":
                out[:, i] = X[:, arg].prod(-1)
            else:
                j, k = arg
                out[:, i] = (np.sin if kind == "sin" else np.cos)(k * X[:, j])
        return out

    def predict(self, X):
        """Predictions (n,) or (n, d_out) for inputs X (n, d_in)."""
        check_is_fitted(self, "coef_")
        X = validate_data(self, X, reset=False, dtype=np.float64)
        out = self.features(X) @ self.coef_.T
        return out[:, 0] if self._single_output_ else out

    def equations(self, precision: int = 3) -> list[str]:
        """pysindy's right-hand sides, one per output."""
        check_is_fitted(self, "model_")
        return self.model_.equations(precision)


REGRESSORS.register("sindy", SINDyRegressor, description="discrete-time SINDy (pysindy): "
                    "polynomial library, STLSQ; threshold and degree tuned (extra: sindy)")
