"""Click parameter types and shared options of the ``dadbench`` command line.

A bad value raises :class:`~dadbench.errors.DadbenchError`, so the CLI prints it as its
usual one line ``dadbench: error: <problem>: <fix>`` with exit code 2.
"""

from __future__ import annotations

import json
import math
import os
import signal
import threading
from pathlib import Path
from typing import Any

import click

from dadbench.budget import (
    FRAMES_ENV,
    MAX_SEED,
    MEMORY_ENV,
    STEPS_ENV,
    check_seed,
    parse_count,
    parse_gigabytes,
)
from dadbench.errors import DadbenchError
from dadbench.paths import RUNS_DIR

_NOTHING = object()


def parse_value(text: str) -> Any:
    """A ``NAME=VALUE`` value: JSON when it parses, else true/false/none, else the text.

    Parameters
    ----------
    text : str
        The value's text.

    Returns
    -------
    object
    """
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        low = text.lower()
        if low in ("true", "false"):
            return low == "true"
        if low in ("none", "null"):
            return None
        return text


#: Exit codes after Ctrl-C (SIGINT) and SIGTERM: 128 + the signal's number, as a shell does.
SIGINT_EXIT, SIGTERM_EXIT = 130, 143


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where SIGINT's KeyboardInterrupt would be.

    The same cleanup follows (the ``--out`` / cache folders a failed run made are
    removed, temporaries deleted).
    """


def _raise_terminated(signum, frame):
    raise Terminated()


def treat_sigterm_as_sigint():
    """Make SIGTERM raise :class:`Terminated` in the main thread.

    Returns
    -------
    handler or None
        The old handler (``None`` off the main thread, where no handler can be set).
    """
    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, _raise_terminated)


def restore_sigterm(old) -> None:
    """Put back the SIGTERM handler :func:`treat_sigterm_as_sigint` replaced.

    Parameters
    ----------
    old : handler or None
        Its return value (``None``: nothing to restore).
    """
    if old is not None:
        signal.signal(signal.SIGTERM, old)


def interrupt_exit_code(exc: BaseException) -> int:
    """143 for SIGTERM, 130 for Ctrl-C (click's Abort wraps the KeyboardInterrupt).

    Parameters
    ----------
    exc : BaseException
        The interrupt.

    Returns
    -------
    int
    """
    seen = exc
    while seen is not None:
        if isinstance(seen, Terminated):
            return SIGTERM_EXIT
        seen = seen.__context__
    return SIGINT_EXIT


def hoist_debug(argv: list[str]) -> list[str]:
    """Move ``--debug`` to the front, so it works after the command too.

    As in ``dadbench run ... --debug``; arguments after ``--`` are left alone.

    Parameters
    ----------
    argv : list of str
        The arguments.

    Returns
    -------
    list of str
    """
    end = argv.index("--") if "--" in argv else len(argv)
    if "--debug" not in argv[:end]:
        return argv
    return ["--debug", *(a for a in argv[:end] if a != "--debug"), *argv[end:]]


class KeyValue(click.ParamType):
    """``name=value`` -> ``(name, value)``; use with ``multiple=True`` and ``dict(...)``.

    Parameters
    ----------
    option : str
        The flag, for messages.
    """

    name = "name=value"

    def __init__(self, option: str):
        self.option = option

    def convert(self, value, param, ctx):
        """``(name, value)`` of one ``name=value`` (the value by :func:`parse_value`).

        Parameters
        ----------
        value : str or object
            The text given (or an already converted value).
        param : click.Parameter or None
            The option.
        ctx : click.Context or None
            The context.

        Returns
        -------
        tuple

        Raises
        ------
        DadbenchError
            No ``=``, no name, or a non-finite number.
        """
        if isinstance(value, tuple):
            return value
        if "=" not in value:
            raise DadbenchError(f"{self.option} {value!r} must look like name=value: write "
                                f"e.g. {self.option} alpha=0.01")
        k, v = value.split("=", 1)
        if not k.strip():
            raise DadbenchError(f"{self.option} {value!r} has no name before '=': write "
                                "name=value")
        got = parse_value(v.strip())
        if _has_nonfinite(got):
            raise DadbenchError(f"{self.option} {value!r}: {v.strip()!r} is not a finite "
                                "number: give a finite value")
        return k.strip(), got


def _has_nonfinite(v: Any) -> bool:
    if isinstance(v, float):
        return not math.isfinite(v)
    if isinstance(v, list):
        return any(_has_nonfinite(x) for x in v)
    if isinstance(v, dict):
        return any(_has_nonfinite(x) for x in v.values())
    return False


class CommaList(click.ParamType):
    """``a,b`` -> ``["a", "b"]``; a list that names nothing (``""``, ``","``) is an error.

    Parameters
    ----------
    all_value : object, optional
        When given, ``"all"`` converts to it (``None``: every default member). An empty
        list never means "everything": leave the option out for that.
    """

    name = "list"

    def __init__(self, all_value: Any = _NOTHING):
        self.all_value = all_value

    def convert(self, value, param, ctx):
        """The list of names.

        Parameters
        ----------
        value : str or object
            The text given (or an already converted value).
        param : click.Parameter or None
            The option.
        ctx : click.Context or None
            The context.

        Returns
        -------
        list of str or object

        Raises
        ------
        DadbenchError
            A list that names nothing.
        """
        if isinstance(value, list):
            return value
        text = str(value)
        if self.all_value is not _NOTHING and text.strip().lower() == "all":
            return self.all_value
        out = [p.strip() for p in text.split(",") if p.strip()]
        if not out:
            flag = f"--{param.name}" if param is not None and param.name else "the list"
            raise DadbenchError(f"{flag} {text!r} names nothing (an empty list is an error, "
                                "not 'everything'): give comma-separated names, or leave "
                                "the option out (or give 'all') for the default")
        return out


class IndexList(click.ParamType):
    """``0,3`` -> ``[0, 3]``: test trajectory indices (use with ``multiple=True``).

    Parameters
    ----------
    option : str
        The flag, for messages.
    """

    name = "indices"

    def __init__(self, option: str):
        self.option = option

    def convert(self, value, param, ctx):
        """The list of indices.

        Parameters
        ----------
        value : str or object
            The text given (or an already converted value).
        param : click.Parameter or None
            The option.
        ctx : click.Context or None
            The context.

        Returns
        -------
        list of int

        Raises
        ------
        DadbenchError
            A part that is not an integer.
        """
        if isinstance(value, list):
            return value
        out = []
        for part in str(value).split(","):
            if part.strip():
                try:
                    out.append(int(part))
                except ValueError:
                    raise DadbenchError(f"{self.option} {part!r} is not an integer: give "
                                        "test trajectory indices, e.g. 0,3") from None
        return out


class RrdPath(click.Path):
    """A file path that must end in ``.rrd`` (a rerun recording)."""

    def __init__(self):
        super().__init__(dir_okay=False)

    def convert(self, value, param, ctx):
        """The path, checked for its ``.rrd`` suffix.

        Parameters
        ----------
        value : str or object
            The text given (or an already converted value).
        param : click.Parameter or None
            The option.
        ctx : click.Context or None
            The context.

        Returns
        -------
        str

        Raises
        ------
        DadbenchError
            Another suffix.
        """
        value = super().convert(value, param, ctx)
        if Path(value).suffix != ".rrd":
            raise DadbenchError(f"recording path {value!r} must end in .rrd: e.g. --out "
                                "run.rrd")
        return value


#: The most seeds one sweep takes (each seed is a dataset per task, and a cell per learner).
MAX_SEEDS = 10_000


def parse_seeds(text: str | int) -> list[int]:
    """``"5"`` -> seeds 0..4; ``"0,3,7"`` -> those; ``"2-5"`` -> 2..5.

    Seeds are integers >= 0; a range runs upwards; at most :data:`MAX_SEEDS` seeds.

    Parameters
    ----------
    text : str or int
        The ``--seeds`` value.

    Returns
    -------
    list of int

    Raises
    ------
    DadbenchError
        An empty list, a bad or too large seed, a downward range, or too many seeds.
    """
    s = str(text).strip()
    usage = "give a count (5), a list (0,3,7) or a range (2-5)"
    if not s:
        raise DadbenchError(f"--seeds {text!r} names no seed (an empty list is an error): "
                            f"{usage}")
    if s.startswith("-") and s[1:].strip().isdigit():
        raise DadbenchError(f"--seeds {text!r}: seeds are non-negative integers: {usage}")
    try:
        if "," in s:
            parts = [int(p) for p in s.split(",") if p.strip()]
            if not parts:
                raise ValueError
            lo, hi, n = min(parts), max(parts), len(set(parts))
        elif "-" in s[1:]:
            a, b = s[0] + s[1:].split("-", 1)[0], s[1:].split("-", 1)[1]
            lo, hi = int(a), int(b)
            if hi < lo:
                raise DadbenchError(f"--seeds {text!r}: the range ends below its start: "
                                    f"write it upwards, e.g. {hi}-{lo}")
            n = hi - lo + 1
        else:
            lo = hi = 0
            n = int(s)
            if n < 1:
                raise DadbenchError(f"--seeds {text!r}: need at least one seed: {usage}")
    except ValueError:
        raise DadbenchError(f"--seeds {text!r}: {usage}") from None
    if lo < 0:
        raise DadbenchError(f"--seeds {text!r}: seeds are non-negative integers: {usage}")
    if hi > MAX_SEED:
        raise DadbenchError(f"--seeds {text!r}: seed {hi} is above {MAX_SEED} (2**32 - 1, "
                            f"the largest seed every base regressor takes): {usage}")
    if n > MAX_SEEDS:
        raise DadbenchError(f"--seeds {text!r} is {n} seeds, more than {MAX_SEEDS}: run fewer "
                            "seeds, or several sweeps over seed ranges (e.g. 0-999)")
    if "," in s:
        return sorted(set(parts))
    return list(range(lo, hi + 1)) if "-" in s[1:] else list(range(n))


class Seeds(click.ParamType):
    """``--seeds``: a count, a list or a range (:func:`parse_seeds`)."""

    name = "seeds"

    def convert(self, value, param, ctx):
        """The seeds (:func:`parse_seeds`).

        Parameters
        ----------
        value : str or object
            The text given (or an already converted value).
        param : click.Parameter or None
            The option.
        ctx : click.Context or None
            The context.

        Returns
        -------
        list of int
        """
        return value if isinstance(value, list) else parse_seeds(value)


# --------------------------------------------------------------------------------------
# options that several commands share
# --------------------------------------------------------------------------------------
task_option = click.option(
    "--task", "-t", required=True,
    help="Task id (pendulum-v0), name (pendulum) or path to a TOML file.")
def _check_seed(ctx, param, value):
    check_seed(value)  # above 2**32 - 1: one line naming --seed, before any other check
    return value


seed_option = click.option("--seed", "-s", type=click.IntRange(min=0), default=0,
                           callback=_check_seed, show_default=True,
                           help="Seeds the dataset and the learner (0 to 2**32 - 1).")
trajectories_option = click.option(
    "--trajectories", "-k", type=click.IntRange(min=4), default=None,
    help="Override the task's trajectory count (quick runs).")
base_option = click.option("--base", "-b", default="rff", show_default=True,
                           help="Base regressor: rff, linear, mlp, sindy, ensemble (dadbench list shows them), "
                           "or module:Class.")
quiet_option = click.option("--quiet", "-q", is_flag=True, help="No progress bars.")
#: One BLAS thread by default, as every sweep worker: measured faster on a small shared
#: machine (benchmarks/blas_speed.py; the numbers are in docs/performance.md).
blas_option = click.option("--blas-threads", type=click.IntRange(min=1), default=1,
                           show_default=True,
                           help="BLAS threads for each fit (1 is fastest on 2 cores, measured).")
cache_option = click.option("--cache-dir", type=click.Path(file_okay=False), default=None,
                            help="Dataset cache folder (default: $DADBENCH_CACHE or the user "
                                 "cache dir).")


def _set_memory_limit(ctx, param, value):
    if value is not None:
        parse_gigabytes(value, where="--max-memory")
        os.environ[MEMORY_ENV] = str(value)  # read by the budget check, here and in workers


def _set_count_limit(env: str, flag: str):
    def callback(ctx, param, value):
        if value is not None:
            parse_count(value, where=flag)
            os.environ[env] = str(value)  # read by the budget check, here and in workers
    return callback


_memory = click.option(
    "--max-memory", metavar="GB", default=None, expose_value=False, callback=_set_memory_limit,
    help="Memory a run may use, in GB (default: 80% of this machine's; or $DADBENCH_MAX_MEMORY).")
_steps = click.option(
    "--max-steps", metavar="N", default=None, expose_value=False,
    callback=_set_count_limit(STEPS_ENV, "--max-steps"),
    help="MuJoCo steps a dataset may simulate (default 1e9; or $DADBENCH_MAX_STEPS).")
_frames = click.option(
    "--max-frames", metavar="N", default=None, expose_value=False,
    callback=_set_count_limit(FRAMES_ENV, "--max-frames"),
    help="Frames a video dataset may render (default 1e6; or $DADBENCH_MAX_FRAMES).")


def memory_option(f):
    """``--max-memory GB``, ``--max-steps N``, ``--max-frames N``: the cost bounds.

    See :mod:`dadbench.budget`; each sets its environment variable
    (``DADBENCH_MAX_MEMORY``, ...), so sweep workers see it too. They take no part in a
    command's arguments.

    Parameters
    ----------
    f : callable
        The command.

    Returns
    -------
    callable
    """
    return _memory(_steps(_frames(f)))


def iterations_option(help: str = "DaD iterations (learners that iterate)."):
    """``--iterations / -n``, a non-negative count (default: the learner's).

    Parameters
    ----------
    help : str
        Its help text.

    Returns
    -------
    callable
        The click decorator.
    """
    return click.option("--iterations", "-n", type=click.IntRange(min=0), default=None,
                        help=help)


def kv_option(flag: str, dest: str, help: str):
    """A repeatable ``NAME=VALUE`` option (``dict(value)`` in the command).

    Parameters
    ----------
    flag : str
        The flag.
    dest : str
        The command's argument name.
    help : str
        Its help text.

    Returns
    -------
    callable
        The click decorator.
    """
    return click.option(flag, dest, multiple=True, metavar="NAME=VALUE", type=KeyValue(flag),
                        help=help)


def folder_option(*decls: str, help: str, default: Path = RUNS_DIR):
    """A folder option whose default is one of the results folders.

    Parameters
    ----------
    *decls : str
        The flag's declarations (names, destination).
    help : str
        Its help text.
    default : Path
        The default folder.

    Returns
    -------
    callable
        The click decorator.
    """
    return click.option(*decls, type=click.Path(file_okay=False), default=str(default),
                        show_default=True, help=help)
