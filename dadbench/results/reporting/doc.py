"""The leaderboard as a list of blocks, rendered twice: Markdown here, HTML in ``html``.

Every section of the board (:mod:`dadbench.results.reporting.board`, the paper tables of
:mod:`dadbench.results.reporting.headline` and :mod:`dadbench.results.reporting.table2`,
the control section of :mod:`dadbench.results.reporting.control_board`) is built as
:class:`Heading`, :class:`Para`, :class:`Table`, :class:`Links` and :class:`Figure`
blocks from the typed rows, so the Markdown file and the page
(:mod:`dadbench.results.reporting.html`) show the same numbers without one being parsed
into the other. A table cell may carry what only the page uses: a link (``href``), a
tooltip, a sort key and a mark (``best`` / ``tie``); a table row its filter keys (task,
learner, base) and an anchor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Block", "Bullets", "Cell", "Figure", "Heading", "Links", "Para", "TRow", "Table", "cell",
           "interval", "markdown", "num", "pm"]


def num(v, fmt: str = ".2f") -> str:
    """``v`` formatted, ``—`` for ``None`` or a non-finite number.

    Parameters
    ----------
    v : float or None
        The number.
    fmt : str
        A format spec.

    Returns
    -------
    str
    """
    return "—" if v is None or not math.isfinite(v) else format(v, fmt)


def pm(mean, half, fmt: str = ".2f") -> str:
    """``mean ± half`` (``mean (n=1)`` without an interval, ``—`` without a mean).

    Parameters
    ----------
    mean : float or None
        The mean.
    half : float or None
        The interval's half-width.
    fmt : str
        A format spec.

    Returns
    -------
    str
    """
    if mean is None or not math.isfinite(mean):
        return "—"
    if half is None or not math.isfinite(half):
        return f"{format(mean, fmt)} (n=1)"
    return f"{format(mean, fmt)} ± {format(half, fmt.replace('+', ''))}"


def interval(mean, lo, hi, fmt: str = "+.1f") -> str:
    """``mean [lo, hi]`` (``mean (n=1)`` without bounds, ``—`` without a mean).

    Parameters
    ----------
    mean : float or None
        The mean.
    lo : float or None
        The lower bound.
    hi : float or None
        The upper bound.
    fmt : str
        A format spec.

    Returns
    -------
    str
    """
    if mean is None or not math.isfinite(mean):
        return "—"
    if lo is None or hi is None or not (math.isfinite(lo) and math.isfinite(hi)):
        return f"{format(mean, fmt)} (n=1)"
    return f"{format(mean, fmt)} [{format(lo, fmt)}, {format(hi, fmt)}]"


@dataclass(frozen=True)
class Heading:
    """A heading; ``task`` is the task the section below it is about (the page filters it)."""

    text: str
    level: int = 2
    anchor: str = ""
    task: str = ""  # the task the section below it is about (the page's filter hides it)


@dataclass(frozen=True)
class Para:
    """A paragraph; `code` and *emphasis* are the only inline markup."""

    text: str


@dataclass(frozen=True)
class Cell:
    """A table cell: its text, and what only the page uses (link, tooltip, sort key, mark)."""

    text: str
    href: str | None = None  # the page links the cell here
    title: str | None = None  # tooltip on the page
    sort: float | None = None  # numeric sort key on the page
    mark: str = ""  # "best" or "tie": bold / italic in Markdown, highlighted on the page
    note: str = ""  # shown after the (marked) text: the paper's number
    links: tuple[tuple[str, str], ...] = ()  # (text, href) after the text, page only


@dataclass(frozen=True)
class TRow:
    """A table row: its cells, and the filter keys and anchor the page uses."""

    cells: tuple[Cell, ...]
    task: str = ""
    learner: str = ""
    base: str = ""
    anchor: str = ""


@dataclass(frozen=True)
class Table:
    """A table: head, one alignment letter per column (``l``, ``r``, ``c``), rows."""

    head: tuple[str, ...]
    align: str  # one of "l", "r", "c" per column
    rows: tuple[TRow, ...]
    col_tasks: tuple[str, ...] = ()  # per column: the task it shows ("" for none)
    kind: str = ""  # a CSS class on the page ("matrix" for the overview)


@dataclass(frozen=True)
class Links:
    """A bullet list of links."""

    items: tuple[tuple[str, str], ...]


@dataclass(frozen=True)
class Bullets:
    """A bullet list of text items."""

    items: tuple[str, ...]


@dataclass(frozen=True)
class Figure:
    """A linked figure (``href`` relative to the page), with its caption."""

    caption: str
    href: str
    task: str = ""


Block = Heading | Para | Table | Links | Bullets | Figure


def cell(value, **kw) -> Cell:
    """A :class:`Cell` from a string (or a cell, returned as it is).

    Parameters
    ----------
    value : str or Cell
        The text, or a cell.
    **kw
        The other :class:`Cell` fields.

    Returns
    -------
    Cell
    """
    return value if isinstance(value, Cell) else Cell(str(value), **kw)


def _md_cell(c: Cell) -> str:
    text = c.text.replace("|", "\\|")
    text = f"**{text}**" if c.mark == "best" else f"*{text}*" if c.mark == "tie" else text
    return text + c.note.replace("|", "\\|")


def _md_table(t: Table) -> str:
    sep = {"l": "---", "r": "---:", "c": ":---:"}
    lines = ["| " + " | ".join(t.head) + " |",
             "|" + "|".join(sep[a] for a in t.align) + "|"]
    lines += ["| " + " | ".join(_md_cell(c) for c in r.cells) + " |" for r in t.rows]
    return "\n".join(lines)


def markdown(blocks: list[Block]) -> str:
    """The blocks as Markdown: one blank line between blocks.

    Parameters
    ----------
    blocks : list of Block
        The blocks.

    Returns
    -------
    str
    """
    out = []
    for b in blocks:
        if isinstance(b, Heading):
            out.append("#" * b.level + " " + b.text)
        elif isinstance(b, Para):
            out.append(b.text)
        elif isinstance(b, Table):
            out.append(_md_table(b))
        elif isinstance(b, Links):
            out.append("\n".join(f"- [{text}]({href})" for text, href in b.items))
        elif isinstance(b, Bullets):
            out.append("\n".join(f"- {text}" for text in b.items))
        elif isinstance(b, Figure):
            out.append(f"![{b.caption}]({b.href})")
    return "\n\n".join(out) + "\n" if out else ""
