"""One home for every random stream dadbench derives from a seed.

A stream is named, never salted by a number at its point of use: ``rng(seed, "ensemble",
"member", 3)`` is the generator of member 3 of a bootstrap ensemble seeded by ``seed``.
The name's words are hashed (CRC-32, stable across processes and Python versions) into
the :class:`numpy.random.SeedSequence`'s spawn key, so two names never share a stream and
adding a stream shifts no other.

A dataset's five streams (initial states, process noise, sensor noise, split, policy) are
one :class:`DatasetStreams`, derived once per dataset (:meth:`DatasetStreams.of`) and
passed down to the stages that draw from them.

The streams that existed before this scheme keep their numeric derivation, so that the
committed datasets and records stay bit-identical; that derivation is written here
only (:data:`LEGACY_KEYS`), and code elsewhere asks for them by name like any other
stream (``rng(seed, "dad", "aggregate")``).
"""

from __future__ import annotations

import zlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["LEGACY_KEYS", "DatasetStreams", "derived_seed", "rng", "seed_sequence"]

#: Streams older than the named scheme: their name -> their SeedSequence entropy as a
#: function of the seed (and of the key's trailing integers). Kept as they were made so
#: that every committed dataset and record regenerates bit for bit.
LEGACY_KEYS: dict[tuple[str, ...], Callable[..., int | list[int]]] = {
    # tuning's trajectory folds (model.tuning.tune_rff)
    ("tuning", "folds"): lambda seed: seed + 7919,
    # DaD's aggregate subsampling (learners.dad)
    ("dad", "aggregate"): lambda seed: seed + 104729,
    # the paper's DaD: its aggregate subsampling (learners.dad_paper)
    ("dad-paper", "aggregate"): lambda seed: seed + 7919,
    # the control evaluation's episode starts (control.truth.start_states)
    ("control", "starts"): lambda seed: [seed, 0xC0],
    # MPC's sampling noise of episode e (control.mpc)
    ("control", "mpc", "episode"): lambda seed, e: [seed, e],
    # a video task's drive of episode e (sim.render.episode_rng)
    ("video", "episode"): lambda seed, e: [seed, e, 16],
    # a video task's split of its episodes (data.video)
    ("video", "split"): lambda seed: [seed, 16, 1],
    # the seed of a task's shifted test split (tasks.shift.shift_seed)
    ("shift",): lambda seed: [seed, 0x5817],
}


def _word(part) -> int:
    if isinstance(part, bool) or not isinstance(part, int | np.integer | str):
        raise TypeError(f"a stream key is made of strings and integers, got {part!r}")
    if isinstance(part, str):
        return zlib.crc32(part.encode("utf-8"))
    if int(part) < 0:
        raise ValueError(f"a stream key's integers are >= 0, got {part!r}")
    return int(part)


def _legacy(seed: int, key: tuple) -> np.random.SeedSequence | None:
    n = 0
    while n < len(key) and isinstance(key[n], str):
        n += 1
    make = LEGACY_KEYS.get(tuple(key[:n]))
    if make is None:
        return None
    if any(isinstance(a, str) for a in key[n:]):
        raise ValueError(f"the stream {key!r} extends a legacy stream name: name it otherwise")
    args = [_word(a) for a in key[n:]]
    try:
        return np.random.SeedSequence(make(int(seed), *args))
    except TypeError:
        raise ValueError(f"the stream {key[:n]!r} takes other trailing integers than "
                         f"{tuple(key[n:])!r}") from None


def seed_sequence(seed: int, *key) -> np.random.SeedSequence:
    """The :class:`~numpy.random.SeedSequence` of the stream ``key`` of ``seed``.

    Parameters
    ----------
    seed : int
        A non-negative integer: the run's or the dataset's seed.
    *key : str or int
        The stream's name, word by word (``"ensemble", "member", 3``). A name in
        :data:`LEGACY_KEYS` gets its recorded derivation.

    Returns
    -------
    numpy.random.SeedSequence
    """
    legacy = _legacy(seed, key)
    if legacy is not None:
        return legacy
    return np.random.SeedSequence(int(seed), spawn_key=tuple(_word(p) for p in key))


def rng(seed: int, *key) -> np.random.Generator:
    """The generator of the stream ``key`` of ``seed`` (see :func:`seed_sequence`).

    Parameters
    ----------
    seed : int
        The seed.
    *key : str or int
        The stream's name.

    Returns
    -------
    numpy.random.Generator
    """
    return np.random.default_rng(seed_sequence(seed, *key))


def derived_seed(seed: int, *key) -> int:
    """An integer seed of its own for the stream ``key`` of ``seed``.

    E.g. the seed a task's shifted split is simulated with: ``derived_seed(seed,
    "shift")``.

    Parameters
    ----------
    seed : int
        The seed.
    *key : str or int
        The stream's name.

    Returns
    -------
    int
    """
    return int(seed_sequence(seed, *key).generate_state(1)[0])


@dataclass(frozen=True)
class DatasetStreams:
    """A dataset's random streams, one per purpose.

    Changing how one is used never shifts another.

    Attributes
    ----------
    init : numpy.random.Generator
        Initial states.
    process : numpy.random.Generator
        Process noise.
    sensor : numpy.random.Generator
        Sensor noise.
    split : numpy.random.Generator
        The train / val / test split.
    policy : numpy.random.Generator
        An open-loop policy's inputs (or a closed-loop policy's dither).
    """

    init: np.random.Generator
    process: np.random.Generator
    sensor: np.random.Generator
    split: np.random.Generator
    policy: np.random.Generator

    @classmethod
    def of(cls, seed: int) -> DatasetStreams:
        """The streams of dataset seed ``seed``.

        The children of ``SeedSequence(seed).spawn(5)`` in this order (the first four are
        those of the earlier ``spawn(4)``, so adding the policy stream shifted none of them).

        Parameters
        ----------
        seed : int
            The dataset seed.

        Returns
        -------
        DatasetStreams
        """
        children = np.random.SeedSequence(int(seed)).spawn(5)
        return cls(*(np.random.default_rng(s) for s in children))
