"""The machine's rates, measured in the same process beside every figure (issue 31).

Same-kind machines differ: ``dadbench run --task helicopter --learner dad`` took 47 s on
one and 86 s on another. So the harness probes three rates just before and just after
each figure, and every time target is judged twice: on the wall time (the headline, on
the machine the bench ran on) and on the wall time scaled to the reference machine's
rates, so that a slower machine shows as slower, not as a regression of dadbench.

The probe (each rate the median of ``repeats`` timings, in wall time, so that the load of
a shared machine slows it as it slows the figure; CPU-time rates are kept beside):

- ``gram``: the Gram update's symmetric rank-k update ``C += P.T @ P`` (BLAS ``dsyrk``)
  of one ``(GRAM_CHUNK, 1001)`` block, in FLOP/s: the kernel most of a DaD fit's time
  goes to, at the feature count of helicopter's default RFF model (500 frequencies as
  cos and sin, plus a constant);
- ``trig32``: float32 ``cos`` and ``sin`` of 2**20 values, in values/s (the features);
- ``mj_step``: raw ``mujoco.mj_step`` of the bundled cartpole model in a Python loop, one
  thread, in steps/s (dataset generation).

:data:`REFERENCE` holds the same kernels as the committed figures of 2026-12-16 measured
them: (a) at 09:57 (syrk and float32 trig at their best, 1001 features) and (d) at 09:32
(cartpole's raw ``mj_step`` loop, one thread). The committed (e), 47.4 s, was measured at
19:30 that day, with no probe beside it.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import numpy as np

from .rates import RateProbe

#: Rates of the reference machine (see the module's docstring), per kernel.
REFERENCE: dict[str, float] = {"gram": 38.9e9, "trig32": 437e6, "mj_step": 56.8e3}
#: Where :data:`REFERENCE` comes from, for the report.
REFERENCE_SOURCE = ("the committed figures' own measurements of these kernels ((a) and (d) "
                    "of 2026-12-16; that day's (e), 47.4 s, had no probe beside it)")
UNITS = {"gram": ("GFLOP/s", 1e9), "trig32": ("M values/s", 1e6),
         "mj_step": ("k steps/s", 1e3)}
FEATURES = 1001
_MJ_STEPS = 4000

#: Time targets, by question: how to read the figure's wall seconds, the limit, and the
#: rate its time scales with. (e) scales its dataset generation by ``mj_step`` and the
#: rest by ``gram``; every other question's figure is a ratio of two timings of one run,
#: which the machine's speed does not change.
TIME_TARGETS: dict[str, tuple[str, float]] = {
    "end_to_end": ("gram", 60.0),
    "sweep": ("gram", 1200.0),
    "sweep_wall": ("gram", 1200.0),
    "control": ("gram", 60.0),
}

#: Figures that are no time at all.
NOT_TIMED = {"memory": "memory, not a time", "profile": "a profile, no target",
             "sweep_records": "records' times from earlier runs, which carry no rate probe: "
                              "not scaled"}


class MachineProbe:
    """The three kernels, built once (the arrays and the model), timed on each call."""

    def __init__(self, repeats: int = 3):
        import mujoco

        from dadbench.paths import models_dir

        self.repeats = max(1, int(repeats))
        self._kernels = RateProbe(FEATURES)
        self._model = mujoco.MjModel.from_xml_path(str(models_dir() / "cartpole.xml"))
        self._data = mujoco.MjData(self._model)
        self._mujoco = mujoco

    def _mj_steps(self) -> None:
        m, d, mj = self._model, self._data, self._mujoco
        mj.mj_resetData(m, d)
        d.qpos[:] = 0.3
        d.qvel[:] = 0.5
        for _ in range(_MJ_STEPS):
            mj.mj_step(m, d)

    def sample(self) -> dict[str, float]:
        """``{kernel}_per_s`` (wall) and ``{kernel}_per_cpu_s`` for each kernel."""
        p, r = self._kernels.p, self._kernels.rows
        work = {"gram": float(r * p * p), "trig32": 2.0 * (1 << 20), "mj_step": float(_MJ_STEPS)}
        fns = {"gram": self._kernels.kernels["syrk"], "trig32": self._kernels.kernels["trig32"],
               "mj_step": self._mj_steps}
        out = {}
        for k, fn in fns.items():
            walls, cpus = [], []
            for _ in range(self.repeats):
                w0, c0 = time.perf_counter(), time.process_time()
                fn()
                walls.append(time.perf_counter() - w0)
                cpus.append(time.process_time() - c0)
            out[f"{k}_per_s"] = work[k] / statistics.median(walls)
            out[f"{k}_per_cpu_s"] = work[k] / max(statistics.median(cpus), 1e-9)
        return out


def beside(before: dict[str, float], after: dict[str, float]) -> dict[str, Any]:
    """The probes around one figure and their mean, which the figure is judged with."""
    return {"before": before, "after": after,
            "mean": {k: float(np.mean([before[k], after[k]])) for k in before}}


def scale(seconds: float, rates: dict[str, float], kernel: str) -> float:
    """``seconds`` measured at ``rates`` as seconds at the reference rates: the time
    scales inversely with the rate, so ``seconds * rate / reference rate``."""
    return float(seconds) * rates[f"{kernel}_per_s"] / REFERENCE[kernel]


def _wall_seconds(name: str, fig: dict[str, Any]) -> float | None:
    if name == "end_to_end":
        return fig.get("wall_s")
    if name == "sweep":
        return fig.get("projected_wall_2_cores_s")
    if name == "sweep_wall":
        return fig.get("wall_s")
    if name == "control":
        walls = [v["cold"]["wall_s"] for v in fig.get("tasks", {}).values()]
        return max(walls) if walls else None
    return None


def normalised(name: str, fig: dict[str, Any], rates: dict[str, float]) -> dict[str, Any]:
    """The figure judged at the reference rates: for a time target, its wall seconds
    scaled (:func:`scale`) and whether that meets the limit; for a ratio, that it needs no
    scaling."""
    if name in NOT_TIMED:
        return {"kind": NOT_TIMED[name]}
    if name not in TIME_TARGETS:
        return {"kind": "a ratio of two timings in one run: the rates cancel"}
    kernel, limit = TIME_TARGETS[name]
    wall = _wall_seconds(name, fig)
    if wall is None:
        return {"kind": "time", "seconds": None, "met": None}
    how = f"wall x {kernel} rate / reference"
    if name == "end_to_end" and (fig.get("record_timings") or {}).get("dataset_seconds"):
        gen = float(fig["record_timings"]["dataset_seconds"])
        secs = scale(gen, rates, "mj_step") + scale(wall - gen, rates, "gram")
        how = "dataset generation x mj_step rate / reference, the rest x gram rate / reference"
    else:
        secs = scale(wall, rates, kernel)
    # missed for another reason than its time (a smoke run with fewer trajectories): so
    # at the reference rates too
    other = fig.get("met") is False and wall <= limit
    met = False if other else bool(secs <= limit)
    return {"kind": "time", "seconds": secs, "wall_s": float(wall), "limit_s": limit,
            "how": how, "met": met}


def short(rates: dict[str, float] | None) -> str:
    """Rates in one cell: ``gram 38.9 GFLOP/s, trig32 437 M values/s, mj_step 56.8 k
    steps/s``."""
    if not rates:
        return "-"
    def num(x: float) -> str:
        return f"{x:.1f}" if x < 100 else f"{x:.0f}"

    return ", ".join(f"{k} {num(rates[f'{k}_per_s'] / div)} {unit}"
                     for k, (unit, div) in UNITS.items() if f"{k}_per_s" in rates)
