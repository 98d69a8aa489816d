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
    """
    known = sorted(known)
    close = difflib.get_close_matches(name, known, n=3, cutoff=0.5)
    hint = f"did you mean {', '.join(repr(c) for c in close)}? " if close else ""
    return DadbenchError(
        f"unknown {kind} {name!r}: {hint}known {kind}s are: {', '.join(known)}"
    )
