"""Sphinx configuration of the dadbench docs (Markdown pages through MyST, the API from
the docstrings through autodoc + napoleon).

Build, as CI does (a warning fails it: a broken link, a page missing from every toctree,
a docstring that does not parse)::

    pip install -c constraints.txt ".[docs]"
    sphinx-build -W --keep-going -b html docs docs/_build/html

The leaderboard page includes ``results/leaderboard.md`` at build time (docs/leaderboard.md);
nothing generated is copied into docs/. This module imports no Sphinx at module level, so
``tests/test_docs.py`` can read :data:`OPTIONAL_PAGES` without Sphinx installed.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))  # autodoc imports this checkout's dadbench

_version = re.search(r'__version__ = "([^"]+)"', (ROOT / "dadbench" / "_version.py").read_text())

project = "dadbench"
author = "dadbench developers"
copyright = "dadbench developers"  # noqa: A001 - Sphinx's name
release = version = _version.group(1) if _version else "0"

extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.napoleon"]
source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build"]

#: Pages listed in the index's toctree only when their file exists at build time
#: (written by other work in progress); the marker line below in index.md is replaced.
OPTIONAL_PAGES = ("multistep_nn", "measured")
OPTIONAL_MARKER = "<!-- optional pages -->"

myst_heading_anchors = 4  # [text](page.md#a-heading) links, checked by the build (4: the
#                           leaderboard's ### headings sit one level down in its page)
myst_enable_extensions = ["colon_fence"]

autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {
    "members": True,
    "show-inheritance": True,
    # scikit-learn's metadata-routing methods, made per class; their docstrings cite
    # scikit-learn's own glossary, which is not in these docs
    "exclude-members": "set_fit_request,set_predict_request,set_score_request,"
                       "set_partial_fit_request,set_transform_request",
}
napoleon_numpy_docstring = True
napoleon_google_docstring = False

html_theme = "furo"
html_title = f"dadbench {release}"
html_static_path: list[str] = []


#: Generated files included into a page: their relative links and images are rewritten
#: from their own folder to docs/, so that the build checks (and copies) what they point at.
INCLUDED = (ROOT / "results" / "leaderboard.md",)
_LINK = re.compile(r"(\]\()([^)\s]+)(\))")
_REMOTE = re.compile(r"^([a-z][a-z0-9+.-]*:|#|/)", re.I)


def rebase_links(text: str, source_dir: Path, docs_dir: Path = DOCS) -> str:
    """``[t](x)`` / ``![t](x)`` in a file of ``source_dir``, written for a page in
    ``docs_dir``: relative targets are rebased, URLs, anchors and absolute paths kept."""
    import os

    def fix(m: re.Match) -> str:
        target = m.group(2)
        if _REMOTE.match(target):
            return m.group(0)
        path, sep, anchor = target.partition("#")
        rebased = Path(os.path.relpath(source_dir / path, docs_dir)).as_posix()
        return f"{m.group(1)}{rebased}{sep}{anchor}{m.group(3)}"

    return _LINK.sub(fix, text)


def _rebase_included(app, relative_path, parent_docname, content):
    path = (DOCS / relative_path).resolve()
    if path in {p.resolve() for p in INCLUDED}:
        content[0] = rebase_links(content[0], path.parent)


def _optional_pages(app, docname, source):
    if docname == root_doc:
        found = [p for p in OPTIONAL_PAGES if (DOCS / f"{p}.md").exists()]
        source[0] = source[0].replace(OPTIONAL_MARKER, "\n".join(found))


def setup(app):
    app.connect("source-read", _optional_pages)
    app.connect("include-read", _rebase_included)
    return {"parallel_read_safe": True}
