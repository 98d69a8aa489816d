"""Copy the headline tables of results/leaderboard.md into README.md, between markers.

    dadbench sweep && dadbench leaderboard && python tools/update_readme.py

The README's numbers are therefore never typed by hand: they are the leaderboard's own
"Beside the paper's Table 1", "Beside the paper's Table 2", "Controlled tasks" and "Best
per task" (the overview's best entry per task and the entries tied with it) sections, and
the generated paragraphs of its "Control and distribution shift" section (the control
ranking per task by J_oracle/J_model with the pairs a paired test separates, and the
objective-mismatch paragraph), regenerated from the run records.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from dadbench.results.reporting.control_rank import PARAGRAPH_START as RANKING

ROOT = Path(__file__).resolve().parent.parent
BEGIN, END = "<!-- headline:begin -->", "<!-- headline:end -->"
#: Leaderboard sections copied, in order; the first is the headline itself.
SECTIONS = ("## Beside the paper's Table 1", "## Beside the paper's Table 2",
            "## Controlled tasks", "## Best per task")
#: The section whose generated paragraphs are copied too: the control ranking (lines starting
#: RANKING) and the objective-mismatch paragraph (lines starting "On ").
CONTROL = "## Control and distribution shift"


def _section(leaderboard: str, heading: str) -> str | None:
    if heading not in leaderboard:
        return None
    start = leaderboard.index(heading)
    rest = leaderboard[leaderboard.index("\n", start) + 1:]  # past the heading line
    nxt = re.search(r"^## ", rest, flags=re.M)
    return (rest[: nxt.start()] if nxt else rest).strip()


def headline(leaderboard: str) -> str:
    parts = []
    for i, heading in enumerate(SECTIONS):
        body = _section(leaderboard, heading)
        if body is not None:  # the later sections keep their heading (as bold text)
            title = leaderboard[leaderboard.index(heading) + 3:].split("\n", 1)[0]
            parts.append(body if i == 0 else f"**{title}**\n\n{body}")
    control = (_section(leaderboard, CONTROL) or "").splitlines()
    ranked = [ln for ln in control if ln.startswith(RANKING)]
    if ranked:
        parts.append("**Which learned model controls best?** (from the leaderboard's "
                     "control section)\n\n" + "\n\n".join(ranked))
    said = [ln for ln in control if ln.startswith("On ")]
    if said:
        parts.append("**Does lower multi-step error mean better control?** (from the "
                     "leaderboard's control section)\n\n" + "\n".join(said))
    stamp = re.search(r"^- generated: (.*)$", leaderboard, flags=re.M)
    src = f"\n_From `results/leaderboard.md` ({stamp.group(1) if stamp else 'undated'})._\n"
    return "\n\n".join(parts) + "\n" + src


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
