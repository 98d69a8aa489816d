"""Why a model's LQR flies well or badly: its hover linearization against the true one.

For ``helicopter-inputs-v0`` (the LQR-scored task) this fits the named learners on one
seed's dataset, linearizes each at hover exactly as the control score does
(:func:`dadbench.control.learned_lqr.learned_gain`), and prints, against the task's own design
(MuJoCo's linearization, the oracle):

- the relative Frobenius error of the learned A and of the learned B;
- the norm of the learned gain K against the true gain's;
- the spectral radius of the *true* closed loop A - B K_learned (above 1: unstable);
- J_oracle / J_model of the LQR flights (the control score's cost ratio) and the
  multi-step test error.

A learner may carry parameters after a colon: ``dad:variants=restart-3`` fits dad with
only its horizon-3 restart variant.

Usage::

    python -m benchmarks.control_linearization [--seeds 0,1] [--learners single-step,dad]
        [--out results/control_linearization.md]
"""

from __future__ import annotations

import argparse
import platform
import sys

import numpy as np

from dadbench.control.evaluate import evaluate_lqr
from dadbench.control.learned_lqr import learned_gain
from dadbench.data.cache import load_or_generate
from dadbench.fileio import atomic_write_text
from dadbench.learners import make_learner
from dadbench.model.metrics import evaluate
from dadbench.tasks import get_task


def rows(task, seed: int, learners: list[str]):
    """One row per learner: test error and the linearization against the task's own."""
    ds, _ = load_or_generate(task, seed=seed)
    tr, va, te = ds.part("train"), ds.part("val"), ds.part("test", clean=True)
    U = {s: ds.part_inputs(s) for s in ("train", "val", "test")}
    true = task.policy.ctrl.design
    A0, B0, K0 = np.asarray(true["A"]), np.asarray(true["B"]), np.asarray(true["K"])
    out = [{"seed": seed, "learner": "(true model)", "err": float("nan"), "dA": 0.0, "ratio": 1.0,
            "dB": 0.0, "K": float(np.linalg.norm(K0)),
            "rho": float(np.max(np.abs(np.linalg.eigvals(A0 - B0 @ K0))))}]
    for label in learners:
        name, _, kv = label.partition(":")
        params = dict(p.split("=", 1) for p in kv.split(";") if p)
        est = make_learner(name, random_state=seed, **params)
        est.fit(tr, va, train_inputs=U["train"], val_inputs=U["val"])
        g = learned_gain(task, est)
        ratio = evaluate_lqr(task, est, seed=seed)["cost_ratio"]
        out.append({"seed": seed, "learner": label, "ratio": float(ratio),
                    "err": evaluate(est, te, inputs=U["test"])["nrmse_pct"],
                    "dA": float(np.linalg.norm(g["A"] - A0) / np.linalg.norm(A0)),
                    "dB": float(np.linalg.norm(g["B"] - B0) / np.linalg.norm(B0)),
                    "K": float(np.linalg.norm(g["K"])),
                    "rho": float(np.max(np.abs(np.linalg.eigvals(A0 - B0 @ g["K"]))))})
        r = out[-1]
        print(f"seed {seed} {label}: test {r['err']:.2f} %, |dA|/|A| {r['dA']:.4f}, "
              f"|dB|/|B| {r['dB']:.4f}, |K| {r['K']:.3f}, rho {r['rho']:.4f}, "
              f"J_oracle/J_model {r['ratio']:.3f}", flush=True)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--task", default="helicopter-inputs-v0")
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--learners", default="single-step,dad,dad:variants=restart-3,"
                    "dad:variants=restart-5,dad-paper,lagged-error,bptt")
    ap.add_argument("--out", default=None, help="also write the table as Markdown here")
    a = ap.parse_args(argv)
    task = get_task(a.task)
    table = [r for s in a.seeds.split(",") for r in rows(task, int(s), a.learners.split(","))]
    lines = [f"# Hover linearizations of the learned models ({task.id})\n\n",
             "Made by `python -m benchmarks.control_linearization --seeds "
             f"{a.seeds} --learners {a.learners}` (numpy {np.__version__}, Python "
             f"{platform.python_version()}). Each model is linearized at hover exactly as "
             "the control score does (`dadbench.control.learned_lqr.learned_gain`); dA, dB are "
             "relative Frobenius errors against MuJoCo's linearization (the task's own "
             "LQR design); rho is the spectral radius of the **true** closed loop A - B K "
             "with the gain K designed on the learned model (above 1: the flight "
             "diverges); J_oracle/J_model: the cost ratio of the LQR flights, as in the "
             "leaderboard's control section (0: the flights hit the cost cap).\n\n",
             "| seed | learner | test error % | dA | dB | norm of K | rho(A - B K) "
             "| J_oracle/J_model |\n",
             "|---:|---|---:|---:|---:|---:|---:|---:|\n"]
    for r in table:
        err = "—" if r["err"] != r["err"] else f"{r['err']:.2f}"
        lines.append(f"| {r['seed']} | {r['learner']} | {err} | {r['dA']:.4f} | "
                     f"{r['dB']:.4f} | {r['K']:.3f} | {r['rho']:.4f} | {r['ratio']:.3f} |\n")
    if a.out:
        atomic_write_text(a.out, "".join(lines))
        print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
