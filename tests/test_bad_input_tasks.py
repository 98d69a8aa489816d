"""A valid new task dropped into a tasks folder passes the whole per-task suite (issue 18).

The README says a TOML in ``tasks/`` is picked up. This generates one (a damped pendulum
variant with its own model file, so no bundled file is involved), puts it into a
temporary folder named by ``DADBENCH_TASKS``, and runs every test module that is
parametrized over the discovered tasks, selecting the new task's cases only.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from dadbench.paths import models_dir

ROOT = Path(__file__).resolve().parent.parent
#: The test modules parametrized over ``discover_tasks()``.
PER_TASK_MODULES = ["tests/test_tasks.py", "tests/test_simulate.py", "tests/test_viz.py",
                    "tests/test_envs.py"]

TASK = """\
id = "dropin-v0"
model = "dropin.xml"
description = "a heavier, more damped pendulum dropped into a tasks folder"

[simulation]
dt = 0.05
trajectories = 40
steps = 20

[initial_state]
qpos = {{ hinge = [-2.0, 2.0] }}
qvel = {{ hinge = [-1.0, 1.0] }}

[noise]
sensor = 0.01

[[observation]]
kind = "cos_sin"
joint = "hinge"

[[observation]]
kind = "joint_vel"
joint = "hinge"
"""


def _model_xml() -> str:
    xml = (models_dir() / "pendulum.xml").read_text()
    assert 'damping="' in xml
    import re
    return re.sub(r'damping="[^"]*"', 'damping="0.3"', xml, count=1)


def test_a_dropped_task_passes_the_per_task_suite(tmp_path):
    folder = tmp_path / "tasks"
    folder.mkdir()
    (folder / "dropin.xml").write_text(_model_xml())
    (folder / "dropin.toml").write_text(TASK.format())
    env = dict(os.environ, DADBENCH_TASKS=str(folder), DADBENCH_CACHE=str(tmp_path / "cache"),
               MUJOCO_GL="disable", OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    res = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-k", "dropin",
         *PER_TASK_MODULES], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600,
        check=False)
    tail = res.stdout[-3000:] + res.stderr[-2000:]
    assert res.returncode == 0, tail
    summary = res.stdout.strip().splitlines()[-1]
    assert " passed" in summary and "failed" not in summary, summary
    assert int(summary.split(" passed")[0].split()[-1]) >= 5, summary  # really selected
