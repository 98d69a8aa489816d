"""The docs site and the README, checked without Sphinx (CI's strict ``sphinx-build -W``
checks the rest): no page in docs/ is left out of every table of contents, every listed
page and every link between pages exists, and the README's commands are the ones CI runs."""

from __future__ import annotations

import json
import re
import runpy
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
CONF = runpy.run_path(str(DOCS / "conf.py"))
TOCTREE = re.compile(r"^```\{toctree\}\n(.*?)^```", re.M | re.S)
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def prose(text: str) -> str:
    """``text`` without fenced blocks and code spans, where a link is only an example."""
    return re.sub(r"`[^`\n]*`", "", re.sub(r"^```.*?^```", "", text, flags=re.M | re.S))


def pages() -> set[str]:
    return {p.stem for p in DOCS.glob("*.md")}


def toctree_entries(text: str) -> list[str]:
    """The page names of every ``{toctree}`` fence (options and blank lines skipped)."""
    out = []
    for body in TOCTREE.findall(text):
        out += [ln.strip() for ln in body.splitlines()
                if ln.strip() and not ln.strip().startswith(":")]
    return out


def listed() -> list[str]:
    return [e for p in DOCS.glob("*.md") for e in toctree_entries(p.read_text())]


def test_toctree_parser_reads_entries_not_options():
    text = "x\n```{toctree}\n:caption: A\n:maxdepth: 2\n\nquickstart\ntasks\n```\n"
    assert toctree_entries(text) == ["quickstart", "tasks"]
    assert toctree_entries("no fence here\n") == []


def test_every_page_in_docs_is_in_a_toctree():
    entries = set(listed()) | set(CONF["OPTIONAL_PAGES"])
    orphans = pages() - entries - {CONF["root_doc"]}
    assert not orphans, f"docs pages in no toctree of docs/index.md: {sorted(orphans)}"


def test_every_toctree_entry_is_a_page_or_the_optional_marker():
    missing = [e for e in listed() if e != CONF["OPTIONAL_MARKER"] and e not in pages()]
    assert not missing, f"toctree entries without a docs/<name>.md: {missing}"
    assert listed().count(CONF["OPTIONAL_MARKER"]) == 1
    dupes = {e for e in listed() if listed().count(e) > 1}
    assert not dupes, f"pages listed twice: {dupes}"


def test_optional_pages_are_listed_only_when_their_file_exists(tmp_path, monkeypatch):
    conf = runpy.run_path(str(DOCS / "conf.py"))
    (tmp_path / "measured.md").write_text("# Measured\n")
    # the hook reads DOCS from its module globals: point them at a folder with one page
    monkeypatch.setitem(conf["_optional_pages"].__globals__, "DOCS", tmp_path)
    src = [f"```{{toctree}}\nabout\n{conf['OPTIONAL_MARKER']}\n```\n"]
    conf["_optional_pages"](None, "index", src)
    assert toctree_entries(src[0]) == ["about", "measured"]
    other = [conf["OPTIONAL_MARKER"]]
    conf["_optional_pages"](None, "api", other)  # only the root page is rewritten
    assert other == [conf["OPTIONAL_MARKER"]]


@pytest.mark.parametrize("page", sorted(pages()))
def test_links_between_pages_point_at_files(page):
    text = (DOCS / f"{page}.md").read_text()
    for target in LINK.findall(prose(text)):
        if re.match(r"^([a-z]+:|#)", target):
            continue
        path = target.split("#", 1)[0]
        assert (DOCS / path).exists(), f"docs/{page}.md links to missing {path}"


def test_rebase_links_moves_relative_targets_and_keeps_the_rest():
    rebase = CONF["rebase_links"]
    text = ("![fig](figures/a.png) [rec](runs/x.json#k) [web](https://e.org/a) "
            "[here](#results) [abs](/abs.md) [ok]( not a link")
    out = rebase(text, ROOT / "results", DOCS)
    assert "![fig](../results/figures/a.png)" in out
    assert "[rec](../results/runs/x.json#k)" in out
    assert "[web](https://e.org/a)" in out and "[here](#results)" in out
    assert "[abs](/abs.md)" in out and "[ok]( not a link" in out


def test_the_leaderboard_page_includes_the_generated_file():
    text = (DOCS / "leaderboard.md").read_text()
    (inc,) = re.findall(r"```\{include\} (\S+)", text)
    assert (DOCS / inc).resolve() in {p.resolve() for p in CONF["INCLUDED"]}
    assert (DOCS / inc).exists()


README = (ROOT / "README.md").read_text()


def test_readme_is_short_and_keeps_the_generated_block():
    assert len(README.splitlines()) <= 200
    assert README.count("<!-- headline:begin -->") == 1
    assert README.count("<!-- headline:end -->") == 1


def test_readme_quickstart_commands_are_what_ci_runs():
    (block,) = re.findall(r"## Quickstart.*?```bash\n(.*?)```", README, flags=re.S)
    install, test = block.strip().splitlines()
    assert install.startswith("pip install -c constraints.txt . && dadbench run")
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert test in ci, f"README's test command {test!r} is not a line of .ci/run"


def test_readme_links_point_at_files():
    for target in LINK.findall(prose(README)):
        if re.match(r"^([a-z]+:|#)", target):
            continue
        path = target.split("#", 1)[0]
        assert (ROOT / path).exists(), f"README links to missing {path}"


# -- docstrings: numpydoc, enforced by ruff's pydocstyle rules -------------------------
def ruff_executable() -> str | None:
    """The ruff of this environment (the test extra installs it), or one on PATH."""
    here = Path(sys.executable).with_name("ruff")
    return str(here) if here.is_file() else shutil.which("ruff")


def docstring_offenders(paths: list[str]) -> list[str]:
    """``path:line: CODE message`` of every ``D`` finding of ruff under the project's
    configuration (pyproject: the numpy convention, its ignores and per-file ignores)."""
    ruff = ruff_executable()
    if ruff is None:
        pytest.skip("ruff is not installed (pip install '.[test]')")
    out = subprocess.run([ruff, "check", "--no-cache", "--exit-zero", "--output-format", "json",
                          "--config", str(ROOT / "pyproject.toml"), *paths], cwd=ROOT,
                         capture_output=True, text=True, check=True)
    found = json.loads(out.stdout or "[]")
    return [f"{f['filename']}:{f['location']['row']}: {f['code']} {f['message']}"
            for f in found if (f["code"] or "").startswith("D")]


def test_pyproject_turns_numpydoc_docstring_rules_on():
    lint = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["ruff"]["lint"]
    assert "D" in lint["select"] and "D417" in lint["select"]
    assert lint["pydocstyle"]["convention"] == "numpy"


def test_docstring_check_reports_a_non_numpydoc_docstring(tmp_path):
    bad = tmp_path / "probe.py"
    bad.write_text('"""Probe."""\n\n\ndef f(x):\n    """Summary\n    over two lines.\n    """\n'
                   '\n\ndef g(y):\n    return y\n'
                   '\n\ndef h(a, b):\n    """Do h.\n\n    Parameters\n    ----------\n'
                   '    a : int\n        A.\n    """\n')
    codes = {line.split()[1] for line in docstring_offenders([str(bad)])}
    # a two-line summary; no docstring; a Parameters section without b
    assert {"D205", "D103", "D417"} <= codes


def test_package_docstrings_are_numpydoc():
    offenders = docstring_offenders(["dadbench"])
    assert not offenders, ("docstrings that break the numpydoc rules (ruff D; fix them, "
                           "see pyproject's [tool.ruff.lint]):\n" + "\n".join(offenders))
