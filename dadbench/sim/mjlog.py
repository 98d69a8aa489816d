"""MuJoCo's own warnings, captured: one summarised line instead of one print per step.

By default MuJoCo prints every warning (``WARNING: Nan, Inf or huge value in QACC ...``,
about 200 lines for a diverging batch) to stdout and appends it to ``MUJOCO_LOG.TXT``
in the working folder. Importing this module installs a handler
(``mujoco.set_mju_user_warning``) that only counts them, so nothing is printed and no log
file is written. :func:`captured` then turns what a block collected into at most one
Python warning (``dadbench: warning: MuJoCo warned N times ...`` on the command line).
"""

from __future__ import annotations

import contextlib
import threading
import warnings

import mujoco

_LOCK = threading.Lock()
_SEEN: list[str] = []  # the first _MAX_KEPT messages since the last drain
_COUNT = [0]  # how many since the last drain
_MAX_KEPT = 50


def _collect(msg: str) -> None:
    with _LOCK:
        _COUNT[0] += 1
        if len(_SEEN) < _MAX_KEPT:
            _SEEN.append(str(msg))


def install() -> None:
    """Route MuJoCo's warnings to the collector (idempotent; done at import)."""
    mujoco.set_mju_user_warning(_collect)


def drain() -> tuple[int, list[str]]:
    """How many warnings came since the last call, and the first of them (then forget).

    Returns
    -------
    count : int
    msgs : list of str
    """
    with _LOCK:
        out = (_COUNT[0], list(_SEEN))
        _SEEN.clear()
        _COUNT[0] = 0
    return out


def summary(count: int, msgs: list[str]) -> str:
    """One line: the count and the first distinct messages, without their step-specific tail.

    The tail is ``Time = ...``.

    Parameters
    ----------
    count : int
        Warnings.
    msgs : list of str
        Their first messages.

    Returns
    -------
    str
    """
    kinds: list[str] = []
    for m in msgs:
        head = m.split(" Time =")[0].strip()
        if head not in kinds:
            kinds.append(head)
    shown = "; ".join(kinds[:2]) + (f"; +{len(kinds) - 2} more kinds" if len(kinds) > 2 else "")
    return f"MuJoCo warned {count} time{'s' * (count != 1)} during simulation ({shown})"


@contextlib.contextmanager
def captured(*, quiet_on_error: bool = True):
    """Collect MuJoCo's warnings in the block; on success, emit one summarising warning.

    When the block raises (a :class:`~dadbench.errors.DivergenceError`, say), its error
    line already says what went wrong, so the warnings are dropped unless
    ``quiet_on_error`` is false.

    Parameters
    ----------
    quiet_on_error : bool
        Drop the warnings when the block raises.
    """
    install()
    drain()
    try:
        yield
    except BaseException:
        count, msgs = drain()
        if count and not quiet_on_error:
            warnings.warn(summary(count, msgs), stacklevel=3)
        raise
    count, msgs = drain()
    if count:
        warnings.warn(summary(count, msgs), stacklevel=3)


install()
