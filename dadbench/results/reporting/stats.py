"""The leaderboard's statistics: the interval over seeds and the paired test.

* :func:`t_interval`: mean and two-sided 95 % Student-t interval of per-seed values
  (each seed is a fresh dataset and a fresh learner, so the seed values are the
  independent samples);
* :func:`paired_test`: a two-sided paired t-test (:func:`scipy.stats.ttest_rel`) of two
  entries' per-seed errors on the seeds they share *with the same dataset*; the
  overview's "cannot be told apart from the best" is ``p >= ALPHA`` in this test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = ["ALPHA", "CONFIDENCE", "Paired", "paired_test", "t_interval"]

CONFIDENCE = 0.95
#: Two entries differ when the paired test's two-sided p-value is below this.
ALPHA = 0.05


def t_interval(values, confidence: float = CONFIDENCE) -> dict[str, float]:
    """Mean and two-sided Student-t confidence interval of ``values``.

    ``mean ± t_{(1+c)/2, n-1} · s / √n`` with ``s`` the sample standard deviation
    (``ddof=1``). With one value the interval is undefined (NaN bounds).

    Parameters
    ----------
    values : array_like
        The values (one per seed).
    confidence : float
        The confidence level ``c``.

    Returns
    -------
    dict
        ``mean``, ``lo``, ``hi``, ``half`` (half-width) and ``n``.
    """
    x = np.asarray([v for v in values if v is not None], dtype=np.float64)
    n = int(x.size)
    if n == 0:
        return {"mean": math.nan, "lo": math.nan, "hi": math.nan, "half": math.nan, "n": 0}
    mean = float(x.mean())
    if n == 1:
        return {"mean": mean, "lo": math.nan, "hi": math.nan, "half": math.nan, "n": 1}
    half = float(stats.t.ppf(0.5 + confidence / 2.0, df=n - 1) * x.std(ddof=1) / math.sqrt(n))
    return {"mean": mean, "lo": mean - half, "hi": mean + half, "half": half, "n": n}


@dataclass(frozen=True)
class Paired:
    """The paired comparison of entries ``a`` and ``b`` over their common seeds.

    ``diff``: mean over the common seeds of ``a - b`` (negative: ``a`` has the lower
    error); ``half``: its 95 % t half-width; ``p``: two-sided p-value (NaN with fewer than
    two common seeds: no test).
    """

    n: int
    diff: float
    half: float
    p: float

    @property
    def tested(self) -> bool:
        """Whether there was a test: two or more common seeds and a finite p-value."""
        return self.n >= 2 and math.isfinite(self.p)

    def separable(self, alpha: float = ALPHA) -> bool:
        """Whether the test tells the two apart (``p < alpha``).

        Parameters
        ----------
        alpha : float
            The test's level.

        Returns
        -------
        bool
        """
        return self.tested and self.p < alpha


def paired_test(a: dict[int, float], b: dict[int, float], *,
                same: dict[int, bool] | None = None) -> Paired:
    """Paired t-test of per-seed errors ``a`` against ``b`` (seed -> value).

    Only seeds in both (and, with ``same``, those whose datasets match: ``same[seed]``)
    are paired. When every difference is equal the t statistic is undefined; then ``p`` is
    1 for a zero difference (the same numbers) and 0 otherwise (a constant, non-zero
    difference).

    Parameters
    ----------
    a : dict of int to float
        One entry's errors by seed.
    b : dict of int to float
        The other entry's.
    same : dict of int to bool, optional
        Whether each seed's two datasets are the same.

    Returns
    -------
    Paired
    """
    seeds = sorted(s for s in a if s in b and (same is None or same.get(s, False)))
    d = np.array([a[s] - b[s] for s in seeds], dtype=np.float64)
    if d.size == 0:
        return Paired(0, math.nan, math.nan, math.nan)
    ci = t_interval(d)
    if d.size < 2:
        return Paired(1, ci["mean"], math.nan, math.nan)
    if np.ptp(d) == 0.0:
        return Paired(int(d.size), ci["mean"], 0.0, 1.0 if d[0] == 0.0 else 0.0)
    p = float(stats.ttest_rel([a[s] for s in seeds], [b[s] for s in seeds]).pvalue)
    return Paired(int(d.size), ci["mean"], ci["half"], p)
