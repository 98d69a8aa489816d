"""Start points and horizons of multi-step rollouts from true states: the one planner.

DaD pairs each prediction ``x_hat_{s+j}`` with the *next* true state ``x_{s+j+1}``, so
its rollouts need one step of truth more than the windows of the lagged-error and BPTT
objectives, which compare ``x_hat_{s+h}`` with ``x_{s+h}``: :func:`plan`'s ``lag``.
"""

from __future__ import annotations

import numpy as np

from dadbench.errors import DadbenchError


def plan(T: int, *, starts: str = "every", stride: int = 1, horizon: int | None = None,
         lag: int = 0) -> tuple[np.ndarray, int]:
    """Start steps and horizon of rollouts on trajectories of length ``T``.

    Parameters
    ----------
    T : int
        Trajectory length.
    starts : {"every", "first"}
        Every ``stride``-th step, or ``x_0`` only.
    stride : int
        Spacing of the starts.
    horizon : int or None
        Steps rolled out from each start (``None``: as many as the trajectory allows).
    lag : int
        Steps of truth needed after the last predicted one: 0 for windows (starts
        ``<= T-2``, ``H <= T-1``), 1 for DaD's pairs (starts ``<= T-3``, ``H <= T-2``).

    Returns
    -------
    starts : (S,) int array
    H : int

    Raises
    ------
    DadbenchError
        An unknown ``starts``.
    """
    reach = T - 1 - lag  # the most steps a rollout from x_0 can be compared with truth
    if starts == "first":
        s_idx = np.array([0])
    elif starts == "every":
        s_idx = np.arange(0, reach, max(1, int(stride)))
    else:
        raise DadbenchError(f"starts must be 'first' or 'every', got {starts!r}")
    return s_idx, reach if horizon is None else max(1, min(int(horizon), reach))


def windows(trajs: np.ndarray, *, starts: str = "every", stride: int = 1,
            horizon: int | None = None):
    """Multi-step windows of ``trajs``.

    Parameters
    ----------
    trajs : (K, T, d) array
        Trajectories.
    starts : {"every", "first"}
        Window starts, as :func:`plan`.
    stride : int
        Spacing of the starts.
    horizon : int or None
        Window length (``None``: as long as the trajectory allows).

    Returns
    -------
    X0 : (N, d) array
        Start states ``x_s``, N = K * len(start indices).
    Y : (N, H, d) array
        True ``x_{s+1} .. x_{s+H}`` (padded with the last state past T-1).
    mask : (N, H) bool array
        Whether ``s + h <= T - 1``.
    H : int
        The horizon, ``min(horizon, T - 1)``.
    """
    K, T, d = trajs.shape
    s_idx, H = plan(T, starts=starts, stride=stride, horizon=horizon)
    tgt = s_idx[:, None] + np.arange(1, H + 1)[None, :]  # (S, H)
    mask = np.broadcast_to(tgt <= T - 1, (K, len(s_idx), H)).reshape(-1, H)
    X0 = trajs[:, s_idx].reshape(-1, d)
    Y = trajs[:, np.minimum(tgt, T - 1)].reshape(-1, H, d)
    return X0, Y, np.ascontiguousarray(mask), H


def window_inputs(inputs: np.ndarray | None, *, starts: str = "every", stride: int = 1,
                  horizon: int | None = None) -> np.ndarray | None:
    """The recorded inputs of the :func:`windows` of the same arguments.

    Parameters
    ----------
    inputs : (K, T-1, n_u) array or None
        The trajectories' inputs.
    starts : {"every", "first"}
        Window starts.
    stride : int
        Spacing of the starts.
    horizon : int or None
        Window length.

    Returns
    -------
    (N, H, n_u) array or None
        ``u_s .. u_{s+H-1}``, which drive the window's steps (padded with the last input
        past T-2).
    """
    if inputs is None:
        return None
    K, T1, n_u = inputs.shape
    T = T1 + 1
    s_idx, H = plan(T, starts=starts, stride=stride, horizon=horizon)
    idx = np.minimum(s_idx[:, None] + np.arange(H)[None, :], T - 2)  # (S, H)
    return inputs[:, idx].reshape(-1, H, n_u)
