"""Copy the headline table of results/leaderboard.md into README.md, between markers.

    dadbench sweep && dadbench leaderboard && python benchmarks/update_readme.py

The README's numbers are therefore never typed by hand: they are the leaderboard's own
"Beside the paper's Table 1" section, regenerated from the run records.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BEGIN, END = "<!-- headline:begin -->", "<!-- headline:end -->"
SECTION = "## Beside the paper's Table 1"


def headline(leaderboard: str) -> str:
    start = leaderboard.index(SECTION)
    rest = leaderboard[leaderboard.index("\n", start) + 1:]  # past the heading line
    nxt = re.search(r"^## ", rest, flags=re.M)
    body = rest[: nxt.start()] if nxt else rest
    stamp = re.search(r"^- generated: (.*)$", leaderboard, flags=re.M)
    src = f"\n_From `results/leaderboard.md` ({stamp.group(1) if stamp else 'undated'})._\n"
    return body.strip() + "\n" + src


def main() -> int:
    lb = (ROOT / "results" / "leaderboard.md").read_text()
    readme_path = ROOT / "README.md"
    readme = readme_path.read_text()
    if BEGIN not in readme or END not in readme:
        print(f"README.md has no {BEGIN} ... {END} block", file=sys.stderr)
        return 2
    head, rest = readme.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    readme_path.write_text(f"{head}{BEGIN}\n{headline(lb)}{END}{tail}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
