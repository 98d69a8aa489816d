"""Opening the rerun viewer on a written recording."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from dadbench.errors import DadbenchError


def has_display() -> bool:
    """Whether a viewer window can open here (macOS / Windows, or X11 / Wayland set).

    Returns
    -------
    bool
    """
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def open_viewer(path: Path) -> None:
    """Open the rerun viewer on ``path`` in the background; fail clearly without a display.

    Parameters
    ----------
    path : Path
        The ``.rrd`` file.

    Raises
    ------
    DadbenchError
        No display (the file stays written).
    """
    if not has_display():
        raise DadbenchError(
            f"wrote {path}, but --spawn needs a display and none is set (DISPLAY / "
            f"WAYLAND_DISPLAY): open the file where one exists with 'rerun {path}'")
    subprocess.Popen([sys.executable, "-m", "rerun", str(path)], start_new_session=True,
                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
