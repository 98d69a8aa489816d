"""The capped aggregate of DaD pairs for base regressors that refit from scratch."""

from __future__ import annotations

import numpy as np


class Reservoir:
    """A uniform random subset, without replacement, of at most ``room`` rows out of all
    rows ever added (bottom-k sampling: each row gets a U(0, 1) key on arrival and the
    ``room`` smallest keys are kept). Unlike re-subsampling the previous subset, this keeps
    every iteration's pairs in proportion to their number."""

    def __init__(self, room: int, d_in: int, d_out: int):
        self.room = int(room)
        self.X = np.empty((0, d_in))
        self.Y = np.empty((0, d_out))
        self.keys = np.empty(0)
        self.seen = 0

    def add(self, X, Y, rng: np.random.Generator) -> None:
        self.seen += len(X)
        keys = np.concatenate([self.keys, rng.random(len(X))])
        AX = np.concatenate([self.X, X])
        AY = np.concatenate([self.Y, Y])
        if len(keys) > self.room:
            keep = np.sort(np.argpartition(keys, self.room)[: self.room]) if self.room else \
                np.empty(0, dtype=np.int64)
            AX, AY, keys = AX[keep], AY[keep], keys[keep]
        self.X, self.Y, self.keys = AX, AY, keys
