"""matplotlib for the leaderboard figures: the Agg backend (no display) and one PNG writer."""

from __future__ import annotations

import io
from pathlib import Path

from dadbench.fileio import atomic_write_bytes

__all__ = ["pyplot", "save_png"]


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (imported on first use: it is heavy).

    Returns
    -------
    module
    """
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def save_png(fig, path: Path, *, tight: bool = True, dpi: int = 110) -> Path:
    """Write ``fig`` as a PNG (atomically).

    Without the matplotlib version in its metadata when ``tight``, so a redraw of the
    same numbers gives the same bytes.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : Path
        The file.
    tight : bool
        Crop to the drawn area (``bbox_inches="tight"``) and drop the version metadata.
    dpi : int
        Resolution.

    Returns
    -------
    Path
    """
    buf = io.BytesIO()
    if tight:
        fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight", metadata={"Software": None})
    else:
        fig.savefig(buf, format="png", dpi=dpi)
    atomic_write_bytes(path, buf.getvalue())
    return path
