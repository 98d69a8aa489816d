"""``leaderboard.html``: its structure, checked with a parser (no browser; the check in
Chromium is ``tools/leaderboard_screenshot.py --check``, docs/leaderboard-page.md)."""

from __future__ import annotations

import base64
import json
import re
from html.parser import HTMLParser
from pathlib import Path

import pytest

from dadbench.results.records import load_records
from dadbench.results.reporting.html import render_html
from dadbench.results.reporting.leaderboard import leaderboard_rows
from dadbench.results.reporting.report import board_blocks, write_leaderboard

PROV = {"command": "x", "generated": "now", "git_commit": "c", "records": 4, "runs_dir": "r",
        "record_commits": [], "record_machines": [], "machine": "m", "versions": {}}
MAX_BYTES = 500_000

# the smallest valid PNG: 1 x 1 pixel
PNG = base64.b64decode("iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mNk"
                       "+M9QDwADhgGAWjR9awAAAABJRU5ErkJggg==")


class Page(HTMLParser):
    """Collects what the tests look at: tags with attributes, tables, headings, text."""

    def __init__(self, text: str):
        super().__init__()
        self.tags: list[tuple[str, dict]] = []
        self.tables: list[dict] = []  # {"head": [...], "rows": [[cell text]], "attrs": {}}
        self.headings: list[str] = []
        self._cell: list[str] | None = None
        self._heading: list[str] | None = None
        self._row: list[str] | None = None
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append((tag, a))
        if tag == "table":
            self.tables.append({"head": [], "rows": [], "attrs": a})
        elif tag == "tr":
            self._row = []
        elif tag in ("td", "th"):
            self._cell = []
        elif tag in ("h1", "h2", "h3"):
            self._heading = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        elif tag == "tr" and self._row is not None:
            t = self.tables[-1]
            (t["rows"] if t["head"] else t["head"]).extend([self._row] if t["head"] else
                                                            self._row)
            self._row = None
        elif tag in ("h1", "h2", "h3") and self._heading is not None:
            self.headings.append("".join(self._heading).strip())
            self._heading = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)
        if self._heading is not None:
            self._heading.append(data)

    def attrs(self, tag: str, name: str) -> list[str]:
        return [a[name] for t, a in self.tags if t == tag and name in a]


def _fake(learner, seed, test, *, task="pendulum-v0", base="rff"):
    return {
        "config": {"task_id": task, "spec_hash": "x", "learner": learner, "base": base,
                   "base_params": {}, "learner_params": {}, "seed": seed, "trajectories": 50},
        "config_hash": f"{learner}{seed}", "created": "2026-01-01T00:00:00+00:00",
        "dataset": {"hash": f"d{seed}"},
        "metrics": {"test": {"nrmse_pct": test, "diverged_fraction": 0.0,
                             "channel_nrmse": {"a": 0.1}},
                    "baseline": {"test": {"nrmse_pct": 9.0}, "source": "itself"},
                    "relative_change": 0.0},
        "timings": {"fit_seconds": 2.0, "wall_seconds": 3.0},
    }


def _board(tmp_path):
    """Fake records written as files under runs/, two tasks, figures as files."""
    runs = tmp_path / "runs"
    runs.mkdir()
    recs = []
    for task in ("pendulum-v0", "cartpole-v0"):
        for s in (0, 1, 2):
            for lrn, err in (("single-step", 9.0 + s), ("dad", 5.0 + 0.5 * s),
                             ("lagged-error", 5.2 + 0.4 * s)):
                r = _fake(lrn, s, err, task=task)
                r["path"] = str(runs / f"{task}__{lrn}__{s}.json")
                Path(r["path"]).write_text(json.dumps(r))
                recs.append(r)
    (tmp_path / "figures").mkdir()
    figs = []
    for task in ("pendulum-v0", "cartpole-v0"):
        for kind in ("dad_iterations", "horizon"):
            (tmp_path / "figures" / f"{task}_{kind}.png").write_bytes(PNG)
            figs.append({"kind": kind, "task": task, "caption": f"{task} {kind}",
                         "href": f"figures/{task}_{kind}.png"})
    rows = leaderboard_rows(recs)
    return rows, board_blocks(rows, PROV, figures=figs, records=recs)


def test_page_is_built_from_the_rows_with_links_filters_and_no_embedded_images(tmp_path):
    rows, blocks = _board(tmp_path)
    text = render_html(blocks, rows, out_dir=tmp_path)
    page = Page(text)
    assert len(text.encode()) < MAX_BYTES and "data:image" not in text
    assert max(len(ln) for ln in text.splitlines()) < 2000
    # the overview comes first: one matrix, tasks as columns, learner x base as rows
    assert page.headings[:3] == ["dadbench leaderboard", "Overview",
                                 "Paper dynamics (autonomous)"]
    matrix = next(t for t in page.tables if t["attrs"].get("class") == "matrix")
    assert matrix["head"] == ["entry", "cartpole-v0", "pendulum-v0"]
    assert [r[0] for r in matrix["rows"]] == ["single-step (rff)", "dad (rff)",
                                              "lagged-error (rff)"]
    assert matrix["rows"][1][2].startswith("5.50 ± ") and "#1" in matrix["rows"][1][2]
    # the best and its ties are marked; every matrix cell links to an entry that exists
    ids = {a["id"] for _, a in page.tags if "id" in a}
    marks = [a.get("class", "") for t, a in page.tags if t == "td"]
    assert any("best" in m for m in marks) and any("tie" in m for m in marks)
    cell_links = [h for h in page.attrs("a", "href") if h.startswith("#row-")]
    assert len(cell_links) >= len(rows) and all(h[1:] in ids for h in cell_links)
    # every per-seed value links its record, relative to the page, and the file exists
    files = [h for h in page.attrs("a", "href") if h.endswith(".json")]
    assert len(files) == 18
    assert all(not Path(f).is_absolute() and (tmp_path / f).is_file() for f in files)
    # figures: relative links to the files, which exist; nothing external
    srcs = page.attrs("img", "src")
    assert srcs and all(s.startswith("figures/") and (tmp_path / s).is_file() for s in srcs)
    pngs = [h for h in page.attrs("a", "href") if h.endswith(".png")]
    assert len(set(pngs)) == 4 and all((tmp_path / h).is_file() for h in pngs)
    assert not [u for u in page.attrs("a", "href") + srcs + page.attrs("script", "src")
                if re.match(r"https?:|//", u)]
    # filters: a menu for task, learner and base, holding the rows' values
    selects = page.attrs("select", "name")
    assert selects == ["task", "learner", "base"]
    values = set(page.attrs("option", "value"))
    assert {"pendulum-v0", "cartpole-v0", "dad", "lagged-error", "rff"} <= values
    rows_tagged = [a for t, a in page.tags if t == "tr" and "data-learner" in a]
    assert {a["data-learner"] for a in rows_tagged} == {"single-step", "dad", "lagged-error"}
    assert {a.get("data-task") for t, a in page.tags if t == "th" and "data-task" in a} == {
        "pendulum-v0", "cartpole-v0"}
    assert "addEventListener('click'" in text and "applyFilters" in text


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    from dadbench.results.grids import Grid
    from dadbench.results.running.sweep import plan, run_sweep

    out = tmp_path_factory.mktemp("runs")
    cells = plan(Grid(tasks=["pendulum"], learners=["single-step", "dad"], bases=["linear"],
                      seeds=[0, 1], trajectories=12, iterations=1))
    assert run_sweep(cells, out_dir=out, jobs=1).done == 4
    return out


def test_leaderboard_writes_the_page_beside_the_markdown(runs, tmp_path):
    res = write_leaderboard(runs, tmp_path / "lb", command="dadbench leaderboard",
                            figures=False)
    html_path = res["html"]
    assert html_path == tmp_path / "lb" / "leaderboard.html"
    text = html_path.read_text()
    page = Page(text)
    md = res["markdown"].read_text()
    for h in re.findall(r"^## (.+)$", md, flags=re.M):  # every Markdown section is there
        assert h.replace("`", "") in page.headings, h
    assert len(text.encode()) < MAX_BYTES and "data:image" not in text
    # the records: every seed's value links its file, relative to the page
    files = [h for h in page.attrs("a", "href") if h.endswith(".json")]
    assert {Path(f).name for f in files} == {Path(r["path"]).name for r in load_records(runs)}
    assert all((html_path.parent / f).resolve().is_file() for f in files)
    # sortable tables: every table has a heading row, and the page carries the sorter
    assert page.tables and all(t["head"] for t in page.tables)
    assert "<script>" in text
