"""Offline data for learning ``phi`` and ``w``: expert / random mixture collection, dataset io."""

from __future__ import annotations

from acsf_torchrl.data.collect import (
    TRANSITION_KEYS,
    cat_datasets,
    collect_mixture,
    load_dataset,
    save_dataset,
    split_episodes,
)

__all__ = [
    "TRANSITION_KEYS",
    "cat_datasets",
    "collect_mixture",
    "load_dataset",
    "save_dataset",
    "split_episodes",
]
