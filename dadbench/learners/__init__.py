"""The learner registry: one place maps names to classes.

Built-in learners register here; third-party packages add theirs through the
``dadbench.learners`` entry-point group, with no edit to dadbench. In the plugin's
``pyproject.toml``::

    [project.entry-points."dadbench.learners"]
    my-learner = "my_pkg.module:MyLearner"

``MyLearner`` should subclass :class:`Learner` (or follow its contract: keyword-only
``__init__`` that only stores, ``fit(train, val, *, progress=None)`` returning self with a
fitted ``model_``); its ``description`` class attribute is what ``dadbench list`` shows.
A built-in name wins over a plugin of the same name; a plugin that fails to import is
listed with its error instead of breaking dadbench.
"""

from __future__ import annotations

from importlib.metadata import entry_points

from dadbench.errors import DadbenchError, unknown_name
from dadbench.learners.base import Learner
from dadbench.learners.bptt import BPTT
from dadbench.learners.dad import DaD
from dadbench.learners.lagged_error import LaggedError
from dadbench.learners.single_step import SingleStep
from dadbench.learners.variants import VARIANTS, make_variant

ENTRY_POINT_GROUP = "dadbench.learners"

_BUILTIN: dict[str, type[Learner]] = {}


def register(cls: type[Learner]) -> type[Learner]:
    """Class decorator / function adding a learner class under ``cls.name``."""
    if not cls.name:
        raise ValueError(f"{cls.__name__} has no name")
    _BUILTIN[cls.name] = cls
    return cls


for _cls in (SingleStep, DaD, LaggedError, BPTT, *VARIANTS):
    register(_cls)


def available_learners() -> dict[str, type[Learner]]:
    """Built-in learners plus those registered through entry points."""
    out = dict(_BUILTIN)
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in out:
            continue
        try:
            out[ep.name] = ep.load()
        except Exception as exc:  # a broken plugin must not break dadbench
            out[ep.name] = _broken(ep.name, exc)
    return out


def _broken(name, exc):
    class Broken(Learner):
        description = f"(failed to load: {type(exc).__name__}: {exc})"

        def __init__(self, **kw):
            raise DadbenchError(f"learner {name!r} failed to load ({exc}): fix or uninstall it")

    Broken.name = name
    return Broken


def get_learner_class(name: str) -> type[Learner]:
    learners = available_learners()
    if name not in learners:
        raise unknown_name("learner", name, learners)
    return learners[name]


def make_learner(name: str, **params) -> Learner:
    """Instantiate learner ``name`` with keyword parameters (unknown ones are an error)."""
    cls = get_learner_class(name)
    valid = cls._get_param_names()
    bad = sorted(set(params) - set(valid))
    if bad:
        raise DadbenchError(
            f"learner {name!r} has no parameter {bad[0]!r}: its parameters are "
            f"{', '.join(valid)}"
        )
    return cls(**params)


__all__ = ["Learner", "SingleStep", "DaD", "LaggedError", "BPTT", "make_variant", "register", "available_learners",
           "get_learner_class", "make_learner", "ENTRY_POINT_GROUP"]
