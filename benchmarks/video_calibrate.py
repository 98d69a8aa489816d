"""Calibrate a video task's drive with the single-step learner only (never DaD).

Each variant is a ``;``-separated list of ``dotted.key=JSON`` overrides of the task file
(``drive.0.std=[1,1,0.5]``, ``drive.0.tau=3``, ``frames.keep=3``, ``episodes.count=10``).
For each it generates the dataset, fits the tuned single-step RFF baseline and prints
its test normalized error (the paper's metric on the PCA coefficients):

    python -m benchmarks.video_calibrate flag "" "drive.0.tau=3" "drive.0.std=[1,1,0.3]"

The chosen values and the measured errors go into the task file's comments.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
import tomllib
from pathlib import Path

from benchmarks.calibrate import dump_toml
from dadbench.data.generate import generate
from dadbench.learners import make_learner
from dadbench.model.metrics import evaluate
from dadbench.tasks import get_task, resolve_task_id


def apply(raw: dict, variant: str) -> dict:
    """A copy of the parsed task file ``raw`` with ``variant``'s ``dotted.key=JSON``
    overrides (``;``-separated) applied; a list is indexed by a number (``drive.0.std``)."""
    r = json.loads(json.dumps(raw))
    for item in filter(None, (s.strip() for s in variant.split(";"))):
        key, _, val = item.partition("=")
        *path, last = key.split(".")
        node = r
        for p in path:
            node = node[int(p)] if isinstance(node, list) else node.setdefault(p, {})
        node[int(last) if isinstance(node, list) else last] = json.loads(val)
    return r


def write_variant(task: str, variant: str, path: str | Path, *, id: str | None = None) -> Path:
    """Write task ``task``'s file (a name, id or path) with ``variant``'s overrides
    (:func:`apply`) to ``path``, its model named by an absolute path so that the file
    loads from any folder; ``id`` replaces the task id. Returns ``path``."""
    src = resolve_task_id(task)
    raw = tomllib.loads(src.read_text())
    raw["model"] = str((src.parent.parent / "models" / raw["model"]).resolve())
    if id is not None:
        raw["id"] = id
    path = Path(path)
    path.write_text(dump_toml(apply(raw, variant)))
    return path


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("task")
    ap.add_argument("variants", nargs="*", default=[""])
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    print("variant\tSS_test_nrmse_pct\tpixel_var_explained\tgen_s")
    for v in a.variants or [""]:
        with tempfile.TemporaryDirectory() as tmp:
            task = get_task(str(write_variant(a.task, v, Path(tmp) / "variant.toml")))
            t0 = time.perf_counter()
            ds = generate(task, seed=a.seed)
            gen = time.perf_counter() - t0
        ss = make_learner("single-step", random_state=a.seed).fit(ds.part("train"),
                                                                  ds.part("val"))
        ev = evaluate(ss, ds.part("test", clean=True))
        print(f"{v or '(as in the file)'}\t{ev['nrmse_pct']:.2f}\t"
              f"{ds.meta['explained_variance']:.3f}\t{gen:.0f}", flush=True)


if __name__ == "__main__":
    main()
