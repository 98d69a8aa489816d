"""Time helicopter dataset generation: the default dataset, and batch vs plain loop.

    python benchmarks/helicopter_generate.py [--task helicopter] [-k 1000] [--threads 1]

Prints the wall time of ``generate`` for the task's default dataset (start screening over
the check horizon included), the start rejection rate, and the closed-loop fast path
(``mujoco.batch``) against the plain ``mj_step`` reference on the same starts.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from threadpoolctl import threadpool_limits

from dadbench.data.generate import generate
from dadbench.sim.closed_loop import closed_loop, closed_loop_plain
from dadbench.sim.simulate import sample_initial_state
from dadbench.tasks import get_task


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="helicopter")
    ap.add_argument("-k", "--trajectories", type=int, default=None)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--plain-k", type=int, default=50)
    a = ap.parse_args(argv)
    task = get_task(a.task)
    with threadpool_limits(1):
        t0 = time.perf_counter()
        ds = generate(task, seed=0, trajectories=a.trajectories, threads=a.threads)
        gen = time.perf_counter() - t0
        st = ds.meta["controller"]["starts"]
        print(f"generate {task.id}: {ds.shape} in {gen:.2f} s (threads={a.threads or os.cpu_count()}"
              f"), starts drawn {st['drawn']}, rejected {st['rejected']} "
              f"({100 * st['rejection_rate']:.2f} %), hash {ds.hash}")
        c = task.controller
        init = sample_initial_state(task, np.random.default_rng(0), a.plain_k)
        n = int(c.spec.check_horizon / c.spec.period)
        t0 = time.perf_counter()
        closed_loop(c, init, n, threads=a.threads)
        tb = time.perf_counter() - t0
        t0 = time.perf_counter()
        closed_loop_plain(c, init, n)
        tp = time.perf_counter() - t0
        print(f"{a.plain_k} starts x {n} control periods: batch {tb:.3f} s, plain {tp:.3f} s "
              f"({tp / tb:.1f}x)")


if __name__ == "__main__":
    main()
