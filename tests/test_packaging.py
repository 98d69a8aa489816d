"""A non-editable install ships models/ and tasks/ inside the package."""

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    pytest.importorskip("hatchling")
    out = tmp_path_factory.mktemp("wheel")
    code = ("import sys; from hatchling.build import build_wheel; "
            f"print(build_wheel({str(out)!r}))")
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return out / res.stdout.strip().splitlines()[-1]


def test_wheel_contains_models_and_tasks(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for p in sorted((ROOT / "models").glob("*.xml")):
        assert f"dadbench/_data/models/{p.name}" in names
    for p in sorted((ROOT / "tasks").glob("*.toml")):
        assert f"dadbench/_data/tasks/{p.name}" in names
    assert any(n.endswith("entry_points.txt") for n in names)


def test_wheel_holds_every_stage_and_no_benchmark(wheel):
    """Every module of the source tree ships; the scripts (benchmarks/, tools/) do not."""
    names = set(zipfile.ZipFile(wheel).namelist())
    for p in sorted((ROOT / "dadbench").rglob("*.py")):
        assert p.relative_to(ROOT).as_posix() in names
    assert not any(n.startswith(("benchmarks/", "tools/")) or n.endswith("/bench.py")
                   for n in names)


def test_installed_wheel_finds_tasks_from_any_directory(wheel, tmp_path):
    target = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(target)
    code = ("import dadbench.paths as p, dadbench.tasks as t; "
            "print(p.tasks_dir()); print(t.get_task('pendulum').model_path)")
    res = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                         text=True, env={"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"})
    assert res.returncode == 0, res.stderr
    tasks_dir, model_path = res.stdout.strip().splitlines()
    assert tasks_dir.startswith(str(target)) and model_path.startswith(str(target))
