"""``leaderboard.html``: the leaderboard as one self-contained web page.

The page is the generated ``leaderboard.md`` converted to HTML (the ``markdown`` package,
with its ``tables`` extension), so every section the Markdown has, now or later (the
paper's tables beside ours, new tables), is on the page with no edit here. On top:

* every table sorts by a click on a column heading (a few lines of inline JavaScript;
  numbers sort as numbers, ``—`` last);
* the figures are inlined as base64 PNGs, each once; the Markdown's links to them jump
  to the inlined figure;
* a table row that names a leaderboard row (task, learner, base) gets a ``records`` link
  to that row's entry under *Run records*: one ``<details>`` per seed with the record's
  summary JSON (config, scores, timings, provenance) and a relative link to the full
  record file.

No network access is needed to view it; nothing is fetched.
"""

from __future__ import annotations

import base64
import html
import io
import json
import os
import re
from pathlib import Path

import markdown
from PIL import Image  # a matplotlib dependency

from dadbench.errors import DadbenchError
from dadbench.fileio import atomic_write_text
from dadbench.results.leaderboard import settings_key
from dadbench.results.records import RunRecord, test_metrics

_STYLE = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;max-width:1400px;
margin:1.5em auto;padding:0 1em;color:#1b1f24;line-height:1.45}
h1{margin-bottom:.2em}h2{border-bottom:1px solid #d0d7de;padding-bottom:.2em;margin-top:1.6em}
table{border-collapse:collapse;margin:.6em 0;font-size:.88em}
th,td{border:1px solid #d0d7de;padding:.25em .55em}
th{background:#f6f8fa;cursor:pointer;user-select:none;white-space:nowrap}
th.asc::after{content:" \\25B2"}th.desc::after{content:" \\25BC"}
tbody tr:nth-child(even){background:#fafbfc}tbody tr:hover{background:#eef4ff}
code{background:#f6f8fa;padding:0 .25em;border-radius:3px}
figure{display:inline-block;margin:.5em;vertical-align:top;max-width:46%}
figure img{max-width:100%;border:1px solid #d0d7de}figcaption{font-size:.85em}
details{margin:.2em 0}details pre{background:#f6f8fa;padding:.5em;overflow:auto;
max-height:24em;font-size:.8em}.rec{font-size:.85em}
"""

_SCRIPT = """
function cellValue(td){const t=td.textContent.trim();const m=t.match(/^[+-]?\\d+(\\.\\d+)?/);
return m?parseFloat(m[0]):null}
document.querySelectorAll('table').forEach(function(table){
 const head=table.tHead; if(!head) return;
 Array.from(head.rows[0].cells).forEach(function(th,col){
  th.addEventListener('click',function(){
   const body=table.tBodies[0]; const rows=Array.from(body.rows);
   const asc=!th.classList.contains('asc');
   Array.from(head.rows[0].cells).forEach(c=>c.classList.remove('asc','desc'));
   th.classList.add(asc?'asc':'desc');
   rows.sort(function(a,b){
    const x=cellValue(a.cells[col]),y=cellValue(b.cells[col]);
    let r;
    if(x!==null&&y!==null) r=x-y; else if(x!==null) return -1; else if(y!==null) return 1;
    else r=a.cells[col].textContent.localeCompare(b.cells[col].textContent);
    return asc?r:-r});
   rows.forEach(r=>body.appendChild(r));
  });
 });
});
"""


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")


def _strip_tags(s: str) -> str:
    return html.unescape(re.sub(r"<[^>]+>", "", s)).strip()


#: Colours of an inlined figure: plots are a few flat colours, so a 64-colour palette
#: PNG looks the same and is about a quarter of matplotlib's RGBA file.
INLINE_COLOURS = 64


def _compact_png(path: Path) -> bytes:
    """The figure at ``path`` as a palette PNG (:data:`INLINE_COLOURS`), for inlining."""
    buf = io.BytesIO()
    with Image.open(path) as im:
        im.convert("RGB").quantize(INLINE_COLOURS).save(buf, "PNG", optimize=True)
    return buf.getvalue()


def _inline_figures(body: str, out_dir: Path) -> str:
    """PNG references become base64 images, each file embedded once; links to a PNG jump
    to its figure. Missing files keep their relative reference."""
    refs = list(dict.fromkeys(re.findall(r'(?:src|href)="([^"#:]+\.png)"', body)))
    data = {}
    for ref in refs:
        p = out_dir / ref
        if p.is_file():
            data[ref] = "data:image/png;base64," + base64.b64encode(_compact_png(p)).decode()
    placed: set[str] = set()

    def img(m: re.Match) -> str:
        tag, ref = m.group(0), m.group(1)
        if ref not in data:
            return tag
        fid = "" if ref in placed else f' id="fig-{_slug(ref)}"'
        placed.add(ref)
        return tag.replace(f'src="{ref}"', f'src="{data[ref]}"{fid}')

    body = re.sub(r'<img[^>]*\bsrc="([^"#:]+\.png)"[^>]*>', img, body)
    body = re.sub(r'href="([^"#:]+\.png)"',
                  lambda m: f'href="#fig-{_slug(m.group(1))}"' if m.group(1) in data
                  else m.group(0), body)
    gallery = [f'<figure id="fig-{_slug(ref)}"><img src="{data[ref]}" alt="{html.escape(ref)}">'
               f"<figcaption>{html.escape(ref)}</figcaption></figure>"
               for ref in refs if ref in data and ref not in placed]
    if gallery:
        body += '\n<h2 id="all-figures">All figures</h2>\n' + "\n".join(gallery)
    return body


def _row_matches(cells: list[str], r: dict) -> bool:
    if not cells or cells[0] != r["task"] or r["base"] not in cells:
        return False
    if r["several_settings"]:
        return any(c.startswith(f"{r['learner']} [{r['settings']}") for c in cells)
    return r["learner"] in cells


def _link_rows(body: str, rows: list[dict], anchors: list[str]) -> str:
    """Add a ``records`` column to every table whose rows name leaderboard rows."""

    def table(m: re.Match) -> str:
        t = m.group(0)
        hit = False

        def tr(mr: re.Match) -> str:
            nonlocal hit
            row_html = mr.group(0)
            cells = [_strip_tags(c) for c in re.findall(r"<td[^>]*>(.*?)</td>", row_html, re.S)]
            for r, a in zip(rows, anchors, strict=True):
                if _row_matches(cells, r):
                    hit = True
                    return row_html.replace("</tr>", f'<td><a href="#{a}">records</a></td></tr>')
            return row_html.replace("</tr>", "<td></td></tr>")

        head, sep, tail = t.partition("<tbody>")
        if not sep:
            return t
        tail = re.sub(r"<tr>.*?</tr>", tr, tail, flags=re.S)
        if not hit:
            return t
        head = head.replace("</tr>", "<th>records</th></tr>", 1)
        return head + sep + tail

    return re.sub(r"<table>.*?</table>", table, body, flags=re.S)


def record_summary(record: RunRecord) -> dict:
    """What a record's ``<details>`` shows: config, scores, timings, provenance."""
    m = record["metrics"]
    return {"config": record["config"], "config_hash": record.get("config_hash"),
            "created": record.get("created"), "command": record.get("command"),
            "test_nrmse_pct": test_metrics(record)["nrmse_pct"],
            "test_channel_nrmse": test_metrics(record).get("channel_nrmse"),
            "diverged_fraction": test_metrics(record).get("diverged_fraction"),
            "baseline_nrmse_pct": m["baseline"]["test"]["nrmse_pct"],
            "baseline_source": m["baseline"]["source"],
            "best_iteration": record.get("learner", {}).get("best_iteration"),
            "base_params_used": record.get("learner", {}).get("base_params_used"),
            "dataset_hash": record.get("dataset", {}).get("hash"),
            "timings": record.get("timings"), "git_commit": record.get("git_commit"),
            "versions": record.get("versions")}


def _records_section(rows: list[dict], records: list[RunRecord], anchors: list[str],
                     out_dir: Path) -> str:
    index: dict[tuple, RunRecord] = {}
    for rec in records:
        c = rec["config"]
        key = (c["task_id"], c["learner"], c["base"], settings_key(c), int(c["seed"]))
        old = index.get(key)
        if old is None or str(rec.get("created", "")) >= str(old.get("created", "")):
            index[key] = rec
    out = ['<h2 id="run-records">Run records</h2>',
           "<p>Every leaderboard row, its records one per seed: the summary inline, the full "
           "JSON file linked (relative to this page).</p>"]
    for r, a in zip(rows, anchors, strict=True):
        label = f"{r['task']} · {r['learner']} · {r['base']}"
        if r["several_settings"]:
            label += f" [{r['settings']}]"
        out.append(f'<div class="rec" id="{a}"><h4>{html.escape(label)}</h4>')
        for seed in r["seeds"]:
            rec = index.get((r["task"], r["learner"], r["base_full"], r["settings"], int(seed)))
            if rec is None:
                continue
            link = ""
            if rec.get("path"):
                rel = os.path.relpath(Path(rec["path"]).resolve(), out_dir.resolve())
                link = f' — <a href="{html.escape(rel)}">{html.escape(Path(rel).name)}</a>'
            text = json.dumps(record_summary(rec), indent=1, sort_keys=True, default=str)
            out.append(f"<details><summary>seed {seed}: test "
                       f"{test_metrics(rec)['nrmse_pct']:.3f} %{link}</summary>"
                       f"<pre>{html.escape(text)}</pre></details>")
        out.append("</div>")
    return "\n".join(out)


def render_html(markdown_text: str, rows: list[dict], records: list[RunRecord], *,
                out_dir: str | Path) -> str:
    """The page for the leaderboard Markdown ``markdown_text`` written into ``out_dir``
    (figure paths are read relative to it), its ``rows``
    (:func:`~dadbench.results.leaderboard.aggregate`) and their ``records``."""
    out_dir = Path(out_dir)
    body = markdown.markdown(markdown_text, extensions=["tables"], output_format="html")
    anchors = [f"rec-{i}-{_slug(r['task'] + '-' + r['learner'] + '-' + r['base'])}"
               for i, r in enumerate(rows)]
    body = _link_rows(body, rows, anchors)
    body = _inline_figures(body, out_dir)
    if rows:
        body += "\n" + _records_section(rows, records, anchors, out_dir)
    title = "dadbench leaderboard"
    return (f'<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
            f'<meta name="viewport" content="width=device-width, initial-scale=1">\n'
            f"<title>{title}</title>\n<style>{_STYLE}</style>\n</head>\n<body>\n{body}\n"
            f"<script>{_SCRIPT}</script>\n</body>\n</html>\n")


def write_html(markdown_text: str, rows: list[dict], records: list[RunRecord], *,
               out_dir: str | Path) -> Path:
    """Write ``out_dir``/leaderboard.html (atomically); returns its path."""
    try:
        page = render_html(markdown_text, rows, records, out_dir=out_dir)
    except OSError as exc:
        raise DadbenchError(f"leaderboard.html: cannot read a figure ({exc}): rerun "
                            "'dadbench leaderboard'") from None
    return atomic_write_text(Path(out_dir) / "leaderboard.html", page)
