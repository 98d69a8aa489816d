"""``leaderboard.html``: its structure, checked with a parser (no browser)."""

from __future__ import annotations

import base64
import re
from html.parser import HTMLParser
from pathlib import Path

import pytest

from dadbench.results.html import render_html
from dadbench.results.leaderboard import aggregate
from dadbench.results.records import load_records
from dadbench.results.report import write_leaderboard

# the smallest valid PNG: 1 x 1 pixel
PNG = base64.b64decode("iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mNk"
                       "+M9QDwADhgGAWjR9awAAAABJRU5ErkJggg==")


class Page(HTMLParser):
    """Collects what the tests look at: tags with attributes, tables, headings, text."""

    def __init__(self, text: str):
        super().__init__()
        self.tags: list[tuple[str, dict]] = []
        self.tables: list[dict] = []  # {"head": [...], "rows": [[cell text]]}
        self.headings: list[str] = []
        self._cell: list[str] | None = None
        self._heading: list[str] | None = None
        self._row: list[str] | None = None
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append((tag, a))
        if tag == "table":
            self.tables.append({"head": [], "rows": []})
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


def _fake(learner, seed, test, *, task="pendulum-v0"):
    return {
        "config": {"task_id": task, "spec_hash": "x", "learner": learner, "base": "rff",
                   "base_params": {}, "learner_params": {}, "seed": seed, "trajectories": 50},
        "config_hash": f"{learner}{seed}", "created": "2026-01-01T00:00:00+00:00",
        "dataset": {"hash": f"d{seed}"},
        "metrics": {"test": {"nrmse_pct": test, "diverged_fraction": 0.0,
                             "channel_nrmse": {"a": 0.1}},
                    "baseline": {"test": {"nrmse_pct": 9.0}, "source": "itself"},
                    "relative_change": 0.0},
        "timings": {"fit_seconds": 2.0, "wall_seconds": 3.0},
    }


def test_page_from_markdown_sorts_links_records_and_inlines_figures(tmp_path):
    (tmp_path / "figures").mkdir()
    (tmp_path / "figures" / "a.png").write_bytes(PNG)
    (tmp_path / "figures" / "b.png").write_bytes(PNG)
    recs = [_fake("single-step", s, 9.0 + s) for s in (0, 1)] + \
        [_fake("dad", s, 5.0 + s) for s in (0, 1)]
    rows = aggregate(recs)
    md = ("# board\n\n## Results\n\n| task | learner | base | test % |\n|---|---|---|---:|\n"
          "| pendulum-v0 | single-step | rff | 9.5 |\n| pendulum-v0 | dad | rff | 5.5 |\n\n"
          "## A section added later\n\n| x | y |\n|---|---|\n| 1 | 2 |\n\n"
          "## Figures\n\n- [fig a](figures/a.png)\n- [fig b](figures/b.png)\n\n"
          "![fig a](figures/a.png)\n")
    text = render_html(md, rows, recs, out_dir=tmp_path)
    page = Page(text)
    assert "A section added later" in page.headings  # sections come from the Markdown
    results, later = page.tables[0], page.tables[1]
    assert results["head"] == ["task", "learner", "base", "test %", "records"]
    assert later["head"] == ["x", "y"]  # names no leaderboard row: no records column
    # each row's records: a link to an anchor that exists, holding one <details> per seed
    ids = set(page.attrs("div", "id")) | {a for t, x in page.tags for k, a in x.items()
                                           if k == "id"}
    links = [h for h in page.attrs("a", "href") if h.startswith("#rec-")]
    assert len(links) == 2 and all(h[1:] in ids for h in links)
    assert sum(t == "details" for t, _ in page.tags) == 4
    # figures: base64 inline, each file once; the links jump to them; nothing external
    srcs = page.attrs("img", "src")
    assert len(srcs) == 2 and all(s.startswith("data:image/png;base64,") for s in srcs)
    figs = {h[1:] for h in page.attrs("a", "href") if h.startswith("#fig-")}
    assert len(figs) == 2 and figs <= ids
    assert not [u for u in page.attrs("a", "href") + srcs + page.attrs("script", "src")
                if re.match(r"https?:", u)]
    assert "addEventListener('click'" in text  # the headings sort their table


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    from dadbench.results.sweep import Grid, plan, run_sweep

    out = tmp_path_factory.mktemp("runs")
    cells = plan(Grid(tasks=["pendulum"], learners=["single-step", "dad"], bases=["linear"],
                      seeds=[0, 1], trajectories=12, iterations=1))
    assert run_sweep(cells, out_dir=out, jobs=1).done == 4
    return out


def test_leaderboard_writes_the_page_beside_the_markdown(runs, tmp_path):
    res = write_leaderboard(runs, tmp_path, command="dadbench leaderboard", figures=False)
    html_path = res["html"]
    assert html_path == tmp_path / "leaderboard.html"
    page = Page(html_path.read_text())
    md = res["markdown"].read_text()
    for h in re.findall(r"^## (.+)$", md, flags=re.M):  # every Markdown section is there
        assert h.replace("`", "") in page.headings, h
    assert "Run records" in page.headings
    # the records: one <details> per record, each linking its file, relative to the page
    assert sum(t == "details" for t, _ in page.tags) == 4
    files = [h for h in page.attrs("a", "href") if h.endswith(".json")]
    assert len(files) == 4
    assert {Path(f).name for f in files} == {Path(r["path"]).name for r in load_records(runs)}
    assert all((tmp_path / f).resolve().is_file() for f in files)
    # sortable tables: every table has a heading row, and the page carries the sorter
    assert page.tables and all(t["head"] for t in page.tables)
    assert "<script>" in html_path.read_text()  # (figure inlining: the test above)


def test_inlined_figures_are_compact_palette_pngs_of_the_same_picture(tmp_path):
    """The page inlines each figure as a palette PNG: same size in pixels, fewer bytes,
    and close to the original colours (plots are a few flat colours)."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from PIL import Image

    from dadbench.results.html import _compact_png

    fig, ax = plt.subplots(figsize=(6, 3))
    ax.plot(np.sin(np.linspace(0, 6, 200)), label="a")
    ax.fill_between(range(200), -0.5, 0.5, alpha=0.2)
    ax.legend()
    src = tmp_path / "f.png"
    fig.savefig(src)
    plt.close(fig)
    small = _compact_png(src)
    assert len(small) < src.stat().st_size
    a = np.asarray(Image.open(src).convert("RGB"), dtype=float)
    b = np.asarray(Image.open(io.BytesIO(small)).convert("RGB"), dtype=float)
    assert a.shape == b.shape
    assert np.abs(a - b).mean() < 2.0  # mean error in 0..255 levels
