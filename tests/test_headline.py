"""The headline beside Table 1: a match only when the paper's change is in the interval."""

import math
from types import SimpleNamespace

from dadbench.results.reporting.headline import match, table1_section


def _row(mean, lo, hi):  # the attributes of a Row the headline reads
    return SimpleNamespace(change_mean=mean, change_lo=lo, change_hi=hi, mean=3.0, half=0.5)


def test_match_needs_the_paper_number_inside_the_interval():
    assert match(_row(-40.0, -50.0, -30.0), -44.7) == "yes"
    assert match(_row(-27.1, -33.5, -20.7), -57.1) == "no"
    assert match(_row(-60.0, -70.0, -58.0), -57.1) == "no"  # a bigger gain is no match
    assert match(_row(-44.7, math.nan, math.nan), -44.7) == "—"  # one seed: no interval
    assert match(None, -44.7) == "—"


def test_section_shows_both_dad_learners_with_intervals():
    by = {("pendulum-v0", "single-step"): _row(0.0, 0.0, 0.0),
          ("pendulum-v0", "dad"): _row(-50.0, -60.0, -40.0),
          ("pendulum-v0", "dad-paper"): _row(-10.0, -20.0, 0.0)}
    text = table1_section(by, ["pendulum-v0"])
    line = next(ln for ln in text.splitlines() if ln.startswith("| pendulum-v0"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[4] == "-44.7"  # the paper's change, from Table 1
    assert cells[5:8] == ["-10.0 [-20.0, +0.0]", "no", "no"]  # dad-paper
    assert cells[8:11] == ["-50.0 [-60.0, -40.0]", "yes", "yes"]  # dad
    assert "No records yet for the paper's cartpole, helicopter" in text
