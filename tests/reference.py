"""Plain reference computations the fast paths are tested against (imported by tests)."""

import numpy as np
import scipy.linalg


def ridge_solve(P: np.ndarray, Y: np.ndarray, alpha: float) -> np.ndarray:
    """The ridge weights on features P (n, p), the last column the intercept, by one
    dense solve: ``(P^T P + n * alpha * I' + 1e-12 * n * e_p e_p^T) C = P^T Y``, the
    normal equations :meth:`NormalEquationRidge.solve` accumulates."""
    A = P.T @ P
    idx = np.arange(A.shape[0] - 1)
    A[idx, idx] += len(P) * alpha
    A[-1, -1] += 1e-12 * len(P)
    return scipy.linalg.solve(A, P.T @ Y, assume_a="pos")
