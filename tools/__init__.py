"""Maintenance scripts: regenerate or check repository files (``tools/README.md``).

Not part of the installed package: run them from the repository root.
"""
