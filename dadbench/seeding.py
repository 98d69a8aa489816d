"""One home for every random stream dadbench derives from a seed.

A stream is named, never salted by a number at its point of use: ``rng(seed, "ensemble",
"member", 3)`` is the generator of member 3 of a bootstrap ensemble seeded by ``seed``.
The name's words are hashed (CRC-32, stable across processes and Python versions) into
the :class:`numpy.random.SeedSequence`'s spawn key, so two names never share a stream and
adding a stream shifts no other.
"""

from __future__ import annotations

import zlib

import numpy as np

__all__ = ["rng", "seed_sequence"]


def _word(part) -> int:
    if isinstance(part, bool) or not isinstance(part, int | np.integer | str):
        raise TypeError(f"a stream key is made of strings and integers, got {part!r}")
    if isinstance(part, str):
        return zlib.crc32(part.encode("utf-8"))
    if int(part) < 0:
        raise ValueError(f"a stream key's integers are >= 0, got {part!r}")
    return int(part)


def seed_sequence(seed: int, *key) -> np.random.SeedSequence:
    """The :class:`~numpy.random.SeedSequence` of the stream ``key`` of ``seed``.

    Parameters
    ----------
    seed : int
        A non-negative integer: the run's or the dataset's seed.
    *key : str or int
        The stream's name, word by word (``"ensemble", "member", 3``).
    """
    return np.random.SeedSequence(int(seed), spawn_key=tuple(_word(p) for p in key))


def rng(seed: int, *key) -> np.random.Generator:
    """The generator of the stream ``key`` of ``seed`` (see :func:`seed_sequence`)."""
    return np.random.default_rng(seed_sequence(seed, *key))
