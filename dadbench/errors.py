"""Errors that reach the user as one clear line.

Every problem caused by user input (an unknown name, a malformed file, an impossible
value) raises :class:`DadbenchError` with a message that names the problem *and* the
fix. The CLI prints it on one line and exits with :attr:`DadbenchError.exit_code`
(2 for usage errors), without a traceback unless ``--debug`` is given.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class DadbenchError(Exception):
    """A problem the user can fix; its message is shown as one line."""

    exit_code = 2


class DivergenceError(DadbenchError):
    """A simulation (not a learned model) produced non-finite states."""

    exit_code = 1


def unknown_name(kind: str, name: str, known: Iterable[str]) -> DadbenchError:
    """Build the error for an unknown task / learner / regressor name.

    The message lists close matches first, then every known name.

    Parameters
    ----------
    kind : str
        What the name is of ("task", "learner", ...).
    name : str
        The unknown name.
    known : iterable of str
        The known names.

    Returns
    -------
    DadbenchError
    """
    known = sorted(known)
    close = difflib.get_close_matches(name, known, n=3, cutoff=0.5)
    hint = f"did you mean {', '.join(repr(c) for c in close)}? " if close else ""
    return DadbenchError(
        f"unknown {kind} {name!r}: {hint}known {kind}s are: {', '.join(known)}"
    )


class InvalidParameterError(DadbenchError, ValueError):
    """A learner or regressor parameter outside its declared constraints."""


def first_line(exc: BaseException, default: str | None = None) -> str:
    """The first line of ``str(exc)`` (or ``default``, or the exception's class name).

    Parameters
    ----------
    exc : BaseException
        The exception.
    default : str or None
        Used when the message is empty.

    Returns
    -------
    str
    """
    lines = str(exc).strip().splitlines()
    return lines[0] if lines else (default if default is not None else type(exc).__name__)


def from_pydantic(exc, *, where: str, prefix: str = "", owner: str | None = None,
                  count_more: bool = True) -> DadbenchError:
    """One line for a pydantic ``ValidationError``: the file, the key and the fix.

    Parameters
    ----------
    exc : pydantic.ValidationError
        The error.
    where : str
        What was being read (a file path), the start of the message.
    prefix : str
        Prepended to the key path, e.g. ``"policy."``.
    owner : str or None
        What the table belongs to, e.g. ``"policy type 'filtered'"``: named in the
        unknown-key and missing-key messages.
    count_more : bool
        Append ``(+N more problems)`` when pydantic found several.

    Returns
    -------
    DadbenchError
    """
    errs = exc.errors()
    err = errs[0]
    loc = prefix + (".".join(str(p) for p in err["loc"]) or "(top level)")
    of = f" for {owner}" if owner else ""
    if err["type"] == "extra_forbidden":
        text = f"{where}: unknown key {loc!r}{of}: remove it or check its spelling"
    elif err["type"] == "missing":
        text = f"{where}: missing required key {loc!r}{of}: add it"
    else:
        val = err.get("input")
        shown = f" (got {val!r})" if not isinstance(val, dict | list) else ""
        msg = err["msg"].removeprefix("Value error, ")
        fix = "" if ": " in msg else ": fix the value"
        text = f"{where}: key {loc!r}: {msg}{shown}{fix}"
    if count_more and len(errs) > 1:
        text += f" (+{len(errs) - 1} more problems)"
    return DadbenchError(text)
