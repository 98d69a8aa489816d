"""Helpers shared by the two envs: spaces, argument checks, reward and termination hooks."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from gymnasium import spaces

from dadbench.errors import DadbenchError

RewardFn = Callable[[np.ndarray, np.ndarray, np.ndarray], float]
TerminationFn = Callable[[np.ndarray], bool]


def obs_space(d: int) -> spaces.Box:
    """The observation space: an unbounded float64 ``Box`` of shape (d,).

    Parameters
    ----------
    d : int
        State width.

    Returns
    -------
    gymnasium.spaces.Box
    """
    return spaces.Box(-np.inf, np.inf, shape=(d,), dtype=np.float64)


def box(lo: np.ndarray, hi: np.ndarray) -> spaces.Box:
    """A float64 ``Box`` from ``lo`` to ``hi``.

    Parameters
    ----------
    lo : array
        Lower bounds.
    hi : array
        Upper bounds.

    Returns
    -------
    gymnasium.spaces.Box
    """
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    return spaces.Box(lo, hi, shape=lo.shape, dtype=np.float64)


def check_action(action, n: int, where: str) -> np.ndarray:
    """The action as a float64 array of shape (n,).

    Parameters
    ----------
    action : array-like
        The action.
    n : int
        The action space's width.
    where : str
        Names the env in errors.

    Returns
    -------
    (n,) array

    Raises
    ------
    DadbenchError
        An action of another size.
    """
    a = np.asarray(action, dtype=np.float64)
    if a.size != n:
        raise DadbenchError(f"{where}: the action has {a.size} values, the action space "
                            f"{n}: pass an array of shape ({n},)")
    return a.reshape(n)


def reset_option(options: dict | None, key: str, owner: str):
    """The one reset option ``owner`` takes (or None); any other key is an error.

    Parameters
    ----------
    options : dict or None
        ``reset``'s options.
    key : str
        The option taken.
    owner : str
        The env, for the message.

    Returns
    -------
    object or None

    Raises
    ------
    DadbenchError
        Another key.
    """
    options = dict(options or {})
    value = options.pop(key, None)
    if options:
        raise DadbenchError(f"unknown reset option {next(iter(options))!r}: {owner} takes "
                            f"only {key!r}")
    return value


def check_hooks(reward_fn, termination_fn) -> None:
    """Refuse hooks that are neither callables nor None.

    Parameters
    ----------
    reward_fn : callable or None
        The reward hook.
    termination_fn : callable or None
        The termination hook.

    Raises
    ------
    DadbenchError
        A hook that is not callable.
    """
    for name, fn in (("reward_fn", reward_fn), ("termination_fn", termination_fn)):
        if fn is not None and not callable(fn):
            raise DadbenchError(f"{name} must be a callable or None, got "
                                f"{type(fn).__name__}: pass a function")


def check_max_steps(max_steps, default: int) -> int:
    """``max_steps`` as a positive int, ``default`` for None.

    Parameters
    ----------
    max_steps : int or None
        The value given.
    default : int
        The value for None.

    Returns
    -------
    int

    Raises
    ------
    DadbenchError
        Not a positive integer.
    """
    if max_steps is None:
        return default
    if isinstance(max_steps, bool) or not isinstance(max_steps, int | np.integer) \
            or max_steps < 1:
        raise DadbenchError(f"max_steps must be a positive integer, got {max_steps!r}: "
                            "fix the value")
    return int(max_steps)


class HookMixin:
    """Reward and termination hooks shared by both envs."""

    reward_fn: RewardFn | None
    termination_fn: TerminationFn | None

    def _reward(self, obs, action, next_obs) -> float:
        if self.reward_fn is None:
            return 0.0
        return float(self.reward_fn(obs.copy(), action.copy(), next_obs.copy()))

    def _terminated(self, next_obs) -> bool:
        if self.termination_fn is None:
            return False
        return bool(self.termination_fn(next_obs.copy()))
