"""Array checks and conventions shared by every stage (a leaf module: numpy and errors).

Exogenous inputs are ``None`` for an autonomous system everywhere; :func:`as_inputs` is the
one normalization (a zero-width array also means none). :func:`check_trajectories`,
:func:`check_inputs` and :func:`check_input_width` are the learners' and models' input
checks, each failing with one line.
"""

from __future__ import annotations

import numpy as np

from dadbench.errors import DadbenchError


def as_inputs(inputs, lead: tuple[int, ...] | None = None, *,
              name: str = "inputs") -> np.ndarray | None:
    """Normalize exogenous inputs: ``None`` for none (or zero width), else float64.

    Parameters
    ----------
    inputs : array-like or None
        The inputs.
    lead : tuple of int or None
        The required leading shape (e.g. ``(N, steps)``).
    name : str
        Names them in errors.

    Returns
    -------
    array or None

    Raises
    ------
    ValueError
        Another leading shape.
    """
    if inputs is None:
        return None
    u = np.asarray(inputs, dtype=np.float64)
    if u.ndim < 1 or u.shape[-1] == 0:
        return None
    if lead is not None and u.shape[:-1] != tuple(lead):
        raise ValueError(f"{name} must have shape {(*lead, 'n_u')}, got {u.shape}")
    return u


def check_trajectories(trajs, name: str, *, min_steps: int = 3) -> np.ndarray:
    """Trajectories as float64 (K, T, d) with at least ``min_steps`` finite steps each.

    Parameters
    ----------
    trajs : array-like
        The trajectories.
    name : str
        Names them in errors.
    min_steps : int
        Fewest steps.

    Returns
    -------
    (K, T, d) array

    Raises
    ------
    DadbenchError
        Another shape, too few steps, or NaN / inf.
    """
    a = np.asarray(trajs, dtype=np.float64)
    if a.ndim != 3:
        raise DadbenchError(f"{name} must have shape (K, T, d), got {a.shape}")
    if a.shape[1] < min_steps:
        raise DadbenchError(f"{name} needs at least {min_steps} steps per trajectory, got "
                            f"{a.shape[1]}")
    if not np.all(np.isfinite(a)):
        raise DadbenchError(f"{name} contains NaN or inf: remove those trajectories")
    return a


def check_inputs(inputs, trajs: np.ndarray | None, name: str) -> np.ndarray | None:
    """A split's exogenous inputs checked against its trajectories.

    Parameters
    ----------
    inputs : array-like or None
        The inputs.
    trajs : (K, T, d) array or None
        The split's trajectories.
    name : str
        Names them in errors.

    Returns
    -------
    (K, T-1, n_u) array or None
        ``None`` for an autonomous split (no inputs, or width 0).

    Raises
    ------
    DadbenchError
        Another shape, or NaN / inf.
    """
    if inputs is None or trajs is None:
        return None
    u = np.asarray(inputs, dtype=np.float64)
    K, T = trajs.shape[:2]
    if u.ndim != 3 or u.shape[:2] != (K, T - 1):
        raise DadbenchError(f"{name} must have shape (K, T-1, n_u) = ({K}, {T - 1}, n_u) "
                            f"to match its trajectories, got {u.shape}")
    if not np.all(np.isfinite(u)):
        raise DadbenchError(f"{name} contains NaN or inf: remove those trajectories")
    return as_inputs(u)


def check_input_width(inputs, n_inputs: int, lead: tuple[int, ...]) -> np.ndarray | None:
    """Inputs of leading shape ``lead`` for a model fitted with ``n_inputs`` of them.

    Parameters
    ----------
    inputs : array-like or None
        The inputs.
    n_inputs : int
        The model's input width.
    lead : tuple of int
        The required leading shape.

    Returns
    -------
    array or None

    Raises
    ------
    DadbenchError
        Another width.
    """
    u = as_inputs(inputs, lead)
    width = 0 if u is None else u.shape[-1]
    if width != n_inputs:
        need = ("no inputs (an autonomous model)" if n_inputs == 0 else
                f"inputs of width {n_inputs} (the actions it was fitted with)")
        raise DadbenchError(f"this model takes {need}, got width {width}: pass the "
                            "task's recorded inputs")
    return u
