"""Nothing lost, no code from data (issue 7, parts 4 and 5).

* Every file dadbench writes goes through :mod:`dadbench.fileio` (temporary file, fsync,
  ``os.replace``): a static scan of the package enforces it for code added later
  (sweep, record, helicopter, ...), with each exception listed and justified here.
* An interrupted write leaves the old file or none, and no temporary file.
* A ``dadbench run`` interrupted at any point (SIGINT, SIGKILL) leaves its complete record
  or none; the next run completes (a half-written cache is regenerated).
* Nothing loads pickle: datasets load with ``allow_pickle=False`` and records are JSON.

Kill-and-resume of a real sweep lives in ``tests/test_sweep.py``.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from _cli_helper import default_sigint

import dadbench
from dadbench import fileio as dio
from dadbench.errors import DadbenchError

PKG = Path(dadbench.__file__).resolve().parent


# --------------------------------------------------------------------------------------
# the atomic primitives
# --------------------------------------------------------------------------------------
def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def test_interrupted_write_keeps_the_old_file_and_no_temp(tmp_path, monkeypatch):
    target = tmp_path / "rec.json"
    dio.atomic_write_json(target, {"v": 1})

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(dio.os, "replace", boom)
    with pytest.raises(KeyboardInterrupt):
        dio.atomic_write_json(target, {"v": 2})
    assert json.loads(target.read_text()) == {"v": 1}
    assert _leftovers(tmp_path) == []


def test_failed_write_disk_full_is_one_line_and_keeps_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "data.npz"
    dio.atomic_write_npz(target, {"a": np.arange(3)})
    old = target.read_bytes()

    def full(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(dio.os, "fsync", full)
    with pytest.raises(DadbenchError, match="No space left on device") as exc:
        dio.atomic_write_npz(target, {"a": np.arange(1000)})
    assert "\n" not in str(exc.value) and "free some space" in str(exc.value)
    assert target.read_bytes() == old
    assert _leftovers(tmp_path) == []


def test_written_files_have_umask_permissions_not_0600(tmp_path):
    p = dio.atomic_write_text(tmp_path / "x.txt", "hi")
    assert (p.stat().st_mode & 0o777) == (0o666 & ~dio._UMASK)


def test_writable_dir_probe_leaves_nothing(tmp_path):
    dio.writable_dir(tmp_path / "new" / "deep")
    assert list((tmp_path / "new" / "deep").iterdir()) == []


def test_npz_bytes_depend_only_on_the_arrays(tmp_path):
    arrays = {"states": np.random.default_rng(0).normal(size=(3, 4, 2)),
              "split_train": np.arange(2)}
    a = dio.atomic_write_npz(tmp_path / "a.npz", arrays).read_bytes()
    time.sleep(1.1)  # np.savez would stamp a new time into the zip here
    b = dio.atomic_write_npz(tmp_path / "b.npz", arrays).read_bytes()
    assert a == b
    with np.load(tmp_path / "a.npz", allow_pickle=False) as z:
        np.testing.assert_array_equal(z["states"], arrays["states"])


def test_npz_refuses_object_arrays_before_writing(tmp_path):
    with pytest.raises(ValueError, match="allow_pickle"):
        dio.atomic_write_npz(tmp_path / "o.npz", {"o": np.array([{}], dtype=object)})
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------------------
# a run interrupted in the library: complete record or none
# --------------------------------------------------------------------------------------
def test_run_interrupted_during_fit_writes_no_record(tmp_path, monkeypatch):
    from dadbench.learners.dad import DaD
    from dadbench.results.running.runner import run_experiment

    def interrupted(self, *a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(DaD, "fit", interrupted)
    out = tmp_path / "runs"
    with pytest.raises(KeyboardInterrupt):
        run_experiment("pendulum", "dad", trajectories=12, iterations=1, base="linear",
                       out_dir=out, cache=tmp_path / "cache")
    assert not out.exists() or list(out.iterdir()) == []


def test_run_interrupted_while_writing_the_record_leaves_none(tmp_path, monkeypatch):
    from dadbench.results.running.runner import run_experiment

    real = dio.os.replace

    def replace(src, dst):
        if str(dst).endswith(".json") and "runs" in str(dst):
            raise KeyboardInterrupt
        return real(src, dst)

    monkeypatch.setattr(dio.os, "replace", replace)
    out = tmp_path / "runs"
    with pytest.raises(KeyboardInterrupt):
        run_experiment("pendulum", "single-step", trajectories=12, base="linear",
                       out_dir=out, cache=tmp_path / "cache")
    assert not out.exists()  # nothing written, and the folder the run made is removed


# --------------------------------------------------------------------------------------
# a real `dadbench run` process, interrupted
# --------------------------------------------------------------------------------------
#: Long enough to be interrupted mid-fit on a quiet machine: dad's early stopping is
#: switched off (patience = iterations), so every variant runs all 60 iterations.
SLOW_RUN = ["run", "-t", "cartpole", "-l", "dad", "-k", "60", "-n", "60",
            "--base-param", "n_features=300", "--param", "patience=60"]


def _env(tmp_path):
    return dict(os.environ, DADBENCH_CACHE=str(tmp_path / "cache"), OMP_NUM_THREADS="1",
                OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1", MUJOCO_GL="disable",
                PYTHONUNBUFFERED="1")


def _start(args, tmp_path):
    return subprocess.Popen([sys.executable, "-m", "dadbench.cli", *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=_env(tmp_path), preexec_fn=default_sigint)


def _wait_for(proc, text: str, timeout: float = 120.0) -> None:
    """Read stderr until a line contains ``text`` (progress messages go there)."""
    t0 = time.monotonic()
    buf = ""
    while time.monotonic() - t0 < timeout:
        ch = proc.stderr.read(1)
        if not ch:
            raise AssertionError(f"process ended before {text!r}: {buf[-2000:]}")
        buf += ch
        if text in buf:
            return
    raise AssertionError(f"no {text!r} within {timeout} s")


def _assert_complete_or_none(out: Path) -> int:
    """Every visible record parses and is complete; only hidden *.tmp may be partial."""
    if not out.exists():
        return 0
    n = 0
    for p in out.iterdir():
        if p.name.startswith("."):
            assert p.name.endswith(".tmp"), p.name  # an atomic write's temp, never read
            continue
        rec = json.loads(p.read_text())
        assert rec["metrics"]["test"]["nrmse_pct"] >= 0 and rec["config_hash"] in p.name
        n += 1
    return n


def test_sigint_during_a_real_run_exits_130_and_leaves_no_record(tmp_path):
    out = tmp_path / "runs"
    p = _start([*SLOW_RUN, "--out", out], tmp_path)
    try:
        _wait_for(p, "fitting dad")
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        p.kill()
    assert p.returncode == 130, err
    assert "dadbench: interrupted" in err and "Traceback" not in err
    assert _assert_complete_or_none(out) == 0
    assert not out.exists() or list(out.iterdir()) == []  # SIGINT cleans its temp files


def test_sigkill_during_a_real_run_leaves_a_complete_record_or_none(tmp_path, delay=0.5):
    out = tmp_path / "runs"
    p = _start([*SLOW_RUN, "--out", out], tmp_path)
    try:
        _wait_for(p, "fitting dad")
        time.sleep(delay)
        p.kill()
        p.wait(timeout=30)
    finally:
        p.kill()
    assert _assert_complete_or_none(out) == 0
    # the next run finishes, from whatever the killed one left in the cache
    res = subprocess.run([sys.executable, "-m", "dadbench.cli", "run", "-t", "cartpole",
                          "-l", "single-step", "-k", "60", "-b", "linear", "-q", "--out", out],
                         capture_output=True, text=True, env=_env(tmp_path), timeout=120,
                         check=False)
    assert res.returncode == 0, res.stderr
    assert _assert_complete_or_none(out) == 1


def test_sigkill_during_dataset_generation_then_rerun_regenerates(tmp_path):
    """Kill between the npz and its sidecar: the orphan npz is regenerated next time."""
    from dadbench.data import cache_key, generate, load_or_generate, save_dataset
    from dadbench.tasks import get_task

    t = get_task("pendulum")
    ds = generate(t, seed=0, trajectories=12)
    path = tmp_path / "cache" / t.id / f"{cache_key(t, 0, 12)}.npz"
    npz, side = save_dataset(ds, path)
    side.unlink()  # what a SIGKILL between the two atomic writes leaves
    with pytest.warns(UserWarning, match="sidecar .* is missing.*regenerating"):
        again, info = load_or_generate(t, seed=0, trajectories=12, cache=tmp_path / "cache")
    assert info["cache_regenerated"] and again.hash == ds.hash and side.is_file()


# --------------------------------------------------------------------------------------
# static guards over the package source (they also cover modules added later)
# --------------------------------------------------------------------------------------
WRITE_PATTERNS = [
    r"open\([^)]*['\"][wax]b?\+?['\"]",  # open(..., "w" / "wb" / "a" / "x")
    r"\.write_text\(", r"\.write_bytes\(", r"np\.save\(", r"np\.savez", r"\.tofile\(",
    r"\.to_csv\(", r"json\.dump\(", r"shutil\.(copy|copyfile|move)\(",
    r"savefig\((?!buf)", r"\brr\.save\(", r"\.save\(",
]

#: Writes that do not go through dadbench.fileio, each with why it is still atomic.
ALLOWED_WRITES = {
    ("recording.py", r"\.save\("): "rerun streams into a hidden temp file, then os.replace",
    ("mpc_recording.py", r"\.save\("): "rerun streams into a hidden temp file (atomic_path), then os.replace",
    ("html.py", r"\.save\("): "PIL encodes an inlined figure into memory (io.BytesIO), no file",
}

PICKLE_PATTERNS = [
    r"^\s*import (pickle|cPickle|dill|cloudpickle|joblib|shelve|marshal)\b",
    r"^\s*from (pickle|dill|cloudpickle|joblib|shelve|marshal) import",
    r"allow_pickle\s*=\s*True", r"pickle\.loads?\(", r"joblib\.load\(", r"torch\.load\(",
    r"read_pickle\(", r"\beval\(", r"\bexec\(", r"yaml\.load\(",
]


def _sources():
    for p in sorted(PKG.rglob("*.py")):
        yield p, p.read_text(encoding="utf-8").splitlines()


def test_every_write_goes_through_dadbench_fileio():
    bad = []
    for p, lines in _sources():
        if p.name == "fileio.py":
            continue
        for i, line in enumerate(lines, 1):
            code = line.split("#", 1)[0]
            for pat in WRITE_PATTERNS:
                if re.search(pat, code) and (p.name, pat) not in ALLOWED_WRITES:
                    bad.append(f"{p.relative_to(PKG)}:{i}: {line.strip()}")
    assert not bad, ("write through dadbench.fileio (atomic_write_*) instead, or justify the "
                     "exception in ALLOWED_WRITES:\n" + "\n".join(bad))


def test_no_code_from_data_no_pickle_anywhere():
    bad = []
    for p, lines in _sources():
        for i, line in enumerate(lines, 1):
            code = line.split("#", 1)[0]
            if any(re.search(pat, code) for pat in PICKLE_PATTERNS):
                bad.append(f"{p.relative_to(PKG)}:{i}: {line.strip()}")
            if re.search(r"np\.load\(", code) and "allow_pickle=False" not in code:
                bad.append(f"{p.relative_to(PKG)}:{i}: np.load without allow_pickle=False")
    assert not bad, "\n".join(bad)
