"""Stage 3, datasets: seeded trajectory datasets, their files and their cache."""

from dadbench.data.dataset import (
    SPLITS,
    CorruptCache,
    Dataset,
    cache_key,
    load_dataset,
    load_or_generate,
    make_splits,
    save_dataset,
    validate_dataset,
)

__all__ = ["SPLITS", "CorruptCache", "Dataset", "cache_key", "load_dataset",
           "load_or_generate", "make_splits", "save_dataset", "validate_dataset"]
