"""dadbench.seeding: named streams, the dataset's five streams, and the legacy streams kept
bit-identical to the numeric derivations the committed records were made with."""

import numpy as np
import pytest

from dadbench import seeding
from dadbench.data.dataset import make_splits, split_sizes
from dadbench.seeding import DatasetStreams
from dadbench.tasks.spec import SplitSpec


def _draws(g: np.random.Generator) -> np.ndarray:
    return g.random(6)


@pytest.mark.parametrize("seed", [0, 3, 2**31 - 1])
def test_legacy_streams_equal_their_numeric_derivations(seed):
    """The plain reference: each legacy name against the expression it replaced."""
    plain = {
        ("tuning", "folds"): np.random.default_rng(seed + 7919),
        ("dad", "aggregate"): np.random.default_rng(seed + 104729),
        ("dad-paper", "aggregate"): np.random.default_rng(seed + 7919),
        ("control", "starts"): np.random.default_rng([seed, 0xC0]),
        ("control", "mpc", "episode", 5): np.random.default_rng([seed, 5]),
        ("video", "episode", 2): np.random.default_rng(np.random.SeedSequence([seed, 2, 16])),
        ("video", "split"): np.random.default_rng(np.random.SeedSequence([seed, 16, 1])),
    }
    for key, ref in plain.items():
        np.testing.assert_array_equal(_draws(seeding.rng(seed, *key)), _draws(ref), str(key))
    assert seeding.derived_seed(seed, "shift") == int(
        np.random.SeedSequence([seed, 0x5817]).generate_state(1)[0])


def test_dataset_streams_are_the_spawned_children():
    st = DatasetStreams.of(11)
    ref = [np.random.default_rng(s) for s in np.random.SeedSequence(11).spawn(5)]
    for g, r in zip((st.init, st.process, st.sensor, st.split, st.policy), ref, strict=True):
        np.testing.assert_array_equal(_draws(g), _draws(r))


def test_named_streams_differ_and_repeat():
    a, b = seeding.rng(1, "ensemble", "member", 0), seeding.rng(1, "ensemble", "member", 1)
    assert not np.array_equal(_draws(a), _draws(b))
    np.testing.assert_array_equal(_draws(seeding.rng(1, "x")), _draws(seeding.rng(1, "x")))


def test_a_legacy_name_refuses_other_arities():
    with pytest.raises(ValueError, match="trailing integers"):
        seeding.rng(0, "control", "mpc", "episode")
    with pytest.raises(ValueError, match="legacy"):
        seeding.rng(0, "dad", "aggregate", 1, "more")


@pytest.mark.parametrize("K", [3, 4, 10, 37, 1000])
@pytest.mark.parametrize("val,test", [(0.1, 0.1), (0.2, 0.3), (0.01, 0.01)])
def test_split_sizes_are_those_make_splits_draws(K, val, test):
    split = SplitSpec(train=1 - val - test, val=val, test=test)
    try:
        sizes = split_sizes(K, split)
    except Exception as e:  # noqa: BLE001 - then make_splits refuses it the same way
        with pytest.raises(type(e)):
            make_splits(K, split, np.random.default_rng(0))
        return
    drawn = make_splits(K, split, np.random.default_rng(0))
    assert sizes == {k: len(v) for k, v in drawn.items()}
