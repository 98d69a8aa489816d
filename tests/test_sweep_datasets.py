"""The sweep's datasets: video datasets made side by side on workers equal the serial ones."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from dadbench.data.cache import cache_path, load_or_generate
from dadbench.errors import DadbenchError
from dadbench.paths import models_dir
from dadbench.results.grids import Grid
from dadbench.results.running import sweep
from dadbench.results.running.executors import generate_datasets
from dadbench.tasks import TASK_KINDS, load_task

TINY = """
id = "tinysweep-v0"
kind = "video"
model = "{model}"
[render]
camera = "front"
width = 12
height = 12
color = "gray"
[frames]
fps = 25
keep = 5
[episodes]
count = 5
seconds = 4
warmup = 0.2
[windows]
steps = 5
[pca]
components = 3
[[drive]]
target = "wind"
mean = [4.0, 0.0, 0.0]
std = [1.0, 1.5, 0.4]
tau = 2.0
"""


@pytest.fixture
def tiny(tmp_path) -> Path:
    p = tmp_path / "tinysweep.toml"
    p.write_text(TINY.format(model=models_dir() / "video_flag.xml"))
    return p


def test_kinds_say_whether_generation_keeps_every_core_busy():
    assert TASK_KINDS.get("dynamics").generation_uses_all_cores
    assert not TASK_KINDS.get("video").generation_uses_all_cores


def test_workers_write_the_cache_files_a_serial_generation_writes(tiny, tmp_path):
    """Fast path (2 spawned workers) = plain path (load_or_generate in this process)."""
    task = load_task(tiny).validate()
    side, plain = tmp_path / "side", tmp_path / "plain"
    pids = generate_datasets([(str(tiny), 0, None), (str(tiny), 1, None)], jobs=2,
                             blas_threads=1, cache=side)
    assert os.getpid() not in pids and all(pids)
    for seed in (0, 1):
        a = cache_path(task, seed=seed, cache=side)
        b, info = load_or_generate(task, seed=seed, cache=plain)
        assert a.is_file() and a.name == Path(info["cache_path"]).name
        got, hit = load_or_generate(task, seed=seed, cache=side)
        assert hit["cache_hit"]
        np.testing.assert_array_equal(got.states, b.states)
        np.testing.assert_array_equal(got.extra["video_frames"], b.extra["video_frames"])
    other = load_or_generate(task, seed=1, cache=plain)[0].states
    assert not np.array_equal(other, load_or_generate(task, seed=0, cache=plain)[0].states)


def test_a_failing_dataset_stops_with_its_own_error(tmp_path):
    with pytest.raises(DadbenchError, match="nope-v0"):
        generate_datasets([("nope-v0", 0, None), ("nope-v0", 1, None)], jobs=2,
                          blas_threads=1, cache=tmp_path)


def test_a_sweep_makes_video_datasets_side_by_side_with_the_same_records(tiny, tmp_path,
                                                                         monkeypatch):
    calls = []
    real = sweep.generate_datasets

    def spy(items, **kw):
        calls.append([i[1] for i in items])
        return real(items, **kw)

    monkeypatch.setattr(sweep, "generate_datasets", spy)
    grid = Grid(tasks=[str(tiny)], learners=["single-step"], bases=["rff"], seeds=[0, 1])
    cells = sweep.plan([grid])
    par = sweep.run_sweep(cells, out_dir=tmp_path / "par", jobs=2, cache=tmp_path / "c1")
    assert calls == [[0, 1]] and par.failed == [] and par.ran == 2
    ser = sweep.run_sweep(cells, out_dir=tmp_path / "ser", jobs=1, cache=tmp_path / "c2")
    assert calls == [[0, 1]] and ser.ran == 2  # jobs=1: the driver makes them

    def metrics(folder):
        return {p.name: json.loads(p.read_text())["metrics"]["test"]
                for p in sorted(folder.glob("*.json"))}

    assert metrics(tmp_path / "par") == metrics(tmp_path / "ser") != {}
