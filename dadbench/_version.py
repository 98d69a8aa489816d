"""The package version (read by the build backend too: see pyproject.toml)."""

__version__ = "0.1.0"
