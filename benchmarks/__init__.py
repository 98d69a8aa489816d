"""Scripts that measure dadbench (calibration, speed, the performance harness ``perf``).

Not part of the installed package: run them from the repository root.
"""
