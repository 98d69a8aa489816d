"""The paper's numbers (Venkatraman et al., AAAI 2015) the leaderboard shows beside ours.

* :data:`PAPER_TABLE1`: Table 1, normalized multi-step error in %, single-step -> DaD,
  base RFF ridge (pendulum, cartpole, helicopter);
* :data:`PAPER_TABLE2`: Table 2 (video textures), for the bundled scene that stands in
  for each of the paper's videos.
"""

from __future__ import annotations

from dadbench.tasks.ids import task_name

__all__ = ["PAPER_TABLE1", "PAPER_TABLE2", "paper_number"]

#: Venkatraman et al. (2015), Table 1: normalized error in %, single-step -> DaD.
PAPER_TABLE1: dict[str, dict[str, float]] = {
    "pendulum": {"single-step": 6.00, "dad": 3.32},
    "cartpole": {"single-step": 19.7, "dad": 8.46},
    "helicopter": {"single-step": 44.2, "dad": 25.3},
}

#: scene name -> (the paper's video it stands in for, paper single-step %, paper DaD %)
PAPER_TABLE2: dict[str, tuple[str, float, float]] = {
    "flag": ("Flag", 80.7, 67.2),
    "fire": ("Fireplace", 92.8, 81.4),
    "chain": ("Beach (irregular, nearest in character)", 48.0, 38.4),
    "pumpjack": ("Pumpjack", 18.6, 15.4),
    "windfarm": ("Windfarm", 39.8, 38.8),
}


def paper_number(task_id: str, learner: str, base: str) -> float | None:
    """The paper's error for ``learner`` on ``task_id`` with the paper's base (RFF ridge).

    From Table 1 or Table 2.

    Parameters
    ----------
    task_id : str
        A task id.
    learner : str
        ``single-step`` or ``dad``.
    base : str
        The base (only ``rff`` has the paper's numbers).

    Returns
    -------
    float or None
        ``None`` where the paper has none.
    """
    if base != "rff" or learner not in ("single-step", "dad"):
        return None
    name = task_name(task_id)
    if name in PAPER_TABLE1:
        return PAPER_TABLE1[name][learner]
    if name in PAPER_TABLE2:
        _, ss, dad = PAPER_TABLE2[name]
        return ss if learner == "single-step" else dad
    return None
