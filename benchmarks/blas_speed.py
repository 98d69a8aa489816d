"""Wall and CPU time of one `dadbench run` at 1 and 2 BLAS threads (the --blas-threads
default of run, record and sweep).

Runs `dadbench run --task helicopter --learner dad -k 300` in fresh processes, alternating
the thread count, ``--repeats`` times each, with a warm dataset cache, and prints a table.

    python benchmarks/blas_speed.py [--repeats 2] [-k 300]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time


def one(threads: int, k: int, tmp: str) -> tuple[float, float]:
    cmd = [sys.executable, "-m", "dadbench.cli", "run", "--task", "helicopter", "--learner",
           "dad", "-k", str(k), "-q", "--json", "--blas-threads", str(threads),
           "--cache-dir", os.path.join(tmp, "cache"), "--out", os.path.join(tmp, "runs")]
    env = {k_: v for k_, v in os.environ.items()
           if k_ not in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("-k", type=int, default=300)
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        one(1, a.k, tmp)  # warm the dataset cache and the imports
        print("threads\twall_s\tcpu_s", flush=True)
        for _ in range(a.repeats):
            for n in (1, 2):
                wall, cpu = one(n, a.k, tmp)
                print(f"{n}\t{wall:.1f}\t{cpu:.1f}", flush=True)
    print(f"({os.cpu_count()} CPUs; dadbench run --task helicopter --learner dad -k {a.k})")


if __name__ == "__main__":
    main()
