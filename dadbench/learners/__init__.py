"""The learners, and the registry that maps names to them.

Every module of this package is imported here, and each registers its learners with
:func:`~dadbench.learners.base.register`: a new built-in learner is one new file.
Third-party packages add theirs through the ``dadbench.learners`` entry-point group, with
no edit to dadbench. In the plugin's ``pyproject.toml``::

    [project.entry-points."dadbench.learners"]
    my-learner = "my_pkg.module:MyLearner"

``MyLearner`` should subclass :class:`Learner` (or follow its contract: keyword-only
``__init__`` that only stores, ``fit(train, val, *, progress=None)`` returning self with a
fitted ``model_``); its ``description`` class attribute is what ``dadbench list`` shows.
A built-in name wins over a plugin of the same name; a plugin that fails to import is
listed with its error (:func:`broken_learners`) instead of breaking dadbench.
"""

from __future__ import annotations

import importlib
import pkgutil

from dadbench.errors import DadbenchError
from dadbench.learners.base import LEARNERS, IterativeLearner, Learner, register
from dadbench.learners.bptt import BPTT
from dadbench.learners.dad import DaD
from dadbench.learners.lagged_error import LaggedError
from dadbench.learners.single_step import SingleStep
from dadbench.learners.variants import make_variant
from dadbench.registry import Registry

for _mod in pkgutil.iter_modules(__path__):  # each module registers its own learners
    importlib.import_module(f"{__name__}.{_mod.name}")

ENTRY_POINT_GROUP = "dadbench.learners"

#: The order ``dadbench list`` and the default sweep show the built-ins in (others follow).
_LISTING = ("single-step", "dad", "lagged-error", "bptt", "dad-paper", "single-step-ms",
            "scheduled-sampling", "trajectory", "narx", "multistep-nn")


def _registry() -> Registry:
    """The built-ins plus the entry points installed now (read on every call)."""
    rank = {n: i for i, n in enumerate(_LISTING)}
    reg: Registry = Registry("learner", group=ENTRY_POINT_GROUP)
    for name in sorted(LEARNERS.names(), key=lambda n: rank.get(n, len(rank))):
        reg.register(name, LEARNERS.get(name))
    return reg


def available_learners() -> dict[str, type[Learner]]:
    """Built-in learners plus those registered through entry points.

    A plugin that fails to load is a placeholder class whose ``description`` is
    ``"(failed to load: ...)"`` and whose construction raises; :func:`broken_learners`
    lists those.

    Returns
    -------
    dict
        Name -> learner class.
    """
    reg = _registry()
    out = {n: reg.get(n) for n in reg.names()}
    out.update({n: _broken(n, err) for n, err in reg.broken().items()})
    return out


def broken_learners() -> dict[str, str]:
    """Entry-point learners that failed to load: name to error.

    Returns
    -------
    dict
    """
    return _registry().broken()


def _broken(name: str, err: str) -> type[Learner]:
    class Broken(Learner):
        description = f"(failed to load: {err})"

        def __init__(self, **kw):
            raise DadbenchError(f"learner {name!r} failed to load ({err}): fix or uninstall it")

    Broken.name = name
    return Broken


def get_learner_class(name: str) -> type[Learner]:
    """The class of learner ``name``; an unknown or broken name is a one-line error.

    Parameters
    ----------
    name : str
        A registered or entry-point learner name.

    Returns
    -------
    type

    Raises
    ------
    DadbenchError
        For an unknown or broken name.
    """
    return _registry().get(name)


def make_learner(name: str, **params) -> Learner:
    """Instantiate learner ``name`` with keyword parameters (unknown ones are an error).

    Parameters
    ----------
    name : str
        The learner's name.
    **params
        Its constructor parameters.

    Returns
    -------
    Learner

    Raises
    ------
    DadbenchError
        A parameter the learner does not have (or an unknown name).
    """
    cls = get_learner_class(name)
    valid = cls._get_param_names()
    bad = sorted(set(params) - set(valid))
    if bad:
        raise DadbenchError(
            f"learner {name!r} has no parameter {bad[0]!r}: its parameters are "
            f"{', '.join(valid)}"
        )
    return cls(**params)


__all__ = ["Learner", "IterativeLearner", "SingleStep", "DaD", "LaggedError", "BPTT",
           "make_variant", "register", "available_learners", "broken_learners",
           "get_learner_class", "make_learner", "ENTRY_POINT_GROUP", "LEARNERS"]
