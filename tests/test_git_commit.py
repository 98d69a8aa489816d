"""The record's ``git_commit``: ``-dirty`` for changed code, not for rewritten records."""

import shutil
import subprocess

import pytest

from dadbench.results.records import git_commit

pytestmark = pytest.mark.skipif(shutil.which("git") is None, reason="git is not installed")


def _git(root, *args):
    subprocess.run(["git", "-C", str(root), *args], check=True, capture_output=True)


@pytest.fixture
def checkout(tmp_path):
    (tmp_path / "results" / "runs").mkdir(parents=True)
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "code.py").write_text("x = 1\n")
    (tmp_path / "results" / "runs" / "cell.json").write_text("{}\n")
    (tmp_path / "results" / "leaderboard.md").write_text("# board\n")
    _git(tmp_path, "init", "-q")
    _git(tmp_path, "add", ".")
    _git(tmp_path, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "init")
    return tmp_path


def test_clean_checkout_gives_the_head_commit(checkout):
    head = subprocess.run(["git", "-C", str(checkout), "rev-parse", "HEAD"], check=True,
                          capture_output=True, text=True).stdout.strip()
    assert git_commit(checkout) == head
    # asked from a subfolder (the package's own folder, as by default), the same answer
    assert git_commit(checkout / "pkg") == head


def test_a_rewritten_record_does_not_make_the_checkout_dirty(checkout):
    (checkout / "results" / "runs" / "cell.json").write_text('{"control": {}}\n')
    assert not git_commit(checkout / "pkg").endswith("-dirty")


def test_changed_code_makes_it_dirty_from_any_folder(checkout):
    (checkout / "pkg" / "code.py").write_text("x = 2\n")
    assert git_commit(checkout).endswith("-dirty")
    assert git_commit(checkout / "pkg").endswith("-dirty")
    (checkout / "pkg" / "code.py").write_text("x = 1\n")
    assert not git_commit(checkout).endswith("-dirty")
    (checkout / "results" / "leaderboard.md").unlink()  # results/ outside runs/ counts
    assert git_commit(checkout / "pkg").endswith("-dirty")


def test_outside_a_checkout_is_none(tmp_path):
    assert git_commit(tmp_path) is None
