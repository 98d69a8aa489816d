"""``leaderboard.html``: the leaderboard as one web page, from the Markdown's blocks and rows.

The blocks and typed rows are the Markdown's
(:func:`dadbench.results.reporting.report.board_blocks`):

* filters by task, learner and base (three menus; a hidden task also hides its column in
  the overview and its sections below);
* every table sorts by a click on a column heading (numbers as numbers, ``—`` last);
* every overview cell links to its entry's line in the results per task, and there every
  seed's value links to its run record (relative to the page: ``runs/<file>.json``
  beside ``results/leaderboard.html``);
* figures are linked files (``figures/*.png``, relative), never embedded.

A few lines of inline JavaScript, no external file: nothing is fetched, the page works
offline.
"""

from __future__ import annotations

import html
import os
import re
from pathlib import Path

from dadbench.errors import DadbenchError
from dadbench.fileio import atomic_write_text
from dadbench.results.reporting.doc import (
    Block,
    Bullets,
    Cell,
    Figure,
    Heading,
    Links,
    Para,
    Table,
    TRow,
)
from dadbench.results.reporting.rows import Row

__all__ = ["render_html", "write_html"]

_STYLE = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;max-width:1500px;
margin:1.2em auto;padding:0 1em;color:#1b1f24;line-height:1.4}
h1{margin:.2em 0}h2{border-bottom:1px solid #d0d7de;padding-bottom:.2em;margin-top:1.5em}
nav a{margin-right:.8em}#filters{position:sticky;top:0;background:#fff;padding:.4em 0;
border-bottom:1px solid #d0d7de;z-index:2}#filters select{margin-right:1em}
table{border-collapse:collapse;margin:.6em 0;font-size:.86em}
th,td{border:1px solid #d0d7de;padding:.22em .5em;vertical-align:top}
th{background:#f6f8fa;cursor:pointer;user-select:none;white-space:nowrap}
th.asc::after{content:" \\25B2"}th.desc::after{content:" \\25BC"}
td.r{text-align:right;white-space:nowrap}td.c{text-align:center}
tbody tr:nth-child(even){background:#fafbfc}tbody tr:hover{background:#eef4ff}
td.best{font-weight:700;background:#dafbe1}td.tie{background:#eefcf0;font-style:italic}
table.matrix td:first-child{white-space:nowrap}td a{color:inherit}
code{background:#f6f8fa;padding:0 .25em;border-radius:3px}
figure{display:inline-block;margin:.5em;vertical-align:top;max-width:46%}
figure img{max-width:100%;border:1px solid #d0d7de}figcaption{font-size:.85em}
.note{font-weight:400;font-style:normal;color:#57606a}.seeds a{margin-right:.5em;white-space:nowrap}
"""

_SCRIPT = """
function val(td){const v=td.getAttribute('data-v');if(v!==null&&v!=='')return parseFloat(v);
const m=td.textContent.trim().match(/^[+-]?\\d+(\\.\\d+)?/);return m?parseFloat(m[0]):null}
document.querySelectorAll('table').forEach(function(table){
 const head=table.tHead;if(!head)return;
 Array.from(head.rows[0].cells).forEach(function(th,col){
  th.addEventListener('click',function(){
   const body=table.tBodies[0];const rows=Array.from(body.rows);
   const asc=!th.classList.contains('asc');
   Array.from(head.rows[0].cells).forEach(c=>c.classList.remove('asc','desc'));
   th.classList.add(asc?'asc':'desc');
   rows.sort(function(a,b){const x=val(a.cells[col]),y=val(b.cells[col]);let r;
    if(x!==null&&y!==null)r=x-y;else if(x!==null)return -1;else if(y!==null)return 1;
    else r=a.cells[col].textContent.localeCompare(b.cells[col].textContent);
    return asc?r:-r});
   rows.forEach(r=>body.appendChild(r));});});});
function applyFilters(){
 const f={};document.querySelectorAll('#filters select').forEach(s=>f[s.name]=s.value);
 const ok=(el,k)=>!f[k]||!el.hasAttribute('data-'+k)||el.getAttribute('data-'+k)===f[k];
 document.querySelectorAll('tbody tr').forEach(tr=>{
  tr.hidden=!(ok(tr,'task')&&ok(tr,'learner')&&ok(tr,'base'));});
 document.querySelectorAll('th[data-task],td[data-task]').forEach(c=>{
  c.hidden=!ok(c,'task');});
 document.querySelectorAll('.sec[data-task]').forEach(s=>{s.hidden=!ok(s,'task');});
 document.querySelectorAll('table').forEach(t=>{const b=t.tBodies[0];
  t.hidden=!!b&&b.rows.length>0&&!Array.from(b.rows).some(r=>!r.hidden);});}
document.querySelectorAll('#filters select').forEach(s=>s.addEventListener('change',
 applyFilters));
document.getElementById('clear').addEventListener('click',function(){
 document.querySelectorAll('#filters select').forEach(s=>s.value='');applyFilters();});
"""


def _inline(text: str) -> str:
    """Escape ``text``; `code` and *emphasis* become tags (the Markdown's only markup)."""
    t = html.escape(text, quote=False)
    t = re.sub(r"`([^`]+)`", r"<code>\1</code>", t)
    t = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", t)
    return re.sub(r"(?<![\w*])\*([^*\s][^*]*)\*(?![\w*])", r"<em>\1</em>", t)


def _attr(**kw) -> str:
    return "".join(f' {k.rstrip("_").replace("_", "-")}="{html.escape(str(v))}"'
                   for k, v in kw.items() if v not in (None, ""))


class _Page:
    def __init__(self, out_dir: Path):
        self.out_dir = out_dir.resolve()

    def record(self, path: str) -> str:
        """A record file's path (as loaded), relative to the page's folder."""
        return Path(os.path.relpath(Path(path).resolve(), self.out_dir)).as_posix()

    def cell(self, c: Cell, align: str, task: str) -> str:
        body = _inline(c.text)
        if c.href:
            body = f'<a href="{html.escape(c.href)}">{body}</a>'
        if c.links:
            body = '<span class="seeds">' + "".join(
                f'<a href="{html.escape(self.record(h))}">{_inline(t)}</a>'
                for t, h in c.links) + "</span>"
        if c.note:
            body += f'<span class="note">{_inline(c.note)}</span>'
        cls = " ".join(x for x in ({"r": "r", "c": "c"}.get(align, ""), c.mark) if x)
        sort = None if c.sort is None else f"{c.sort:.6g}"
        return f"<td{_attr(class_=cls, title=c.title, data_v=sort, data_task=task)}>{body}</td>"

    def table(self, t: Table) -> str:
        tasks = t.col_tasks or ("",) * len(t.head)
        head = "".join(f"<th{_attr(data_task=task)}>{_inline(h)}</th>"
                       for h, task in zip(t.head, tasks, strict=True))
        rows = []
        for r in t.rows:
            tr: TRow = r
            cells = "".join(self.cell(c, a, task) for c, a, task in
                            zip(tr.cells, t.align, tasks, strict=True))
            attrs = _attr(id=tr.anchor, data_task=tr.task, data_learner=tr.learner,
                          data_base=tr.base)
            rows.append(f"<tr{attrs}>{cells}</tr>")
        return (f"<table{_attr(class_=t.kind)}>\n<thead><tr>{head}</tr></thead>\n<tbody>\n"
                + "\n".join(rows) + "\n</tbody></table>")

    def block(self, b: Block) -> str:
        if isinstance(b, Heading):
            return f"<h{b.level}{_attr(id=b.anchor)}>{_inline(b.text)}</h{b.level}>"
        if isinstance(b, Para):
            return f"<p>{_inline(b.text)}</p>"
        if isinstance(b, Table):
            return self.table(b)
        if isinstance(b, Links):
            return "<ul>\n" + "\n".join(f'<li><a href="{html.escape(h)}">{_inline(t)}</a></li>'
                                        for t, h in b.items) + "\n</ul>"
        if isinstance(b, Bullets):
            return "<ul>\n" + "\n".join(f"<li>{_inline(t)}</li>" for t in b.items) + "\n</ul>"
        if isinstance(b, Figure):
            src = html.escape(b.href)
            return (f'<figure><a href="{src}"><img src="{src}" loading="lazy" '
                    f'alt="{html.escape(b.caption)}"></a><figcaption>{_inline(b.caption)}'
                    "</figcaption></figure>")
        raise TypeError(f"not a leaderboard block: {b!r}")

    def body(self, blocks: list[Block]) -> str:
        """The blocks; a heading with a task opens a section the task filter hides."""
        out, open_sec = [], 0
        for b in blocks:
            if isinstance(b, Heading) and open_sec and b.level <= open_sec:
                out.append("</div>")
                open_sec = 0
            if isinstance(b, Heading) and b.task:
                out.append(f'<div class="sec" data-task="{html.escape(b.task)}">')
                open_sec = b.level
            out.append(self.block(b))
        if open_sec:
            out.append("</div>")
        return "\n".join(out)


def _filters(rows: list[Row]) -> str:
    def menu(name: str, values) -> str:
        opts = "".join(f'<option value="{html.escape(v)}">{html.escape(v)}</option>'
                       for v in sorted(set(values)))
        return (f'<label>{name} <select name="{name}"><option value="">all</option>{opts}'
                "</select></label>")

    return ('<div id="filters">' + menu("task", [r.task for r in rows])
            + menu("learner", [r.learner for r in rows]) + menu("base", [r.base for r in rows])
            + '<button id="clear" type="button">clear</button></div>')


_NAV = (("overview", "Overview"), ("best", "Best per task"), ("field", "DaD against the field"),
        ("details", "Results per task"), ("figures", "Figures"), ("about", "About"))


def render_html(blocks: list[Block], rows: list[Row], *, out_dir: str | Path) -> str:
    """The page for the board's ``blocks`` and ``rows``, to be written into ``out_dir``.

    Links to records and figures are made relative to ``out_dir``.

    Parameters
    ----------
    blocks : list of Block
        The board's blocks (:func:`~dadbench.results.reporting.report.board_blocks`).
    rows : list of Row
        Its ranked rows (for the filters).
    out_dir : str or Path
        The folder the page goes to.

    Returns
    -------
    str
    """
    page = _Page(Path(out_dir))
    ids = {b.anchor for b in blocks if isinstance(b, Heading)}
    nav = "<nav>" + "".join(f'<a href="#{a}">{t}</a>' for a, t in _NAV if a in ids) + (
        '<a href="leaderboard.md">leaderboard.md</a><a href="leaderboard.csv">'
        "leaderboard.csv</a></nav>")
    first, rest = blocks[:2], blocks[2:]  # the title and the one-paragraph summary
    return (f'<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
            f'<meta name="viewport" content="width=device-width, initial-scale=1">\n'
            f"<title>dadbench leaderboard</title>\n<style>{_STYLE}</style>\n</head>\n<body>\n"
            f"{page.body(first)}\n{nav}\n{_filters(rows)}\n{page.body(rest)}\n"
            f"<script>{_SCRIPT}</script>\n</body>\n</html>\n")


def write_html(blocks: list[Block], rows: list[Row], *, out_dir: str | Path) -> Path:
    """Write ``out_dir``/leaderboard.html (atomically).

    Parameters
    ----------
    blocks : list of Block
        The board's blocks (:func:`~dadbench.results.reporting.report.board_blocks`).
    rows : list of Row
        Its ranked rows (for the filters).
    out_dir : str or Path
        The folder the page goes to.

    Returns
    -------
    Path
        The page.
    """
    try:
        text = render_html(blocks, rows, out_dir=out_dir)
    except OSError as exc:  # pragma: no cover - a path that cannot be resolved
        raise DadbenchError(f"leaderboard.html: {exc}: rerun 'dadbench leaderboard'") from None
    return atomic_write_text(Path(out_dir) / "leaderboard.html", text)
