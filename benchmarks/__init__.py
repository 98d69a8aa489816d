"""Scripts that measure dadbench: calibration, speed, the studies behind its defaults, and
the performance harness ``perf`` (``benchmarks/README.md``). Maintenance scripts are in
``tools/``.

Not part of the installed package: run them from the repository root.
"""
