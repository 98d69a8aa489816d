"""(g) Video tasks: offscreen rendering throughput against a bare ``mujoco.Renderer`` loop.

Both render the same stored physics states of a video task's scene at the task's frame
size: ours is :class:`dadbench.sim.render.FrameRenderer` (its own EGL context, so it
works under ``MUJOCO_GL=disable``; gray frames include the luma conversion), the
reference is ``mujoco.Renderer`` (``update_scene`` + ``render``) in a child process with
``MUJOCO_GL=egl``. Wall time, best of ``repeats`` alternated runs each; the load average
is recorded by the harness.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from . import TARGETS

_BARE = """
import sys, time, json, numpy as np, mujoco
m = mujoco.MjModel.from_xml_path(sys.argv[1]); d = mujoco.MjData(m)
q = np.load(sys.argv[2]); cam = sys.argv[3]; h, w = int(sys.argv[4]), int(sys.argv[5])
r = mujoco.Renderer(m, h, w)
best = float("inf")
for _ in range(int(sys.argv[6])):
    t0 = time.perf_counter()
    for x in q:
        d.qpos[:] = x; mujoco.mj_kinematics(m, d); mujoco.mj_flex(m, d)
        r.update_scene(d, cam); r.render()
    best = min(best, time.perf_counter() - t0)
print(json.dumps({"seconds": best}))
"""


def _ours(task, q: np.ndarray, repeats: int) -> float:
    import mujoco

    from dadbench.sim.render import FrameRenderer

    s, m = task.spec, task.model
    rend = FrameRenderer(m, camera=s.render.camera, width=s.render.width,
                         height=s.render.height, color=s.render.color)
    d = mujoco.MjData(m)
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for x in q:
            d.qpos[:] = x
            mujoco.mj_kinematics(m, d)
            mujoco.mj_flex(m, d)
            rend.render(d)
        best = min(best, time.perf_counter() - t0)
    return best


def rendering_figure(task, *, frames: int = 200, repeats: int = 3) -> dict[str, Any]:
    """Frames per second of ours and of the bare loop on ``frames`` states of ``task``."""
    from dadbench.sim.render import simulate_episodes

    t0 = time.perf_counter()
    fr, qpos = simulate_episodes(task, 1, frames, seed=0)
    gen_s = time.perf_counter() - t0
    q = qpos[0]
    with tempfile.TemporaryDirectory() as tmp:
        qp = Path(tmp) / "q.npy"
        np.save(qp, q)
        ours, bare = [], []
        for _ in range(repeats):  # alternate, so load changes hit both alike
            ours.append(_ours(task, q, 1))
            out = subprocess.run(
                [sys.executable, "-c", _BARE, str(task.model_path), str(qp),
                 task.spec.render.camera, str(task.spec.render.height),
                 str(task.spec.render.width), "1"],
                env=dict(os.environ, MUJOCO_GL="egl"), capture_output=True, text=True,
                check=True, timeout=600)
            bare.append(json.loads(out.stdout.strip().splitlines()[-1])["seconds"])
    ratio = min(bare) / min(ours)
    return {"task": task.id, "frames": frames, "size": f"{task.spec.render.width}x"
            f"{task.spec.render.height} {task.spec.render.color}",
            "ours_frames_per_s": frames / min(ours), "bare_frames_per_s": frames / min(bare),
            "ratio": ratio, "generation_frames_per_s (step + render)": frames / gen_s,
            "met": bool(ratio >= 0.7), "target": TARGETS["rendering"]}
