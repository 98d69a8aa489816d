"""Screenshot the overview of ``leaderboard.html`` in headless Chromium (Debian's
``chromium``): ``docs/leaderboard.png``, the picture the README shows.

The page opens on its overview (title, one-line summary, the filters, then one matrix per
domain), so the first ``--height`` CSS pixels of the page are the overview. From the
committed records, without touching ``results/``::

    dadbench leaderboard --runs results/runs --out /tmp/lb
    python tools/leaderboard_screenshot.py /tmp/lb/leaderboard.html -o docs/leaderboard.png

The suite checks the page's structure with a parser (``tests/test_html.py``); the page's
behaviour in the browser (filter, sort, links) is checked by
``tools/leaderboard_browser_check.cjs`` (docs/leaderboard-page.md), which can also
write the overview cropped to its last matrix.

Needs ``apt-get install -y chromium``. The browser gets a new, empty profile folder and
no network features, and is stopped after ``--timeout`` seconds.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--hide-scrollbars")


def screenshot(page: Path, out: Path, *, width: int = 1400, height: int = 1500,
               browser: str = "chromium", timeout: float = 120.0) -> Path:
    """Render ``page`` at ``width`` x ``height`` CSS pixels into the PNG ``out``."""
    exe = shutil.which(browser) or browser
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="dadbench-chromium-") as profile:
        cmd = [exe, *FLAGS, f"--user-data-dir={profile}", f"--screenshot={out.resolve()}",
               f"--window-size={width},{height}", page.resolve().as_uri()]
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)
    if res.returncode != 0 or not out.is_file():
        raise SystemExit(f"chromium failed (exit {res.returncode}): {res.stderr.strip()[-400:]}")
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("page", type=Path, help="leaderboard.html")
    ap.add_argument("-o", "--out", type=Path, default=Path("docs/leaderboard.png"))
    ap.add_argument("--width", type=int, default=1400)
    ap.add_argument("--height", type=int, default=1500)
    ap.add_argument("--browser", default="chromium")
    ap.add_argument("--timeout", type=float, default=120.0)
    args = ap.parse_args(argv)
    if not args.page.is_file():
        sys.exit(f"{args.page} does not exist: run 'dadbench leaderboard --out DIR' first")
    path = screenshot(args.page, args.out, width=args.width, height=args.height,
                      browser=args.browser, timeout=args.timeout)
    print(f"wrote {path} ({path.stat().st_size / 1e3:.0f} kB)")


if __name__ == "__main__":
    main()
