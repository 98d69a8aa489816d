"""Speed of the RFF ridge fast paths against the plain implementations they replaced.

    python benchmarks/fastpath_speedups.py [--rows 20800] [--dim 21]

Plain: features into a fresh array (cos/sin, then an in-place scale), ``G += P.T @ P`` and
``B += P.T @ Y`` per 8192-row block, prediction as one ``features(X) @ C``. Fast: the
current :class:`dadbench.model.regressors.RFFRidge`. Both in process CPU time, BLAS pinned to
one thread, minimum over repeats; results are checked equal before timing.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from threadpoolctl import threadpool_limits

from dadbench.model.regressors import RFFRidge


def plain_features(reg, X):
    Z = (X - reg.mean_) / reg.scale_
    proj = (Z @ reg.omega_).astype(np.float32)
    m = proj.shape[1]
    out = np.empty((len(Z), 2 * m + 1))
    out[:, :m] = np.cos(proj)
    out[:, m : 2 * m] = np.sin(proj)
    out[:, : 2 * m] *= 1.0 / np.sqrt(m)
    out[:, -1] = 1.0
    return out


def plain_accumulate(reg, X, Y, chunk=8192):
    p = reg.n_features_out_
    G, B = np.zeros((p, p)), np.zeros((p, Y.shape[1]))
    for s in range(0, len(X), chunk):
        P = plain_features(reg, X[s : s + chunk])
        G += P.T @ P
        B += P.T @ Y[s : s + chunk]
    return G, B


def best_cpu(fn, repeats):
    fn()
    ts = []
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        ts.append(time.process_time() - t0)
    return min(ts)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rows", type=int, default=20800)
    ap.add_argument("--dim", type=int, default=21)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    rng = np.random.default_rng(0)
    X = rng.normal(size=(a.rows, a.dim))
    Y = rng.normal(size=(a.rows, a.dim))
    with threadpool_limits(1):
        reg = RFFRidge(n_features=500).fit(X[:4000], Y[:4000])
        np.testing.assert_array_equal(plain_features(reg, X[:3000]), reg.features(X[:3000]))
        G0, B0 = plain_accumulate(reg, X, Y)
        G1, B1, _ = reg.accumulate(X, Y)
        np.testing.assert_allclose(G1, G0, rtol=1e-12, atol=1e-12 * np.abs(G0).max())
        np.testing.assert_allclose(B1, B0, rtol=1e-12, atol=1e-12 * np.abs(B0).max())
        np.testing.assert_allclose(reg.predict(X), plain_features(reg, X) @ reg.coef_,
                                   rtol=1e-12, atol=1e-12)
        rows = [
            ("features", lambda: plain_features(reg, X), lambda: reg.features(X)),
            ("Gram + moment (accumulate)", lambda: plain_accumulate(reg, X, Y),
             lambda: reg.accumulate(X, Y)),
            ("predict", lambda: plain_features(reg, X) @ reg.coef_, lambda: reg.predict(X)),
        ]
        print(f"{a.rows} rows, d={a.dim}, 1001 features, 1 BLAS thread, CPU seconds")
        print(f"{'':28s} {'plain':>8s} {'fast':>8s} {'speedup':>8s}")
        for name, slow, fast in rows:
            ts, tf = best_cpu(slow, a.repeats), best_cpu(fast, a.repeats)
            print(f"{name:28s} {ts:8.3f} {tf:8.3f} {ts / tf:7.2f}x")


if __name__ == "__main__":
    main()
