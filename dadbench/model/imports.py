"""A base regressor named by import path (``--base package.module:Class``), checked first.

:func:`import_regressor_class` resolves the path and proves, *before anything is called or
instantiated*, that it names a class that is a scikit-learn regressor: a subclass of
``sklearn.base.RegressorMixin``, or a class whose ``__sklearn_tags__`` /
``_estimator_type`` says ``"regressor"`` (xgboost's and lightgbm's regressors are both).
So ``sklearn.cluster:KMeans`` (it predicts cluster labels) and ``subprocess:Popen`` (a
callable that would run a program) are refused with one line, and never called.
"""

from __future__ import annotations

import importlib
import inspect

from sklearn.base import RegressorMixin

from dadbench.errors import DadbenchError


def import_object(path: str):
    """The object at ``path``; imports the module.

    Parameters
    ----------
    path : str
        ``module:attr`` or ``module.attr``.

    Returns
    -------
    object

    Raises
    ------
    DadbenchError
        When ``path`` is no import path, or its module or attribute does not exist.
    """
    if ":" in path:
        mod_name, attr = path.split(":", 1)
    else:
        mod_name, _, attr = path.rpartition(".")
    if not mod_name or not attr:
        raise DadbenchError(f"base regressor {path!r} is not an import path: write "
                            "'package.module:Class'")
    try:
        mod = importlib.import_module(mod_name)
    except ImportError as exc:
        raise DadbenchError(
            f"base regressor {path!r}: cannot import module {mod_name!r} ({exc}): "
            "check the spelling or install the package"
        ) from None
    try:
        obj = mod
        for part in attr.split("."):
            obj = inspect.getattr_static(obj, part) if isinstance(obj, type) \
                else getattr(obj, part)
    except AttributeError:
        raise DadbenchError(
            f"base regressor {path!r}: module {mod_name!r} has no attribute {attr!r}: "
            "check the class name"
        ) from None
    return obj


def _kind(cls: type) -> str | None:
    """What scikit-learn would call ``cls`` ("regressor", "classifier", ...).

    Read from its class attributes only.
    """
    for mixin, name in (("ClassifierMixin", "classifier"), ("ClusterMixin", "clusterer"),
                        ("TransformerMixin", "transformer"), ("OutlierMixin", "outlier detector"),
                        ("DensityMixin", "density estimator")):
        if any(b.__name__ == mixin and b.__module__.startswith("sklearn.")
               for b in cls.__mro__):
            return name
    return getattr(cls, "_estimator_type", None) if isinstance(
        inspect.getattr_static(cls, "_estimator_type", None), str) else None


def is_regressor_class(cls: type) -> bool:
    """Whether the class ``cls`` is a scikit-learn regressor (nothing is called).

    Parameters
    ----------
    cls : type
        The class to check.

    Returns
    -------
    bool
    """
    if issubclass(cls, RegressorMixin):
        return True
    return _kind(cls) == "regressor"


def import_regressor_class(path: str) -> type:
    """The regressor class at ``path``, checked (class, fit/predict, regressor) before use.

    Parameters
    ----------
    path : str
        ``module:Class`` or ``module.Class``.

    Returns
    -------
    type

    Raises
    ------
    DadbenchError
        When ``path`` names no class, a class without fit/predict, or no regressor.
    """
    obj = import_object(path)
    if not isinstance(obj, type):
        what = "a function" if callable(obj) else f"a {type(obj).__name__}"
        raise DadbenchError(f"base regressor {path!r} is not a class (it is {what}): name a "
                            "regressor class, e.g. sklearn.ensemble:ExtraTreesRegressor")
    if not (callable(getattr(obj, "fit", None)) and callable(getattr(obj, "predict", None))):
        raise DadbenchError(f"base regressor {path!r} has no fit/predict methods: name a "
                            "regressor class, e.g. sklearn.ensemble:ExtraTreesRegressor")
    if not is_regressor_class(obj):
        kind = _kind(obj)
        it = f" (it is a scikit-learn {kind})" if kind else ""
        raise DadbenchError(
            f"base regressor {path!r} is not a scikit-learn regressor{it}: name a regressor "
            "class (a subclass of sklearn.base.RegressorMixin), e.g. "
            "sklearn.ensemble:ExtraTreesRegressor")
    return obj
