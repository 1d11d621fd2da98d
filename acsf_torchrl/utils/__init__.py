"""Small shared helpers: checkpoint io (every file format) and RNG state."""

from __future__ import annotations

from acsf_torchrl.utils.checkpoint import (
    CheckpointError,
    check_feature_dim,
    find_run_checkpoint,
    get_rng_state,
    load_checkpoint,
    load_replay,
    load_run_checkpoint,
    load_tensordict,
    read_memmap_tensors,
    save_checkpoint,
    save_run_checkpoint,
    save_tensordict,
    set_rng_state,
    verify_run_checkpoint,
)

__all__ = [
    "CheckpointError",
    "check_feature_dim",
    "find_run_checkpoint",
    "get_rng_state",
    "load_checkpoint",
    "load_replay",
    "load_run_checkpoint",
    "load_tensordict",
    "read_memmap_tensors",
    "save_checkpoint",
    "save_run_checkpoint",
    "save_tensordict",
    "set_rng_state",
    "verify_run_checkpoint",
]
