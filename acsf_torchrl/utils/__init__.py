"""Small shared helpers: checkpoint io and RNG state."""

from __future__ import annotations

from acsf_torchrl.utils.checkpoint import (
    check_feature_dim,
    get_rng_state,
    load_checkpoint,
    save_checkpoint,
    set_rng_state,
)

__all__ = [
    "check_feature_dim",
    "get_rng_state",
    "load_checkpoint",
    "save_checkpoint",
    "set_rng_state",
]
