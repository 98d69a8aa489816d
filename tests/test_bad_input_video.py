"""Bad input to video tasks: one line naming the file, the key and the fix; no traceback.

Covers a missing GL backend, a missing camera, a frame size <= 0 or over the offscreen
buffer, more PCA components than samples, windows longer than an episode, an unknown
drive target and an unknown task kind.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest
from _cli_helper import run_cli

from dadbench.paths import models_dir

FLAG_XML = models_dir() / "video_flag.xml"

GOOD = f"""
id = "tinyflag-v0"
kind = "video"
model = "{FLAG_XML}"
[render]
camera = "front"
width = 16
height = 16
[episodes]
count = 5
seconds = 8
warmup = 0.4
[windows]
steps = 8
[pca]
components = 4
[[drive]]
target = "wind"
mean = [6.0, 0.0, 0.0]
std = [2.0, 3.0, 1.0]
"""


def _sub(old, new):
    assert GOOD.count(old) == 1, old
    return GOOD.replace(old, new)


CASES = [
    ("missing-camera", _sub('camera = "front"', 'camera = "side"'),
     ["render.camera", "side", "front"]),
    ("width-zero", _sub("width = 16", "width = 0"), ["render.width", "greater than 0"]),
    ("height-negative", _sub("height = 16", "height = -4"), ["render.height"]),
    ("over-buffer", _sub("width = 16", "width = 512"),
     ["render.width", "offscreen buffer", "offwidth"]),
    ("too-many-components", _sub("components = 4", "components = 300"),
     ["pca.components", "lower it"]),
    ("window-longer-than-episode", _sub("seconds = 8", "seconds = 1"),
     ["windows.steps", "episodes.seconds"]),
    ("window-over-paper-range", _sub("steps = 8", "steps = 40"), ["windows.steps"]),
    ("unknown-drive-target", _sub('target = "wind"', 'target = "ctrl:fan"'),
     ["drive[0].target", "ctrl:fan"]),
    ("drive-width", _sub("mean = [6.0, 0.0, 0.0]", "mean = [6.0, 0.0]"),
     ["drive[0].mean", "width 3"]),
    ("unknown-kind", _sub('kind = "video"', 'kind = "vidoe"'), ["kind", "video"]),
    ("bad-color", _sub('width = 16', 'width = 16\ncolor = "sepia"'), ["render.color"]),
    ("fps-not-multiple", _sub("[episodes]", "[frames]\nfps = 7\n[episodes]"),
     ["frames.fps", "timestep"]),
]


@pytest.mark.parametrize("text,words", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_video_task_is_one_line(tmp_path, capsys, text, words):
    p = tmp_path / "task.toml"
    p.write_text(text)
    code, out, err = run_cli(["generate", "--task", p, "-k", "8", "--out",
                              tmp_path / "d.npz"], capsys)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("dadbench: error: "), err
    assert "Traceback" not in err and str(p) in lines[0]
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert not (tmp_path / "d.npz").exists()


def test_no_gl_backend_is_one_line_naming_mujoco_gl(tmp_path):
    """EGL refused (PYOPENGL_PLATFORM set to another platform): one line naming MUJOCO_GL."""
    p = tmp_path / "task.toml"
    p.write_text(GOOD)
    env = dict(os.environ, MUJOCO_GL="disable", PYOPENGL_PLATFORM="glx")
    r = subprocess.run([sys.executable, "-m", "dadbench.cli", "generate", "--task", str(p),
                        "-k", "8", "--out", str(tmp_path / "d.npz")], env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert "MUJOCO_GL" in lines[0] and "EGL" in lines[0]
    assert not Path(tmp_path / "d.npz").exists()
