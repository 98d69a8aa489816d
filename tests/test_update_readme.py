"""tools/update_readme.py copies the leaderboard's headline sections and the
generated control paragraph into the README, never typed numbers."""

from tools.update_readme import headline

LB = """# Leaderboard

- generated: 2026-01-01 at git commit `abc`

## Beside the paper's Table 1

| task | x |
|---|---|
| pendulum-v0 | 1.0 |

## Other

not copied

## Best per task

| domain | task | best | error % | tied with it |
|---|---|---|---:|---|
| Paper dynamics | pendulum-v0 | lagged-error (rff) | **3.04 ± 0.77** | dad (rff) |

## Control and distribution shift

| task | learner |
|---|---|
| a | b |

Control ranking on dmc-cartpole-v0 (J_oracle/J_model): #1 `dad (rff)` 0.9.

On dmc-cartpole-v0, over 20 fitted models, Spearman's rho is -0.14.
"""


def test_headline_copies_the_sections_and_the_control_paragraph():
    out = headline(LB)
    assert "| pendulum-v0 | 1.0 |" in out and "not copied" not in out
    assert "**Best per task**" in out and "| lagged-error (rff) | **3.04 ± 0.77** |" in out
    assert "On dmc-cartpole-v0, over 20 fitted models, Spearman's rho is -0.14." in out
    assert "| a | b |" not in out  # the control table stays on the leaderboard
    assert "**Which learned model controls best?**" in out
    assert "Control ranking on dmc-cartpole-v0 (J_oracle/J_model): #1 `dad (rff)` 0.9." in out
    assert out.index("Control ranking on") < out.index("On dmc-cartpole-v0")
    assert "2026-01-01 at git commit `abc`" in out


def test_headline_without_control_section_has_no_paragraph():
    out = headline(LB.split("## Control")[0])
    assert "better control" not in out and "| pendulum-v0 | 1.0 |" in out
    assert "controls best" not in out
