"""What a recording looks like: entity names, colours, cameras and the viewer layout.

Entity layout (``<k>`` is the trajectory's index in the test split, ``<who>`` is
``truth`` or a learner label, ``<ch>`` a channel name made path-safe)::

    /world/<geom>                             static world geoms (floor, rails, ...)
    /traj_<k>/scene/<who>/<body>              body pose (Transform3D), per step
    /traj_<k>/scene/<who>/<body>/<geom>       geom primitive (static)
    /traj_<k>/scene/trace/<who>               traced path (LineStrips3D), per step
    /traj_<k>/series/<ch>                     channel value (Scalars), one series per
                                              source: truth, then each learner
    /traj_<k>/error/<ch>                      prediction - truth, one series per learner
    /traj_<k>/nrmse/<learner>                 running normalized error in % (Scalars)
    /traj_<k>/inputs/<u>                      a controlled task's replayed input u_t
                                              (Scalars, steps 0..T-2; absent when n_u = 0)
    /traj_<k>/dad/<learner>/path              predicted path per dad_iteration
    /traj_<k>/dad/<learner>/all_paths         every iterate's path (static, faint)
    /traj_<k>/dad/<learner>/nrmse             trajectory error per dad_iteration
    /traj_<k>/dad/<learner>/error_bars        the same as a bar chart (static)
    /traj_<k>/dad/<learner>/iterates/<ch>     truth, then every iterate (Scalars, step)
    /traj_<k>/dad/truth_path                  the true path (static)
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import numpy as np

from dadbench.viz.kinematics import Poses

TRUTH = "truth"
#: The truth's colour (opaque); visible on the viewer's light and dark themes.
TRUTH_COLOR = (31, 100, 190, 255)
#: Learner colours, in order; ghosts use them with :data:`GHOST_ALPHA`.
PALETTE = [(255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
           (227, 119, 194), (188, 189, 34), (23, 190, 207)]
GHOST_ALPHA = 110
#: Path parts a learner label may not take.
RESERVED = {TRUTH, "trace", "world"}
#: Channel plots show their legend up to this many channels (colours are the same in every
#: plot, and the running-error plot names the learners).
LEGEND_MAX_CHANNELS = 6


def path_part(name: str) -> str:
    """``name`` as one entity-path part: ``cos(hinge)`` -> ``cos_hinge``.

    Parameters
    ----------
    name : str
        A channel or element name.

    Returns
    -------
    str
    """
    s = re.sub(r"[^A-Za-z0-9_\-]+", "_", str(name)).strip("_")
    return s or "_"


def dedupe(items: Sequence[str], sep: str) -> list[str]:
    """Make repeated strings unique by numbering the repeats: a, a{sep}1, a{sep}2.

    Parameters
    ----------
    items : sequence of str
        The strings.
    sep : str
        Separator before the number.

    Returns
    -------
    list of str
    """
    out, seen = [], {}
    for it in items:
        if it in seen:
            seen[it] += 1
            it = f"{it}{sep}{seen[it]}"
        else:
            seen[it] = 0
        out.append(it)
    return out


def unique_parts(names: Sequence[str]) -> list[str]:
    """Distinct entity-path parts for ``names`` (see :func:`path_part`).

    Parameters
    ----------
    names : sequence of str
        The names.

    Returns
    -------
    list of str
    """
    return dedupe([path_part(n) for n in names], "_")


def color(i: int, alpha: int = 255) -> tuple[int, int, int, int]:
    """Learner ``i``'s colour, RGBA.

    Parameters
    ----------
    i : int
        The learner's index.
    alpha : int
        Opacity, 0-255.

    Returns
    -------
    tuple of int
    """
    r, g, b = PALETTE[i % len(PALETTE)]
    return (r, g, b, alpha)


def shades(rgb, n: int) -> list[tuple[int, int, int]]:
    """``n`` shades from grey (first) to ``rgb`` (last).

    Parameters
    ----------
    rgb : sequence of int
        The last shade.
    n : int
        Shades.

    Returns
    -------
    list of tuple of int
    """
    out = []
    for j in range(n):
        w = 0.3 + 0.7 * (j / max(n - 1, 1))
        out.append(tuple(int(150 * (1 - w) + c * w) for c in rgb[:3]))
    return out


def eye_controls(poses: Poses, rows: slice, body_radius: float):
    """A camera that frames one true trajectory: from the front (-y), a little above (z up).

    Parameters
    ----------
    poses : Poses
        The truth's body poses.
    rows : slice
        The trajectory's rows in ``poses``.
    body_radius : float
        The largest bounding radius of a moving geom (``geom_rbound``).

    Returns
    -------
    rerun blueprint eye controls
    """
    import rerun.blueprint as rrb  # optional heavy dependency: loaded only to record

    pts = np.concatenate([poses.xpos[rows, 1:].reshape(-1, 3), poses.trace[rows]])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = (lo + hi) / 2
    r = max(float(np.max(hi - lo)) / 2 + body_radius, 0.6)
    return rrb.EyeControls3D(position=centre + r * np.array([0.35, -2.6, 0.9]),
                             look_target=centre, eye_up=[0.0, 0.0, 1.0])


def blueprint(ids, labels, who_parts, ch_names, ch_parts, dad, eyes, in_names=(),
              in_parts=()):
    """The viewer layout: a tab per trajectory, and per DaD learner and trajectory.

    Parameters
    ----------
    ids : sequence of int
        Trajectory indices.
    labels : sequence of str
        Learner labels.
    who_parts : dict
        Label -> entity-path part.
    ch_names : sequence of str
        Channel names.
    ch_parts : sequence of str
        Their path parts.
    dad : mapping
        The learners with per-iteration predictions (only the keys are used).
    eyes : dict
        Trajectory index -> camera (see :func:`eye_controls`).
    in_names : sequence of str
        A controlled task's input names.
    in_parts : sequence of str
        Their path parts.

    Returns
    -------
    rerun blueprint
    """
    import rerun.blueprint as rrb  # optional heavy dependency: loaded only to record

    tabs = []
    legend = rrb.PlotLegend(visible=len(ch_names) <= LEGEND_MAX_CHANNELS)
    for tid in ids:
        root = f"/traj_{tid}"
        scene = rrb.Spatial3DView(name=f"trajectory {tid}: truth (blue) and ghosts",
                                  origin="/", contents=["+ /world/**", f"+ {root}/scene/**"],
                                  eye_controls=eyes[tid])
        nrmse = rrb.TimeSeriesView(name="running normalized error (%)", origin=f"{root}/nrmse")
        values = rrb.Grid(*[rrb.TimeSeriesView(name=cn, origin=f"{root}/series/{cp}",
                                               plot_legend=legend)
                            for cn, cp in zip(ch_names, ch_parts, strict=True)],
                          name="channels")
        errors = rrb.Grid(*[rrb.TimeSeriesView(name=f"error {cn}", origin=f"{root}/error/{cp}",
                                               plot_legend=legend)
                            for cn, cp in zip(ch_names, ch_parts, strict=True)],
                          name="per-step error")
        if in_views := [rrb.TimeSeriesView(name=f"input {n} (replayed)",
                                           origin=f"{root}/inputs/{p}")
                        for n, p in zip(in_names, in_parts, strict=True)]:
            left = rrb.Vertical(scene, nrmse, *in_views, row_shares=[3, 1, *[1] * len(in_views)])
        else:
            left = rrb.Vertical(scene, nrmse, row_shares=[3, 1])
        tabs.append(rrb.Horizontal(left, rrb.Tabs(values, errors), column_shares=[1, 1],
                                   name=f"trajectory {tid}"))
    for n in dad:
        for tid in ids:
            root = f"/traj_{tid}/dad"
            wp = who_parts[n]
            scene = rrb.Spatial3DView(
                name=f"{n}: traced path of every iterate (timeline dad_iteration: one)",
                origin="/", contents=["+ /world/**", f"+ {root}/truth_path",
                                      f"+ {root}/{wp}/path", f"+ {root}/{wp}/all_paths"],
                eye_controls=eyes[tid])
            bars = rrb.BarChartView(name=f"{n}: this trajectory's error (%) per iteration",
                                    origin=f"{root}/{wp}/error_bars",
                                    plot_legend=rrb.PlotLegend(visible=False))
            err = rrb.TimeSeriesView(name=f"{n}: error per iteration (timeline dad_iteration)",
                                     origin=f"{root}/{wp}",
                                     contents=[f"+ {root}/{wp}/nrmse",
                                               f"+ {root}/{wp}/train_nrmse_pct",
                                               f"+ {root}/{wp}/val_nrmse_pct"])
            fan = rrb.Grid(*[rrb.TimeSeriesView(name=f"{cn}: truth and every iterate",
                                                origin=f"{root}/{wp}/iterates/{cp}",
                                                plot_legend=rrb.PlotLegend(visible=False))
                             for cn, cp in zip(ch_names, ch_parts, strict=True)])
            tabs.append(rrb.Horizontal(rrb.Vertical(scene, rrb.Horizontal(bars, err),
                                                    row_shares=[3, 2]), fan,
                                       name=f"{n} iterations, trajectory {tid}"))
    return rrb.Blueprint(rrb.Tabs(*tabs), rrb.TimePanel(timeline="time", state="collapsed"),
                         rrb.BlueprintPanel(state="collapsed"),
                         rrb.SelectionPanel(state="collapsed"), auto_views=False)
