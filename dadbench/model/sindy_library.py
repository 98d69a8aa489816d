"""The SINDy library without pysindy's fit: its size, its terms and its matrix.

:func:`check_library_size` refuses a library too large for the data (more terms than
training rows, or more than :data:`MAX_TERMS`) with a one-line error naming the fix.
:func:`term_plan` reads a fitted pysindy library's terms in pysindy's order, and
:func:`library_matrix` builds the library matrix Theta from them with numpy, bit for
bit as pysindy's ``transform`` does (``tests/test_sindy_gram.py``).
"""

from __future__ import annotations

import math

import numpy as np

from dadbench.errors import DadbenchError

__all__ = ["INSTALL_HINT", "MAX_TERMS", "check_library_size", "import_pysindy",
           "library_matrix", "n_library_terms", "term_key", "term_plan"]

#: Most library terms a fit accepts (the ceiling was set on pysindy's fit time, ``docs/measured.md``).
MAX_TERMS = 500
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
    """Number of terms of the library over ``n_columns`` inputs.

    The polynomials up to ``degree`` (the constant included) and ``2 * n_frequencies``
    sines and cosines per column.

    Parameters
    ----------
    n_columns : int
        Input columns (states and inputs).
    degree : int
        Polynomial degree.
    n_frequencies : int
        Fourier frequencies per column (0: none).

    Returns
    -------
    int
        The number of library terms.
    """
    return math.comb(int(n_columns) + int(degree), int(degree)) \
        + 2 * int(n_frequencies) * int(n_columns)


def check_library_size(n_columns: int, n_rows: int, degree: int, n_frequencies: int = 0):
    """Refuse, with a one-line error, a library too large for the data.

    Parameters
    ----------
    n_columns : int
        Input columns (states and inputs).
    n_rows : int
        Training rows.
    degree : int
        Polynomial degree.
    n_frequencies : int
        Fourier frequencies per column (0: none).

    Raises
    ------
    DadbenchError
        When the library has more terms than ``n_rows`` or than :data:`MAX_TERMS`,
        naming the fix (a lower degree, more trajectories).
    """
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


def term_plan(lib) -> list:
    """The terms of a fitted pysindy library, in pysindy's order.

    Parameters
    ----------
    lib : pysindy library
        A fitted polynomial or Fourier library, or their sum.

    Returns
    -------
    list
        Rows ``("poly", column indices)`` or ``("sin" | "cos", (column, frequency))``,
        for :func:`library_matrix`.
    """
    plan = []
    for sub in getattr(lib, "libraries", [lib]):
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
    if len(plan) != lib.n_output_features_:
        raise AssertionError(f"library plan has {len(plan)} terms, pysindy "
                             f"{lib.n_output_features_}")
    return plan


def term_key(term) -> tuple:
    """A hashable identity of a :func:`term_plan` row (the same term in a larger library)."""
    kind, arg = term
    return (kind, tuple(int(a) for a in np.atleast_1d(arg)))


def library_matrix(plan: list, X, out: np.ndarray | None = None) -> np.ndarray:
    """The library matrix Theta(X), term by term as pysindy builds it.

    A monomial is its columns' product left to right, ``X[:, arg].prod(-1)``; one whose
    leading factors are an earlier term is that term's column times its last factor,
    the same product in the same order (one multiplication instead of ``len(arg) - 1``).

    Parameters
    ----------
    plan : list
        The library's terms (:func:`term_plan`).
    X : (n, d_in) array
        Inputs.
    out : (n, len(plan)) array, optional
        Where to write it (best column-major: a term is a column).

    Returns
    -------
    (n, len(plan)) array
        ``out``, or a new column-major array.
    """
    XF = np.asfortranarray(X, dtype=np.float64)  # the columns the terms read, contiguous
    if out is None:
        out = np.empty((len(XF), len(plan)), order="F")
    done: dict[tuple, int] = {}
    for i, (kind, arg) in enumerate(plan):
        if kind == "poly":
            key = tuple(arg)
            head = done.get(key[:-1]) if len(key) > 1 else None
            if head is not None:
                np.multiply(out[:, head], XF[:, key[-1]], out=out[:, i])
            elif len(key) == 1:
                out[:, i] = XF[:, key[0]]
            else:
                out[:, i] = XF[:, arg].prod(-1)
            done[key] = i
        else:
            j, k = arg
            out[:, i] = (np.sin if kind == "sin" else np.cos)(k * XF[:, j])
    return out
