"""``dadbench list`` (issue 31): the cached listing equals the built one, a hit imports no
heavy library, and ``--task FILE`` generates data only with ``--hash``."""

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
from _cli_helper import run_cli
from test_bad_input import GOOD_TOML

from dadbench.learners import ENTRY_POINT_GROUP
from dadbench.results.reporting import catalogue as cg

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("mujoco", "sklearn", "scipy", "matplotlib", "gymnasium", "dm_control", "torch",
         "rerun", "dadbench.tasks", "dadbench.learners", "dadbench.model")

#: The bad-input catalogue's self-contained pendulum task (its description says so).
PROBE = GOOD_TOML
#: the same task with no start range: loading it warns that every trajectory is the same
SAME = PROBE.replace('id = "probe-v0"', 'id = "same-v0"').replace(
    "qpos = { hinge = [-3.0, 3.0] }\nqvel = { hinge = [-1.0, 1.0] }\n", "")


@pytest.fixture
def folder(tmp_path, monkeypatch):
    """An extra task folder (``DADBENCH_TASKS``) holding one task that warns."""
    d = tmp_path / "mytasks"
    d.mkdir()
    (d / "same.toml").write_text(SAME)
    monkeypatch.setenv("DADBENCH_TASKS", str(d))
    return d


def _listed(**kw):
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        cat = cg.catalogue(**kw)
    return cat, [str(w.message) for w in got]


def test_cached_listing_equals_the_built_one(folder):
    """A miss builds and keeps the listing, a hit reads it: the same catalogue and the same
    warnings as building it without the cache."""
    plain = _listed(use_cache=False)
    assert "same-v0" in plain[0]["tasks"] and "dad" in plain[0]["learners"]
    assert any("every trajectory is the same" in w for w in plain[1])
    kept = cg.cache_dir() / "listing" / f"{cg.listing_key()}.json"
    assert not kept.exists()
    assert _listed() == plain  # miss: built, then kept
    assert kept.is_file()
    assert _listed() == plain  # hit
    assert json.loads(kept.read_text())["catalogue"] == plain[0]


def test_a_changed_task_file_changes_the_key(folder):
    key = cg.listing_key()
    assert cg.listing_key() == key
    cg.catalogue()
    (folder / "same.toml").write_text(SAME.replace("bad-input catalogue", "edited listing"))
    assert cg.listing_key() != key
    assert cg.catalogue()["tasks"]["same-v0"]["description"] == "pendulum copy for the edited listing"
    (folder / "probe.toml").write_text(PROBE)  # a new file in a task folder
    assert "probe-v0" in cg.catalogue()["tasks"]


def test_an_invalid_task_file_is_not_kept(folder):
    (folder / "bad.toml").write_text(PROBE.replace("probe-v0", "bad-v0").replace(
        'joint = "hinge"', 'joint = "nope"'))
    cat = cg.catalogue()
    assert cat["tasks"]["bad-v0"]["description"].startswith("(invalid: ")
    assert not list((cg.cache_dir() / "listing").glob("*.json"))


def test_the_plugin_groups_are_the_learners_group():
    assert cg.PLUGIN_GROUPS == (ENTRY_POINT_GROUP,)


def test_list_from_the_cache_imports_no_heavy_library(tmp_path, monkeypatch):
    """The listing built here, then ``dadbench list`` in a fresh interpreter: it prints the
    same text and imports none of mujoco, scikit-learn, scipy, matplotlib, ..."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("DADBENCH_TASKS", raising=False)
    built = cg.format_catalogue(cg.catalogue())  # a miss: built and kept
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "disable"}
    got = subprocess.run([sys.executable, "-X", "importtime", "-m", "dadbench.cli", "list"],
                         env=env, cwd=tmp_path, capture_output=True, text=True, check=True)
    assert got.stdout == built + "\n" and "pendulum-v0" in got.stdout
    imported = {ln.rsplit("|", 1)[-1].strip() for ln in got.stderr.splitlines()
                if ln.startswith("import time:")}
    assert "dadbench.results.reporting.catalogue" in imported  # the probe sees the imports
    assert not [m for m in imported if m.split(".")[0] in HEAVY or m.startswith(HEAVY)]


def test_list_task_file_generates_only_with_hash(tmp_path, monkeypatch, capsys):
    """``list --task FILE`` prints the spec without generating; ``--hash`` generates the
    seed-0 dataset and prints its split sizes and hash."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("DADBENCH_CACHE", str(cache))
    p = tmp_path / "probe.toml"
    p.write_text(PROBE)
    code, out, err = run_cli(["list", "--task", p], capsys)
    assert code == 0, err
    from dadbench.tasks import load_task

    spec_hash = load_task(p).spec_hash
    assert f"sampling: dt 0.1 s, 12 trajectories x 10 steps; spec hash {spec_hash}" in out
    assert "dataset hash" not in out
    assert not [f for f in cache.rglob("*") if f.is_file() and "listing" not in f.parts]
    code, out, err = run_cli(["list", "--task", p, "--hash", "--json"], capsys)
    assert code == 0, err
    got = json.loads(out)["tasks"]["probe-v0"]
    assert got["spec_hash"] == spec_hash and Path(got["dataset_cache_path"]).is_file()
    assert sum(got["splits"].values()) == 12


def test_hash_without_a_task_file_is_a_usage_error(capsys):
    code, out, err = run_cli(["list", "--hash"], capsys)
    assert code == 2 and "--hash needs --task" in err and len(err.strip().splitlines()) == 1


def test_an_unwritable_cache_folder_still_lists(tmp_path, monkeypatch):
    """The kept listing is an optimisation: a cache folder that cannot be written (here a
    plain file in its place) costs the build, never the command."""
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("x")
    monkeypatch.setenv("DADBENCH_CACHE", str(blocker / "cache"))
    cat, _ = _listed()
    assert "pendulum-v0" in cat["tasks"] and blocker.read_text() == "x"
