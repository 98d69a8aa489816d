#!/bin/sh
# Profile one default DaD run (issue 6) with pyinstrument; writes results/bench/profile.txt,
# beside the figures of the performance harness (`python -m benchmarks.perf`, whose
# bench.md points here). Run both from the repository root.
# Usage: sh benchmarks/profile.sh [task]   (default: helicopter; needs the `bench` extra)
set -e
TASK="${1:-helicopter}"
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 MUJOCO_GL=disable
OUT="$(mktemp -d)"
mkdir -p results/bench
python -m pyinstrument -o results/bench/profile.txt -m dadbench.cli run --task "$TASK" \
    --learner dad -q -o "$OUT/runs"
rm -rf "$OUT"
head -60 results/bench/profile.txt
