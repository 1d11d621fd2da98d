"""Checkpoint io, the one home of every file format the package writes.

Nothing here unpickles code: every file is read with ``torch.load(weights_only=True)``
(tensors, numbers, strings, lists, dicts) or ``json``. The formats:

- one state file (:func:`save_checkpoint`): a dict of tensors and plain values;
- a tensordict file (:func:`save_tensordict`): the tensor leaves of a tensordict, by key;
- a chunked tensordict file (:func:`save_tensordict_chunked`): an index and one raw file per
  leaf, written and read (:class:`TensorDictChunks`) a chunk of rows at a time, so that data
  larger than RAM (a memmap replay buffer) is never in memory whole;
- a run checkpoint folder (:func:`save_run_checkpoint`)::

        <folder>/state.pt        the run's state (save_checkpoint)
        <folder>/replay.pt       the index of the replay buffer's items, when it holds any,
        <folder>/replay.<i>.raw  and their entries' raw bytes (save_tensordict_chunked)
        <folder>/manifest.json   {"format", "version", "files": {name: {"bytes", "sha256"}}}

  written beside the previous one and swapped in by renames; the previous one stays as
  ``<folder>.old``. The manifest is written last and checked on load, so a damaged or
  incomplete folder is refused by name and :func:`find_run_checkpoint` falls back on the
  previous one.

Modules: :mod:`~acsf_torchrl.checkpoint.files` (the state and tensordict files),
:mod:`~acsf_torchrl.checkpoint.chunked` (the chunked tensordict files),
:mod:`~acsf_torchrl.checkpoint.run` (run checkpoint folders),
:mod:`~acsf_torchrl.checkpoint.rng` (RNG state), :mod:`~acsf_torchrl.checkpoint.features` (the
phi / w checkpoint of a reward decomposition, built on :func:`save_checkpoint`:
:func:`save_decomposition`, :func:`load_decomposition`).
"""

from __future__ import annotations

from acsf_torchrl.checkpoint.chunked import (
    CHUNK_BYTES,
    TensorDictChunks,
    save_tensordict_chunked,
)
from acsf_torchrl.checkpoint.features import load_decomposition, save_decomposition
from acsf_torchrl.checkpoint.files import (
    CheckpointError,
    load_checkpoint,
    load_tensordict,
    read_memmap_tensors,
    save_checkpoint,
    save_tensordict,
)
from acsf_torchrl.checkpoint.rng import get_rng_state, set_rng_state
from acsf_torchrl.checkpoint.run import (
    check_feature_dim,
    find_run_checkpoint,
    load_replay,
    load_run_checkpoint,
    save_run_checkpoint,
    verify_run_checkpoint,
)

__all__ = [
    "CHUNK_BYTES",
    "CheckpointError",
    "TensorDictChunks",
    "check_feature_dim",
    "find_run_checkpoint",
    "get_rng_state",
    "load_checkpoint",
    "load_decomposition",
    "load_replay",
    "load_run_checkpoint",
    "load_tensordict",
    "read_memmap_tensors",
    "save_checkpoint",
    "save_decomposition",
    "save_run_checkpoint",
    "save_tensordict",
    "save_tensordict_chunked",
    "set_rng_state",
    "verify_run_checkpoint",
]
