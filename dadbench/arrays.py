"""Array checks and conventions shared by every stage (a leaf module: numpy only).

Exogenous inputs are ``None`` for an autonomous system everywhere; :func:`as_inputs` is the
one normalization (a zero-width array also means none).
"""

from __future__ import annotations

import numpy as np


def as_inputs(inputs, lead: tuple[int, ...] | None = None, *,
              name: str = "inputs") -> np.ndarray | None:
    """Normalize exogenous inputs: ``None`` for none (or zero width), else float64.

    ``lead``, if given, is the required leading shape (e.g. ``(N, steps)``).
    """
    if inputs is None:
        return None
    u = np.asarray(inputs, dtype=np.float64)
    if u.ndim < 1 or u.shape[-1] == 0:
        return None
    if lead is not None and u.shape[:-1] != tuple(lead):
        raise ValueError(f"{name} must have shape {(*lead, 'n_u')}, got {u.shape}")
    return u
