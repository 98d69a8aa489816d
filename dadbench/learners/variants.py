"""Named variants: an existing learner with other defaults, registered under its own name.

A variant is a real subclass (so ``clone``, pickling and ``get_params`` work) whose
``__init__`` has the same keyword-only parameters as its parent, with some defaults
changed. ``dadbench run --learner single-step-ms`` is then the same as
``--learner single-step --param tune=multi-step-val``, but shows up in ``dadbench list``
and on the leaderboard under its own name.

The former ``dad-first`` variant (Algorithm 1 from x_0 only, no filter) is gone:
``dad-paper`` replaces it (:mod:`dadbench.learners.dad_paper`; with both of its filters
off it is the same loop).
"""

from __future__ import annotations

import inspect
import sys

from dadbench.learners.base import Learner, register
from dadbench.learners.single_step import SingleStep


def make_variant(parent: type[Learner], name: str, description: str, *, qualname: str,
                 **defaults) -> type[Learner]:
    """Subclass ``parent`` with changed constructor defaults.

    Parameters
    ----------
    parent : Learner subclass
        The learner it varies.
    name : str
        Registry name of the variant.
    description : str
        One line for ``dadbench list``.
    qualname : str
        Python class name (the class is made a global of this module so it pickles).
    **defaults
        New default values; each must be a parameter of ``parent``.

    Returns
    -------
    type

    Raises
    ------
    TypeError
        A default that is no parameter of ``parent``.
    """
    sig = inspect.signature(parent.__init__)
    bad = set(defaults) - set(sig.parameters)
    if bad:
        raise TypeError(f"{parent.__name__} has no parameter(s) {sorted(bad)}")
    params = [p.replace(default=defaults.get(p.name, p.default)) if p.name != "self" else p
              for p in sig.parameters.values()]
    names = [p.name for p in params if p.name != "self"]
    init_defaults = {p.name: p.default for p in params if p.name != "self"}

    def __init__(self, **kwargs):
        unknown = set(kwargs) - set(names)
        if unknown:
            raise TypeError(f"{name}: unexpected parameter(s) {sorted(unknown)}")
        for n in names:
            setattr(self, n, kwargs.get(n, init_defaults[n]))

    __init__.__signature__ = sig.replace(parameters=params)
    __init__.__qualname__ = f"{qualname}.__init__"
    doc = (f"``{name}``: {description}.\n\n{parent.__name__} with defaults "
           + ", ".join(f"``{k}={v!r}``" for k, v in defaults.items())
           + f"; see :class:`{parent.__module__}.{parent.__name__}` for the parameters.")
    cls = type(qualname, (parent,), {"__init__": __init__, "name": name,
                                     "description": description, "__doc__": doc,
                                     "__module__": __name__})
    setattr(sys.modules[__name__], qualname, cls)
    return cls


SingleStepMS = register(make_variant(
    SingleStep, "single-step-ms",
    "single-step baseline tuned on multi-step validation error (the stronger baseline)",
    qualname="SingleStepMS", tune="multi-step-val"))

VARIANTS = (SingleStepMS,)
