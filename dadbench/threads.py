"""BLAS thread pinning, shared by ``dadbench run``, every sweep worker and the benchmarks."""

from __future__ import annotations

import os

from threadpoolctl import threadpool_limits

_ENV_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def blas_env(n: int) -> dict[str, str]:
    """Environment variables that start a child process with ``n`` BLAS threads.

    Parameters
    ----------
    n : int
        Threads.

    Returns
    -------
    dict
    """
    return {var: str(int(n)) for var in _ENV_VARS}


def pin_blas(n: int):
    """Limit this process (and the children it starts) to ``n`` BLAS threads.

    Parameters
    ----------
    n : int
        Threads.

    Returns
    -------
    threadpoolctl.threadpool_limits
        Also works as a context manager.
    """
    os.environ.update(blas_env(n))
    return threadpool_limits(limits=int(n))
