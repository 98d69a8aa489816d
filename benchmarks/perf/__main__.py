"""``python -m benchmarks.perf``: the performance harness's command line (run from the
repository root). See :mod:`benchmarks.perf` for the figures."""

from __future__ import annotations

import argparse
import json
import sys

from .. import perf
from .harness import DEFAULT_FIGURES, render, run_bench
from .memory import child_rss
from .report import markdown


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.perf",
                                 description=perf.__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", help="smoke run on small sizes")
    g.add_argument("--tiny", action="store_true", help="the test suite's sizes (seconds)")
    ap.add_argument("--out", default="results/bench", help="output folder")
    ap.add_argument("--threads", type=int, default=1, help="BLAS threads (pinned)")
    ap.add_argument("--only", default=DEFAULT_FIGURES,
                    help=f"figures to run, e.g. 'adf' (default {DEFAULT_FIGURES}; (c) is "
                         "retired in favour of (k) and runs only when named)")
    ap.add_argument("--task", default=None, help="task for (a), (b), (c), (e), (f)")
    ap.add_argument("--cache", default=None, help="dataset cache folder")
    ap.add_argument("--e-threads", type=int, default=None,
                    help="BLAS threads of the end-to-end run (e); default --threads")
    ap.add_argument("--child-rss", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--merge", action="store_true",
                    help="keep the figures not in --only from the existing bench.json")
    ap.add_argument("--sweep-runs", default=None, metavar="DIR",
                    help="(l): analyse this finished sweep's records instead of running it")
    ap.add_argument("--sweep-summary", default=None, metavar="FILE",
                    help="(l): that sweep's --json output (needed with --sweep-runs)")
    ap.add_argument("--render", default=None, metavar="BENCH_JSON",
                    help="re-render bench.md (and its notes) from an existing bench.json")
    args = ap.parse_args(argv)
    if args.render:
        print(markdown(render(args.render)))
        return 0
    if args.child_rss:  # memory figure (b): one fit in this fresh process
        spec = json.loads(args.child_rss)
        print(json.dumps(child_rss(spec["task"], spec["K"], spec["N"], spec["cache"],
                                   spec["n_features"])))
        return 0
    if (args.sweep_runs is None) != (args.sweep_summary is None):
        ap.error("--sweep-runs and --sweep-summary go together")
    mode = "quick" if args.quick else "tiny" if args.tiny else "full"
    res = run_bench(mode=mode, out=args.out, threads=args.threads, only=args.only,
                    task_ref=args.task, cache=args.cache, e_threads=args.e_threads,
                    merge=args.merge, sweep_runs=args.sweep_runs,
                    sweep_summary=args.sweep_summary,
                    progress=lambda s: print(s, file=sys.stderr, flush=True))
    print(markdown(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
