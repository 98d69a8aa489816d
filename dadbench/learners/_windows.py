"""Start points and truth windows shared by the multi-step objectives (lagged-error, bptt)."""

from __future__ import annotations

import numpy as np

from dadbench.errors import DadbenchError


def start_indices(T: int, *, starts: str = "every", stride: int = 1) -> np.ndarray:
    """Start steps ``s`` of the windows: ``0`` only, or ``0, stride, 2*stride, ... <= T-2``."""
    if starts == "first":
        return np.array([0])
    if starts == "every":
        return np.arange(0, T - 1, max(1, int(stride)))
    raise DadbenchError(f"starts must be 'first' or 'every', got {starts!r}")


def _starts_and_horizon(T: int, starts: str, stride: int, horizon: int | None):
    """Start steps and the horizon ``H = min(horizon, T - 1)`` of the windows."""
    H = T - 1 if horizon is None else max(1, min(int(horizon), T - 1))
    return start_indices(T, starts=starts, stride=stride), H


def windows(trajs: np.ndarray, *, starts: str = "every", stride: int = 1,
            horizon: int | None = None):
    """Multi-step windows of ``trajs`` (K, T, d).

    Returns
    -------
    X0 : (N, d)        start states ``x_s``, N = K * len(start indices)
    Y : (N, H, d)      true ``x_{s+1} .. x_{s+H}`` (padded with the last state past T-1)
    mask : (N, H) bool  whether ``s + h <= T - 1``
    H : int             the horizon, ``min(horizon, T - 1)``
    """
    K, T, d = trajs.shape
    s_idx, H = _starts_and_horizon(T, starts, stride, horizon)
    tgt = s_idx[:, None] + np.arange(1, H + 1)[None, :]  # (S, H)
    mask = np.broadcast_to(tgt <= T - 1, (K, len(s_idx), H)).reshape(-1, H)
    X0 = trajs[:, s_idx].reshape(-1, d)
    Y = trajs[:, np.minimum(tgt, T - 1)].reshape(-1, H, d)
    return X0, Y, np.ascontiguousarray(mask), H


def window_inputs(inputs: np.ndarray | None, *, starts: str = "every", stride: int = 1,
                  horizon: int | None = None) -> np.ndarray | None:
    """The recorded inputs of the :func:`windows` of the same arguments.

    inputs : (K, T-1, n_u) or None.  Returns (N, H, n_u): ``u_s .. u_{s+H-1}``, which drive
    the window's steps (padded with the last input past T-2), or ``None``.
    """
    if inputs is None:
        return None
    K, T1, n_u = inputs.shape
    T = T1 + 1
    s_idx, H = _starts_and_horizon(T, starts, stride, horizon)
    idx = np.minimum(s_idx[:, None] + np.arange(H)[None, :], T - 2)  # (S, H)
    return inputs[:, idx].reshape(-1, H, n_u)
