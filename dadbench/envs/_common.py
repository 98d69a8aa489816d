"""Helpers shared by the two envs: spaces, argument checks, reward and termination hooks."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from gymnasium import spaces

from dadbench.errors import DadbenchError

RewardFn = Callable[[np.ndarray, np.ndarray, np.ndarray], float]
TerminationFn = Callable[[np.ndarray], bool]


def obs_space(d: int) -> spaces.Box:
    return spaces.Box(-np.inf, np.inf, shape=(d,), dtype=np.float64)


def box(lo: np.ndarray, hi: np.ndarray) -> spaces.Box:
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    return spaces.Box(lo, hi, shape=lo.shape, dtype=np.float64)


def check_action(action, n: int, where: str) -> np.ndarray:
    a = np.asarray(action, dtype=np.float64)
    if a.size != n:
        raise DadbenchError(f"{where}: the action has {a.size} values, the action space "
                            f"{n}: pass an array of shape ({n},)")
    return a.reshape(n)


def reset_option(options: dict | None, key: str, owner: str):
    """The one reset option ``owner`` takes (or None); any other key is an error."""
    options = dict(options or {})
    value = options.pop(key, None)
    if options:
        raise DadbenchError(f"unknown reset option {next(iter(options))!r}: {owner} takes "
                            f"only {key!r}")
    return value


def check_hooks(reward_fn, termination_fn) -> None:
    for name, fn in (("reward_fn", reward_fn), ("termination_fn", termination_fn)):
        if fn is not None and not callable(fn):
            raise DadbenchError(f"{name} must be a callable or None, got "
                                f"{type(fn).__name__}: pass a function")


def check_max_steps(max_steps, default: int) -> int:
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
