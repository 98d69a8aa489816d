"""The default ``dad``: a small family of DaD variants, chosen on the validation split.

Every variant starts from the same iterate 0 (the single-step model and its tuning, fit
once) and runs at most ``iterations`` DaD iterations, stopping early once ``patience``
iterations pass without a validation iterate better than the family's best so far
(:func:`select_variant`). The returned model is the iterate
with the lowest validation multi-step error over all variants (iterate 0 included, so
``dad`` is never worse than single-step on validation). Only the training split feeds
the fits and only the validation split the choice (``tests/test_dad_select.py``).

Budget: at most ``len(family) * iterations`` DaD iterations (3 x 30 by default); with
early stopping far fewer (its measured cost: ``docs/measured.md``).

On a base that refits from scratch every iteration (sklearn trees, ...), each variant
refits once per iteration on its aggregate, capped at ``max_aggregate`` rows: the
selection costs about the sum of the variants' iterations in tree fits.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

from dadbench.learners.base import Constraint
from dadbench.learners.dad_paper import DaDPaper


@dataclass(frozen=True)
class Variant:
    """A member of DaD's variant family: how it rolls out from the shared iterate 0.

    ``loop="restart"`` restarts from every step with rollouts of ``horizon`` steps
    (:meth:`DaD.iterate <dadbench.learners.dad.DaD.iterate>`); ``loop="paper"`` is
    :class:`DaDPaper`'s loop (x_0, full horizon, the two-threshold filter).

    Parameters
    ----------
    name : str
        The family name.
    loop : {"restart", "paper"}
        Which loop.
    horizon : int or None
        Rollout horizon of a restart variant.
    """

    name: str
    loop: str
    horizon: int | None = None

    def runner(self, est, reg):
        """The learner that runs this variant for ``est`` (fitted up to iterate 0 ``reg``).

        That is ``est`` itself for a restart variant, else a :class:`DaDPaper` made from
        ``est``'s parameters that shares its iterate 0 and fitted attributes.

        Parameters
        ----------
        est : DaD
            The learner being fit.
        reg : estimator
            Its fitted iterate 0.

        Returns
        -------
        DaD or DaDPaper
        """
        if self.loop == "restart":
            return est
        incremental = bool(getattr(reg, "incremental", False)) and hasattr(reg, "partial_fit")
        run = DaDPaper(base=est.base, base_params=est.base_params, target=est.target,
                       tune=est.tune, iterations=est.iterations,
                       random_state=est.random_state,
                       max_train_size=None if incremental else est.max_aggregate,
                       refresh=est.refresh)
        for attr in ("bounds_", "n_inputs_", "base_params_", "tuning_"):
            setattr(run, attr, getattr(est, attr))
        return run

    def options(self, start_scores: dict | None) -> dict:
        """The runner's ``iterate`` options of this variant.

        Parameters
        ----------
        start_scores : dict or None
            Iterate 0's train / val errors where an earlier variant scored them.

        Returns
        -------
        dict
        """
        if self.loop == "restart":
            return {"starts": "every", "horizon": self.horizon, "truncate": None,
                    "start_scores": start_scores}
        return {}


#: The family, by name, in the order :func:`select_variant` runs it.
FAMILY: dict[str, Variant] = {v.name: v for v in (
    Variant("paper", "paper"), Variant("restart-3", "restart", 3),
    Variant("restart-5", "restart", 5))}


def variant_names(spec) -> list[str]:
    """The family members named by ``spec``: ``"auto"`` (all) or ``"a,b"``.

    Parameters
    ----------
    spec : str
        The ``variants`` parameter.

    Returns
    -------
    list of str

    Raises
    ------
    ValueError
        An unknown name.
    """
    if spec == "auto":
        return list(FAMILY)
    names = [n.strip() for n in str(spec).split(",") if n.strip()]
    if not names or any(n not in FAMILY for n in names):
        raise ValueError(f"unknown variant in {spec!r}")
    return names


def _valid(spec) -> bool:
    try:
        return isinstance(spec, str) and bool(variant_names(spec))
    except ValueError:
        return False


VARIANTS_CONSTRAINT = Constraint(
    "'auto' or a comma-separated list of " + ", ".join(FAMILY), _valid)


def select_variant(est, reg, X0, Y0, data, t0, *, on_iteration=None, progress=None) -> None:
    """Run each variant of ``est.variants`` from iterate 0 ``reg`` and keep the best.

    Variants run in family order and the best is chosen on validation; sets ``est``'s
    ``history_`` (the winner's), ``variant_``, ``variants_``, ``model_``,
    ``best_iteration_``, ``single_step_model_`` and ``fit_seconds_``.

    Early stopping is on the family's best: a variant stops once ``est.patience``
    iterations pass without an iterate better than every iterate seen so far, its own
    and the earlier variants' (the slow, cheap ``paper`` loop runs first). The choice is
    the same as running every variant to its own early stop and taking the best, except
    where a later variant would have overtaken the best only after ``patience`` iterations
    behind it; it costs less where one variant leads (``docs/measured.md``).

    Parameters
    ----------
    est : DaD
        The learner being fit.
    reg : estimator
        The fitted iterate 0.
    X0 : (n, d + n_u) array
        Its training pairs' inputs.
    Y0 : (n, d) array
        Their targets.
    data : tuple
        ``(train, val, U_train, U_val)``, as checked by ``fit``.
    t0 : float
        ``time.perf_counter()`` at the start of the fit.
    on_iteration : callable or None
        As in :meth:`DaD.fit <dadbench.learners.dad.DaD.fit>`.
    progress : callable or None
        Progress callback.
    """
    best = None  # (val, name, selection)
    runs = {}
    start = None  # iterate 0's train / val errors, scored by the first variant only
    for name in variant_names(est.variants):
        variant = FAMILY[name]
        models = {}
        keep = None if on_iteration is None else (
            lambda it, m, models=models: models.__setitem__(it, copy.deepcopy(m)))
        runner = variant.runner(est, reg)
        runner.iterate(copy.deepcopy(reg), X0, Y0, data, t0, patience=est.patience,
                       floor=None if best is None else best[0], on_iteration=keep,
                       progress=progress, **variant.options(start))
        sel = runner.take_selection()
        runs[name] = (runner.history_, runner.single_step_model_, models)
        start = start or {k: runner.history_[0][k] for k in ("train_nrmse_pct",
                                                             "val_nrmse_pct")}
        if best is None or sel["val"] < best[0]:  # beat the family's best (ties: earlier)
            best = (sel["val"], name, sel)
    _, name, selection = best
    history, ss_model, models = runs[name]
    est.history_, est.single_step_model_ = history, ss_model
    est.variant_ = name
    curves = {n: [h["val_nrmse_pct"] for h in r[0]] for n, r in runs.items()}
    est.variants_ = {n: {"val_curve": c, "best_iteration": int(min(range(len(c)),
                                                                   key=c.__getitem__)),
                         "best_val_pct": min(c), "iterations_run": len(c) - 1}
                     for n, c in curves.items()}
    for it in sorted(models):  # recordings see the winner's iterates, in order
        on_iteration(it, models[it])
    est.finish(t0, selection)
