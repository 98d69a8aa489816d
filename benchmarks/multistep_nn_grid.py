"""The multistep-nn defaults, measured: horizon k x width x Adam step on validation.

Every grid point fits :class:`dadbench.learners.multistep_nn.MultiStepNN` on each task's
seed-``--seed`` dataset (default trajectory count) with ``--epochs`` epochs at most
(patience 4) and keeps its validation multi-step error (the best epoch's; the test split
is not looked at) and its fit seconds. The table goes to the grid section of
``docs/multistep_nn.md`` (``--out``; the rest of the file is kept)::

    OMP_NUM_THREADS=1 nice python benchmarks/multistep_nn_grid.py --seed 0 --epochs 10

``--epoch-timing torch|jax`` instead times one epoch of the same small k-step MLP
(4,096 windows, k = 10, width 64, batch 256, 1 thread) in that library; it imports neither
dadbench nor the other library, so JAX can be timed from a throwaway venv::

    python benchmarks/multistep_nn_grid.py --epoch-timing torch
    /tmp/jaxvenv/bin/python benchmarks/multistep_nn_grid.py --epoch-timing jax
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

TASKS = ("pendulum", "cartpole", "helicopter")
GRID = [{"horizon": k, "width": w, "learning_rate": lr}
        for k in (5, 10) for w in (64, 128) for lr in (1e-3, 3e-3)]
BEGIN, END = "<!-- grid: begin -->", "<!-- grid: end -->"


def epoch_timing(fw: str, N=4096, K=10, d=4, nu=1, W=64, B=256, reps=5) -> str:
    os.environ["XLA_FLAGS"] = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
    r = np.random.default_rng(0)
    X0, U, Y = (r.normal(size=s).astype(np.float32) for s in ((N, d), (N, K, nu), (N, K, d)))
    if fw == "torch":
        import torch
        torch.set_num_threads(1)
        torch.manual_seed(0)
        net = torch.nn.Sequential(torch.nn.Linear(d + nu, W), torch.nn.Tanh(),
                                  torch.nn.Linear(W, W), torch.nn.Tanh(), torch.nn.Linear(W, d))
        opt = torch.optim.Adam(net.parameters(), 1e-3)
        tX0, tU, tY = map(torch.from_numpy, (X0, U, Y))

        def epoch():
            for a in range(0, N, B):
                x, loss = tX0[a:a + B], 0
                for h in range(K):
                    x = x + net(torch.cat([x, tU[a:a + B, h]], 1))
                    loss = loss + ((x - tY[a:a + B, h]) ** 2).mean()
                opt.zero_grad()
                loss.backward()
                opt.step()
    else:
        import jax
        import jax.numpy as jnp
        sizes = [(d + nu, W), (W, W), (W, d)]
        keys = jax.random.split(jax.random.PRNGKey(0), 3)
        p = [(jax.random.normal(k, s) / np.sqrt(s[0]), jnp.zeros(s[1]))
             for k, s in zip(keys, sizes, strict=True)]

        def net(p, z):
            for i, (w, b) in enumerate(p):
                z = z @ w + b
                z = jnp.tanh(z) if i < len(p) - 1 else z
            return z

        def loss_fn(p, x, u, y):
            def step(x, uy):
                x = x + net(p, jnp.concatenate([x, uy[0]], 1))
                return x, ((x - uy[1]) ** 2).mean()
            return jax.lax.scan(step, x, (jnp.swapaxes(u, 0, 1), jnp.swapaxes(y, 0, 1)))[1].sum()

        tm = jax.tree_util.tree_map

        @jax.jit
        def upd(p, m, v, t, x, u, y):  # Adam, written out
            g = jax.grad(loss_fn)(p, x, u, y)
            m = tm(lambda a, b: 0.9 * a + 0.1 * b, m, g)
            v = tm(lambda a, b: 0.999 * a + 0.001 * b * b, v, g)
            return tm(lambda a, mm, vv: a - 1e-3 * (mm / (1 - 0.9 ** t))
                      / (jnp.sqrt(vv / (1 - 0.999 ** t)) + 1e-8), p, m, v), m, v

        st = {"p": p, "m": tm(jnp.zeros_like, p), "v": tm(jnp.zeros_like, p), "t": 0}

        def epoch():
            for a in range(0, N, B):
                st["t"] += 1
                st["p"], st["m"], st["v"] = upd(st["p"], st["m"], st["v"], st["t"],
                                                X0[a:a + B], U[a:a + B], Y[a:a + B])
            jax.block_until_ready(st["p"])
    t = time.perf_counter()
    epoch()
    first = time.perf_counter() - t
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        epoch()
        ts.append(time.perf_counter() - t)
    return (f"{fw}: first epoch {first:.3f} s (with compilation), median of {reps} "
            f"{np.median(ts):.3f} s (N={N} windows, k={K}, width {W}, batch {B})")


def grid(args) -> list[str]:
    from threadpoolctl import threadpool_limits

    from dadbench.data import generate
    from dadbench.learners.multistep_nn import MultiStepNN
    from dadbench.tasks import get_task

    data = {}
    for t in args.tasks:
        ds = generate(get_task(t), seed=args.seed)
        kw = {} if ds.inputs is None else {"train_inputs": ds.part_inputs("train"),
                                           "val_inputs": ds.part_inputs("val")}
        data[t] = (ds.part("train"), ds.part("val"), kw)
    lines = [BEGIN, "", f"Seed {args.seed}, default trajectory count, at most {args.epochs} "
             "epochs (patience 4), 1 thread, "
             f"{platform.platform()} (a shared 2-core machine: times are indicative). "
             "Validation multi-step error % of the best epoch (best epoch in brackets).", "",
             "| k | width | lr | " + " | ".join(args.tasks) + " | mean | fit s (mean) |",
             "|---:|---:|---:|" + "---:|" * len(args.tasks) + "---:|---:|"]
    with threadpool_limits(1):
        for g in GRID:
            vals, secs, cells = [], [], []
            for t in args.tasks:
                tr, va, kw = data[t]
                est = MultiStepNN(**g, epochs=args.epochs, patience=4,
                                  random_state=args.seed).fit(tr, va, **kw)
                v = est.history_[est.best_epoch_]["val_nrmse_pct"]
                vals.append(v)
                secs.append(est.fit_seconds_)
                cells.append(f"{v:.2f} ({est.best_epoch_})")
                print(g, t, f"{v:.2f}", f"{est.fit_seconds_:.1f}s", flush=True)
            lines.append(f"| {g['horizon']} | {g['width']} | {g['learning_rate']:g} | "
                         + " | ".join(cells) + f" | {np.mean(vals):.2f} | "
                         f"{np.mean(secs):.1f} |")
    return lines + ["", END]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--epochs", type=int, default=10)
    ap.add_argument("--tasks", nargs="+", default=list(TASKS))
    ap.add_argument("--out", default="docs/multistep_nn.md")
    ap.add_argument("--epoch-timing", choices=("torch", "jax"))
    args = ap.parse_args(argv)
    if args.epoch_timing:
        print(epoch_timing(args.epoch_timing))
        return
    block = "\n".join(grid(args))
    out = Path(args.out)
    text = out.read_text() if out.exists() else ""
    if BEGIN in text and END in text:
        text = text[: text.index(BEGIN)] + block + text[text.index(END) + len(END):]
    else:
        text = text + "\n" + block + "\n"
    out.write_text(text)
    print(f"wrote {out}", file=sys.stderr)


if __name__ == "__main__":
    main()
