"""Stage 3, datasets: seeded trajectory datasets, their files and their cache."""

from dadbench.data.cache import cache_key, load_or_generate
from dadbench.data.dataset import (
    SPLITS,
    CorruptCache,
    Dataset,
    load_dataset,
    make_splits,
    save_dataset,
    split_sizes,
    validate_dataset,
)
from dadbench.data.generate import GENERATOR_VERSION, generate, replay

__all__ = ["GENERATOR_VERSION", "SPLITS", "CorruptCache", "Dataset", "cache_key",
           "generate", "load_dataset", "load_or_generate", "make_splits", "replay", "split_sizes",
           "save_dataset", "validate_dataset"]
