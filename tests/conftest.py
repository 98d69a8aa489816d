import os

import pytest

os.environ.setdefault("MUJOCO_GL", "disable")


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path, monkeypatch):
    """Every test gets its own dataset cache, so tests never share or leak files."""
    monkeypatch.setenv("DADBENCH_CACHE", str(tmp_path / "cache"))
