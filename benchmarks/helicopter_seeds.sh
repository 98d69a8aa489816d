#!/bin/sh
# SS and DaD test errors on helicopter-v0 (default config) over seeds 0-4.
# Each `dadbench run --learner dad` also reports the single-step baseline (DaD's iterate 0,
# same data, same tuning). Usage: sh benchmarks/helicopter_seeds.sh [TASK] [K]
TASK=${1:-helicopter}
K=${2:-}
for s in 0 1 2 3 4; do
  if [ -n "$K" ]; then
    dadbench run --task "$TASK" --learner dad --seed "$s" -k "$K" --json --out results/runs
  else
    dadbench run --task "$TASK" --learner dad --seed "$s" --json --out results/runs
  fi
done
