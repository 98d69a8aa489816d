"""pysindy's STLSQ run on sufficient statistics: the fast solver of ``--base sindy``.

Sequentially thresholded least squares needs the library matrix Theta (n, p) and the
targets Y (n, d) only through ``G = Theta^T Theta``, ``B = Theta^T Y`` and which target
columns are identically zero. :func:`gram_terms` accumulates them block by block (one
symmetric rank-k update per block), so rows can be added later
(:meth:`~dadbench.model.sindy.SINDyRegressor.partial_fit`), and a sub-library's problem
is a sub-block of a larger library's terms (the tuning grid).

:func:`stlsq` follows ``pysindy.optimizers.STLSQ.fit`` (pysindy 2.1, ``sparse_ind=None``,
``initial_guess=None``, ``unbias=True``) step by step:

* ``normalize_columns``: the columns are scaled by their norms ``sqrt(diag G)`` before
  the loop and the coefficients divided by them at the end;
* the initial guess is the least-squares solution; it enters the loop only through its
  support (which coefficients are not zero) in the first convergence check. That support
  is every term except the all-zero columns and the all-zero targets, whose least-squares
  coefficients are exactly zero;
* each iteration solves, per target, ridge regression ``(G_S + alpha I) c = B_S`` on the
  target's current support S (scikit-learn's ``ridge_regression`` does exactly this:
  Cholesky of ``X^T X + alpha I``, an SVD if that matrix is singular), zeroes the
  coefficients below ``threshold`` and stops when no term was removed in total, when the
  support did not change, or after ``max_iter`` iterations (pysindy's warnings, same
  text);
* the unbiasing step refits each target's support (``|c| > 1e-14``) by unregularized
  least squares, as scikit-learn's ``LinearRegression`` does: the least-norm solution,
  singular values below 1e-6 times the largest taken as zero (its default ``tol``). Here
  from the eigendecomposition of ``G_S`` (eigenvalues: the squared singular values), so
  a library with exactly dependent terms (``cos^2 + sin^2 = 1`` in a degree-2 library of
  an angle's cosine and sine) gets pysindy's coefficients, not an arbitrary solution.

The coefficients agree with pysindy's to rounding, not bitwise: pysindy forms ``X^T X``
per target and iteration from the rows, and its unbiasing is an SVD of the rows. The
Gram squares the library's condition number, so a coefficient along a direction of
singular value ``s`` (relative to the largest) carries a relative error of about
``1e-16 / s^2`` instead of ``1e-16 / s``: 1e-13 on pendulum and cartpole's degree-3
libraries, 1e-6 on the helicopter's degree-2 library (253 terms), with the same
sparsity (``docs/measured.md``; ``tests/test_sindy_gram.py`` checks the fit against
pysindy's on autonomous and controlled data).
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg
from scipy.linalg import LinAlgWarning
from scipy.linalg.blas import dsyrk

from dadbench.model.sindy_library import library_matrix

__all__ = ["GRAM_CHUNK", "gram_terms", "stlsq"]

#: Rows per block of :func:`gram_terms` (a (4096, 500) float64 block is 16 MB).
GRAM_CHUNK = 4096
#: pysindy's support of the coefficients the unbiasing step refits (``BaseOptimizer.fit``).
UNBIAS_TOL = 1e-14
#: The unbiasing's rank cutoff: ``LinearRegression``'s default ``tol`` (singular values
#: below it times the largest are zero), which pysindy's unbiasing step leaves as is.
LSTSQ_COND = 1e-6


def gram_terms(plan: list, X: np.ndarray, Y: np.ndarray, *, chunk: int = GRAM_CHUNK):
    """The sufficient statistics of rows (X, Y) for the library of terms ``plan``.

    Parameters
    ----------
    plan : list
        The library's terms (:func:`~dadbench.model.sindy_library.term_plan`).
    X : (n, d_in) array
        Inputs.
    Y : (n,) or (n, d) array
        Targets.
    chunk : int
        Rows per block (one symmetric rank-k update each).

    Returns
    -------
    G : (p, p) array
        ``Theta^T Theta``.
    B : (p, d) array
        ``Theta^T Y``.
    yy : (d,) array
        ``sum Y^2`` per target.
    nonzero : (d,) bool array
        Which target columns have a nonzero entry.
    """
    Y = np.asarray(Y, dtype=np.float64).reshape(len(X), -1)
    p, d = len(plan), Y.shape[1]
    A = np.zeros((p + d, p + d), order="F")
    for s in range(0, len(X), chunk):
        Yb = Y[s : s + chunk]
        blk = np.empty((len(Yb), p + d), order="F")  # [Theta | Y], column-major
        library_matrix(plan, X[s : s + chunk], out=blk[:, :p])
        blk[:, p:] = Yb
        A = dsyrk(1.0, blk, beta=1.0, c=A, trans=1, lower=0, overwrite_c=1)  # blk^T blk
    p = A.shape[0] - d
    U = np.triu(A)
    S = U + np.triu(U, 1).T
    return S[:p, :p].copy(), S[:p, p:].copy(), np.diag(S)[p:].copy(), np.any(Y != 0, axis=0)


def _ridge(G: np.ndarray, B: np.ndarray, alpha: float) -> np.ndarray:
    """Scikit-learn's ``ridge_regression`` on normal equations.

    Cholesky of ``G + alpha I``; its SVD solver (singular values above 1e-15) if that
    fails.
    """
    A = G.copy()
    A.flat[:: len(A) + 1] += alpha
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", LinAlgWarning)
            return scipy.linalg.solve(A, B, assume_a="pos", overwrite_a=True)
    except np.linalg.LinAlgError:
        lam, V = np.linalg.eigh(G)  # X = U s V^T: G = V s^2 V^T, U^T y = s^-1 V^T X^T y
        lam = np.clip(lam, 0.0, None)
        keep = np.sqrt(lam) > 1e-15
        dinv = np.where(keep, 1.0 / np.where(keep, lam + alpha, 1.0), 0.0)
        return V @ (dinv[:, None] * (V.T @ B))


def _lstsq(G: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Scikit-learn's ``LinearRegression(fit_intercept=False)`` on normal equations.

    pysindy's unbiasing: the least-squares solution of least norm, singular values below
    :data:`LSTSQ_COND` times the largest taken as zero (its ``tol``, passed to
    ``scipy.linalg.lstsq`` as ``cond``). The eigenvalues of ``G`` are the squared
    singular values.
    """
    lam, V = np.linalg.eigh(G)
    keep = lam > (LSTSQ_COND**2) * max(float(lam[-1]), 0.0)
    Vk = V[:, keep]
    return Vk @ ((Vk.T @ B) / lam[keep][:, None])


def _by_support(ind: np.ndarray, rows) -> list[tuple[np.ndarray, list[int]]]:
    """The targets ``rows`` grouped by their support (one solve per distinct support)."""
    groups: dict[bytes, list[int]] = {}
    for i in rows:
        groups.setdefault(ind[i].tobytes(), []).append(int(i))
    return [(np.flatnonzero(ind[g[0]]), g) for g in groups.values()]


def stlsq(G: np.ndarray, B: np.ndarray, nonzero: np.ndarray, *, threshold: float,
          alpha: float, max_iter: int, normalize_columns: bool = False):
    """STLSQ, as pysindy runs it, on ``G = Theta^T Theta`` and ``B = Theta^T Y``.

    The steps are the module docstring's.

    Parameters
    ----------
    G : (p, p) array
        ``Theta^T Theta``.
    B : (p, d) array
        ``Theta^T Y``.
    nonzero : (d,) bool array
        The targets with a nonzero entry (:func:`gram_terms`).
    threshold : float
        As ``pysindy.STLSQ``'s: coefficients below it in magnitude are zeroed.
    alpha : float
        As ``pysindy.STLSQ``'s: the ridge penalty.
    max_iter : int
        As ``pysindy.STLSQ``'s: the most thresholding iterations.
    normalize_columns : bool
        As ``pysindy.STLSQ``'s: scale the library columns to unit norm first.

    Returns
    -------
    coef : (d, p) array
        The coefficients.
    n_iter : int
        Thresholding iterations run (``len(STLSQ.history_) - 1``).
    messages : list of str
        The warnings pysindy would give (first lines).
    """
    G = np.asarray(G, dtype=np.float64)
    B = np.asarray(B, dtype=np.float64)
    p, d = B.shape
    norms = None
    if normalize_columns:
        with np.errstate(all="ignore"):
            norms = np.sqrt(np.diag(G))
            G = G / np.outer(norms, norms)
            B = B / norms[:, None]
    messages: list[str] = []
    eliminated = (f"Sparsity parameter is too big ({threshold}) and eliminated all "
                  "coefficients")
    ind = np.ones((d, p), dtype=bool)
    n_selected = d * p
    # the least-squares guess's support: zero only on all-zero columns and targets
    prev = np.outer(np.asarray(nonzero, dtype=bool), np.diag(G) != 0)
    optvar = np.zeros((d, p))
    n_iter = 0
    for _ in range(int(max_iter)):
        if np.count_nonzero(ind) == 0:
            messages.append(eliminated)
            optvar = np.zeros((d, p))
            break
        optvar = np.zeros((d, p))
        live = [i for i in range(d) if ind[i].any()]
        if len(live) < d:
            messages.append(eliminated)
        for S, rows in _by_support(ind, live):
            coef = _ridge(G[np.ix_(S, S)], B[np.ix_(S, rows)], float(alpha))
            for col, i in enumerate(rows):
                c = np.zeros(p)
                c[S] = coef[:, col]
                big = np.abs(c) >= threshold
                c[~big] = 0
                optvar[i] = c
                ind[i] = big
        n_iter += 1
        support = optvar != 0
        if np.sum(ind) == n_selected or np.array_equal(support, prev):
            break
        prev = support
    else:
        # pysindy's text, braces and all (its message is not an f-string)
        messages.append("STLSQ did not converge after {self.max_iter} iterations.")
    keep = np.abs(optvar) > UNBIAS_TOL
    coef = np.zeros((d, p))
    for S, rows in _by_support(keep, [i for i in range(d) if keep[i].any()]):
        coef[np.ix_(rows, S)] = _lstsq(G[np.ix_(S, S)], B[np.ix_(S, rows)]).T
    if norms is not None:
        with np.errstate(all="ignore"):
            coef = coef / norms
    return coef, n_iter, messages
