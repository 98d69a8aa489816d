"""This machine's rates, measured now: the kernels a DaD iteration is made of.

One probe serves both uses of the roofline (:mod:`.roofline`): ``sample()`` is one short
sample, taken between DaD iterations; ``sample(repeats)`` is the best of ``repeats``
calls of each kernel after a warm-up, the rates "at their best".

Why sample between iterations: this machine's BLAS rate flips between two levels every
few seconds (a 2048-row syrk measured 24 or 37 GFLOP/s, nothing between, over a 15 s
series), so a bound from rates sampled once, at their best, against an iteration timed
minutes later compares two different machines. :mod:`.roofline` compares each iteration
with the probes taken just before and just after it.
"""

from __future__ import annotations

import numpy as np

from .common import timed

#: Kernel -> the rate it measures (``solve_seconds`` is a time, the others per second).
RATE_NAMES = {"syrk": "syrk_flops_per_s", "gemm": "gemm_flops_per_s",
              "trig32": "trig32_values_per_s", "trig64": "trig64_values_per_s",
              "solve": "solve_seconds"}
#: The kernels a roofline bound is computed from, and their rates (float64 trig is only
#: reported beside them).
BOUND_KERNELS = ("syrk", "gemm", "trig32", "solve")
BOUND_RATES = tuple(RATE_NAMES[k] for k in BOUND_KERNELS)

_TRIG_VALUES = 1 << 20


class RateProbe:
    """The roofline's kernels on a ``p``-feature model, each timed in process CPU time:

    - ``syrk``: the symmetric rank-k update ``C += P.T @ P`` of one ``(rows, p)`` block
      (BLAS ``dsyrk``, as the Gram update);
    - ``gemm``: a thin product ``Q.T @ Q[:, :p // 2]``, ``Q`` of ``rows // 2`` rows;
    - ``trig32`` (``cos`` and ``sin`` of 2**20 float32 values) and ``trig64`` (``cos`` of
      as many float64 values);
    - ``solve``: Cholesky factor and solve of a ``(p, p)`` Gram matrix, 8 right-hand sides.

    ``rows`` defaults to the Gram block the package accumulates
    (``dadbench.model.regressors.GRAM_CHUNK``).
    """

    def __init__(self, p: int, rows: int | None = None, *, seed: int = 1):
        import scipy.linalg
        from scipy.linalg.blas import dsyrk

        from dadbench.model.regressors import GRAM_CHUNK

        rows = int(GRAM_CHUNK if rows is None else rows)
        rng = np.random.default_rng(seed)
        self.p, self.rows = int(p), rows
        P = rng.standard_normal((rows, p))
        Q = rng.standard_normal((rows // 2, p))
        C = np.zeros((p, p), order="F")
        a = rng.uniform(-20, 20, size=_TRIG_VALUES).astype(np.float32)
        o = np.empty_like(a)
        a64 = a.astype(np.float64)
        o64 = np.empty_like(a64)
        R = rng.standard_normal((2 * p, p)) / np.sqrt(p)
        G = R.T @ R + np.eye(p)
        B = rng.standard_normal((p, 8))
        self.kernels = {
            "syrk": lambda: dsyrk(1.0, P.T, beta=1.0, c=C, trans=0, overwrite_c=1),
            "gemm": lambda: Q.T @ Q[:, : p // 2],
            "trig32": lambda: (np.cos(a, out=o), np.sin(a, out=o)),
            "trig64": lambda: np.cos(a64, out=o64),
            "solve": lambda: scipy.linalg.cho_solve(
                scipy.linalg.cho_factor(G, lower=False, check_finite=False), B,
                check_finite=False),
        }
        self.sample(kernels=BOUND_KERNELS)  # warm-up

    def seconds(self, repeats: int = 1, kernels=None) -> dict[str, float]:
        """CPU seconds of each of ``kernels`` (default: all): one call, or the minimum of
        ``repeats`` calls after a warm-up call."""
        out = {}
        for name in self.kernels if kernels is None else kernels:
            fn = self.kernels[name]
            if repeats > 1:
                fn()
            out[name] = min(timed(fn)[2] for _ in range(max(1, int(repeats))))
        return out

    def sample(self, repeats: int = 1, kernels=None) -> dict[str, float]:
        """The rates of ``kernels`` (default: all), from :meth:`seconds` (``repeats`` = 1:
        one short sample)."""
        p, r = self.p, self.rows
        work = {"syrk": r * p * p, "gemm": 2.0 * (r // 2) * p * (p // 2),
                "trig32": 2.0 * _TRIG_VALUES, "trig64": float(_TRIG_VALUES)}
        return {RATE_NAMES[k]: s if k == "solve" else work[k] / s
                for k, s in self.seconds(repeats, kernels).items()}
