"""What defines a run: its configuration (hashed into the record's name) and its learner.

:func:`run_config` is the configuration of a run and of a sweep cell; the record's
``config_hash`` is its hash, so a sweep never reuses a record made under other settings.
Which parameter values stay out of it is decided here, not by the estimators:
:data:`HASH_NEUTRAL` names the parameters added after records were made, at the default
that reproduces the behaviour from before they existed. :func:`learner_spec` reads a
learner given by name or as an instance.
"""

from __future__ import annotations

from typing import Any

from dadbench._version import __version__
from dadbench.errors import DadbenchError
from dadbench.learners import DaD, Learner, get_learner_class
from dadbench.learners.dad_paper import DaDPaper
from dadbench.model.regressors import base_name

__all__ = ["HASH_NEUTRAL", "hash_neutral", "learner_spec", "run_config"]

#: (learner class, parameter) -> the default at which the parameter is left out of the run
#: configuration: the value that reproduces the behaviour from before it existed, so the
#: committed cells keep their hashes. A subclass (a registered variant) inherits its
#: class's entries.
HASH_NEUTRAL: dict[tuple[type, str], Any] = {
    (DaD, "refresh"): 1.0,
    (DaD, "solver"): "auto",
    (DaDPaper, "refresh"): 1.0,
}


def hash_neutral(cls: type, param: str, value: Any) -> bool:
    """Whether ``param = value`` of learner class ``cls`` stays out of the run config.

    Parameters
    ----------
    cls : type
        A learner class.
    param : str
        A parameter name.
    value : Any
        Its value.

    Returns
    -------
    bool
        True when ``value`` equals the one :data:`HASH_NEUTRAL` lists for ``param`` of
        ``cls`` or a class it derives from.
    """
    for k in cls.__mro__:
        if (k, param) in HASH_NEUTRAL:
            return bool(value == HASH_NEUTRAL[(k, param)])
    return False


def run_config(task, learner: str, *, seed: int = 0, trajectories: int | None = None,
               iterations: int | None = None, base: Any = "rff",
               base_params: dict | None = None, learner_params: dict | None = None) -> dict:
    """The configuration that defines a run (and a sweep cell); hashed into its name.

    Parameters
    ----------
    task : Task
        The task.
    learner : str
        The learner's registered name.
    seed : int
        Seeds the dataset and the learner.
    trajectories : int, optional
        The dataset's trajectory count (default: the task's).
    iterations : int, optional
        An iterative learner's iterations (default: the learner's).
    base : str or estimator
        The base regressor: a name, an import path or an object.
    base_params : dict, optional
        The base regressor's parameters.
    learner_params : dict, optional
        The learner's parameters (``--param``).

    Returns
    -------
    dict
        Task id and spec hash, learner, base and parameters (hash-neutral values left
        out), the resolved parameters, dadbench's version, seed and trajectory count.
    """
    cls = get_learner_class(learner)
    lp = dict(learner_params or {})
    if iterations is not None and "iterations" in cls._get_param_names():
        lp["iterations"] = int(iterations)
    # Every learner parameter, defaults included, and the package version: a change of a
    # default or of the code's version changes the hash, so a sweep never reuses a record
    # made under other defaults.
    # A parameter added later with a default that keeps the earlier behaviour is left out
    # at that default (HASH_NEUTRAL), so the cells made before it existed keep their hashes.
    try:
        resolved = {k: v for k, v in cls(**lp).get_params(deep=False).items()
                    if k not in ("base", "base_params", "random_state")
                    and not hash_neutral(cls, k, v)}
    except Exception:  # bad parameters are reported by the caller's own checks
        resolved = dict(lp)
    return {
        "task_id": task.id,
        "spec_hash": task.spec_hash,
        "learner": learner,
        "base": base_name(base),
        "base_params": dict(base_params or {}),
        "learner_params": lp,
        "resolved_params": {k: v if isinstance(v, str | int | float | bool | type(None))
                            else repr(v) for k, v in resolved.items()},
        "dadbench_version": __version__,
        "seed": int(seed),
        "trajectories": int(trajectories or task.spec.simulation.trajectories),
    }


def learner_spec(learner, *, base: Any = "rff", base_params: dict | None = None,
                 learner_params: dict | None = None) -> tuple[str, Any, dict | None, dict]:
    """The run options of a learner given by name (with options) or as an instance.

    An instance's own parameters are used and the options stay at their defaults; its
    ``learner_params`` are the parameters it sets away from its class's defaults, as
    ``dadbench run --param`` would pass them.

    Parameters
    ----------
    learner : str or Learner
        A registered name, or an unfitted learner instance.
    base : str or estimator
        The base regressor: a name, an import path or an object.
    base_params : dict, optional
        The base regressor's parameters.
    learner_params : dict, optional
        The learner's parameters (``--param``).

    Returns
    -------
    tuple
        ``(name, base, base_params, learner_params)``.

    Raises
    ------
    DadbenchError
        Not a name or a dadbench Learner, an unregistered instance, or an instance
        given options as well.
    """
    if isinstance(learner, str):
        return learner, base, base_params, dict(learner_params or {})
    if not isinstance(learner, Learner):
        raise DadbenchError(f"learner: expected a registered name or a dadbench Learner, got "
                            f"{type(learner).__name__}: pass e.g. 'dad' or DaD()")
    if not learner.name:
        raise DadbenchError(f"learner {type(learner).__name__} has no registered name: "
                            "register it (dadbench.learners.register)")
    if not (isinstance(base, str) and base == "rff") or base_params or learner_params:
        raise DadbenchError("a learner instance carries its own base and parameters: set "
                            "them on the instance, not as base=/base_params=/learner_params=")
    params = learner.get_params(deep=False)
    base, bp = params.pop("base", "rff"), params.pop("base_params", None)
    params.pop("random_state", None)
    defaults = type(learner)().get_params(deep=False)
    lp = {k: v for k, v in params.items() if k not in defaults or v != defaults[k]}
    return learner.name, base, bp, lp


