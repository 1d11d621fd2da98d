"""Run checkpoint folders: a run's state and its replay buffer, verified by a manifest.

The folder::

      <folder>/state.pt        the run's state (save_checkpoint)
      <folder>/replay.pt       the index of the replay buffer's items, when it holds any,
      <folder>/replay.<i>.raw  and their entries' raw bytes (save_tensordict_chunked)
      <folder>/manifest.json   {"format", "version", "files": {name: {"bytes", "sha256"}}}

is written beside the previous one and swapped in by renames; the previous one stays as
``<folder>.old``. The manifest is written last and checked on load, so a damaged or
incomplete folder is refused by name and :func:`find_run_checkpoint` falls back on the
previous one.

The replay is written and read a chunk of rows at a time (:mod:`~acsf_torchrl.checkpoint.chunked`),
so a memmap buffer larger than RAM is saved from its files and restored into them without
ever being in memory whole. Folders of version 1, whose ``replay.pt`` holds the items
(``save_tensordict``), are still read.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict

from acsf_torchrl.checkpoint.chunked import TensorDictChunks, save_tensordict_chunked
from acsf_torchrl.checkpoint.files import (
    CheckpointError,
    load_checkpoint,
    read_memmap_tensors,
    save_checkpoint,
)

__all__ = [
    "check_feature_dim",
    "find_run_checkpoint",
    "load_replay",
    "load_run_checkpoint",
    "save_run_checkpoint",
    "verify_run_checkpoint",
]

RUN_FORMAT, RUN_VERSION = "acsf_torchrl.run_checkpoint", 2
# version 1: replay.pt holds the items (save_tensordict); 2: chunked (save_tensordict_chunked)
READ_VERSIONS = (1, 2)
STATE_FILE, REPLAY_FILE, MANIFEST_FILE = "state.pt", "replay.pt", "manifest.json"


def _file_record(path: Path) -> dict[str, Any]:
    digest = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return {"bytes": path.stat().st_size, "sha256": digest.hexdigest()}


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def verify_run_checkpoint(folder: str | os.PathLike) -> dict[str, Any]:
    """Checks a run checkpoint folder against its manifest; returns the manifest.

    Raises:
        CheckpointError: naming the folder and what is wrong: no manifest (an incomplete
            write, or a folder written before checkpoints verified themselves), another
            format, or a file missing, truncated or changed since it was written.

    Examples:
        >>> import tempfile, pathlib
        >>> folder = pathlib.Path(tempfile.mkdtemp()) / "checkpoint"
        >>> _ = save_run_checkpoint(folder, {"frames": 10})
        >>> sorted(verify_run_checkpoint(folder)["files"])
        ['state.pt']
        >>> with (folder / "state.pt").open("r+b") as f:
        ...     _ = f.write(b"garbage")
        >>> verify_run_checkpoint(folder)  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        acsf_torchrl.checkpoint.files.CheckpointError: .../checkpoint/state.pt is damaged: its sha256 ...
    """
    folder = Path(folder)
    manifest_path = folder / MANIFEST_FILE
    if not manifest_path.is_file():
        raise CheckpointError(
            f"{folder} has no {MANIFEST_FILE}: an incomplete write, or a checkpoint from before "
            "checkpoints verified themselves (its replay memmap could execute code when loaded)."
        )
    try:
        manifest = json.loads(manifest_path.read_text())
        files = dict(manifest["files"])
    except (ValueError, KeyError, TypeError) as err:
        raise CheckpointError(f"{manifest_path} is damaged: {err}") from err
    if manifest.get("format") != RUN_FORMAT or manifest.get("version") not in READ_VERSIONS:
        raise CheckpointError(
            f"{folder} is format {manifest.get('format')!r} version {manifest.get('version')!r}, "
            f"expected {RUN_FORMAT!r} version {' or '.join(map(str, READ_VERSIONS))}."
        )
    if STATE_FILE not in files:
        raise CheckpointError(f"{manifest_path} lists no {STATE_FILE}.")
    for name, expected in files.items():
        path = folder / name
        if Path(name).name != name or not path.is_file():
            raise CheckpointError(f"{path} is missing (listed in {manifest_path}).")
        size = path.stat().st_size
        if size != expected["bytes"]:
            raise CheckpointError(
                f"{path} is damaged: {size} bytes, but {expected['bytes']} were written."
            )
        if _file_record(path)["sha256"] != expected["sha256"]:
            raise CheckpointError(
                f"{path} is damaged: its sha256 differs from the one recorded when it was written."
            )
    return manifest


def save_run_checkpoint(
    folder: str | os.PathLike, state: Mapping[str, Any], *, replay_buffer: Any = None
) -> Path:
    """Writes a run checkpoint folder: ``state`` and the items of ``replay_buffer``.

    The new folder is written as ``<folder>.tmp``, verified as read back from disk, then
    swapped in by renames: ``folder`` becomes ``<folder>.old`` (a damaged ``folder`` is
    dropped instead when ``<folder>.old`` is good), ``<folder>.tmp`` becomes ``folder``.
    A crash at any moment leaves a good checkpoint where :func:`find_run_checkpoint` looks.

    Args:
        folder: the checkpoint folder.
        state: tensors and plain values (what ``torch.load(weights_only=True)`` reads back).
            ``state["replay"]`` is set here: the buffer's size and writer state.

    Keyword Args:
        replay_buffer: a TorchRL replay buffer on a tensor storage (or None: no items):
            ``LazyTensorStorage`` or ``LazyMemmapStorage``, whose items are saved as plain
            tensors, so either storage can be restored from either. They are written a
            chunk at a time from the storage (:func:`save_tensordict_chunked`): a memmap
            buffer is never copied into memory whole.

    Examples:
        >>> import tempfile, pathlib
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> rb = TensorDictReplayBuffer(storage=LazyTensorStorage(4))
        >>> _ = rb.extend(TensorDict({"x": torch.arange(6.0)}, [6]))  # wraps around
        >>> folder = pathlib.Path(tempfile.mkdtemp()) / "checkpoint"
        >>> _ = save_run_checkpoint(folder, {"frames": 6}, replay_buffer=rb)
        >>> restored = TensorDictReplayBuffer(storage=LazyTensorStorage(4))
        >>> load_run_checkpoint(folder, replay_buffer=restored)["frames"]
        6
        >>> restored.storage[:4]["x"].tolist(), restored.writer.state_dict()["_cursor"]
        ([4.0, 5.0, 2.0, 3.0], 2)
    """
    folder = Path(folder)
    tmp = folder.with_name(folder.name + ".tmp")
    old = folder.with_name(folder.name + ".old")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    size = 0 if replay_buffer is None else len(replay_buffer)
    replay = {"size": size}
    if replay_buffer is not None:
        replay["writer"] = replay_buffer.writer.state_dict()
    save_checkpoint({**state, "replay": replay}, tmp / STATE_FILE)
    names = [STATE_FILE]
    if size:  # the storage's first rows, as views: nothing copied here
        written = save_tensordict_chunked(replay_buffer.storage[:size], tmp / REPLAY_FILE)
        names += [path.name for path in written]
    manifest = {
        "format": RUN_FORMAT,
        "version": RUN_VERSION,
        "files": {name: _file_record(tmp / name) for name in names},
    }
    with (tmp / MANIFEST_FILE).open("w") as f:
        json.dump(manifest, f, indent=1)
        f.flush()
        os.fsync(f.fileno())
    _fsync_dir(tmp)
    verify_run_checkpoint(tmp)
    if folder.exists():
        if not _verifies(folder) and _verifies(old):
            shutil.rmtree(folder)  # a damaged newest one never displaces the good fallback
        else:
            shutil.rmtree(old, ignore_errors=True)
            folder.rename(old)
    tmp.rename(folder)
    _fsync_dir(folder.parent)
    return folder


def _verifies(folder: Path) -> bool:
    try:
        verify_run_checkpoint(folder)
    except CheckpointError:
        return False
    return True


def _is_legacy(folder: Path) -> bool:
    # written before manifests (no replay.pt either): not a new folder that lost its manifest
    return not (folder / MANIFEST_FILE).exists() and not (folder / REPLAY_FILE).exists()


def find_run_checkpoint(
    folder: str | os.PathLike, *, allow_unverified: bool = False
) -> Path | None:
    """The newest good run checkpoint: ``folder``, else ``<folder>.old``; None if neither exists.

    A candidate that fails :func:`verify_run_checkpoint` is skipped with a warning naming it.

    Keyword Args:
        allow_unverified: also accept a folder without a manifest whose ``state.pt`` is there
            (written before checkpoints verified themselves: :func:`load_run_checkpoint`
            reads it without unpickling, but cannot check it for damage).

    Raises:
        CheckpointError: there are candidates but none is good (each reason named).

    Examples:
        >>> import tempfile, pathlib
        >>> folder = pathlib.Path(tempfile.mkdtemp()) / "checkpoint"
        >>> _ = save_run_checkpoint(folder, {"frames": 1})
        >>> _ = save_run_checkpoint(folder, {"frames": 2})
        >>> (folder / "state.pt").unlink()  # the newest is damaged
        >>> import warnings
        >>> with warnings.catch_warnings():
        ...     warnings.simplefilter("ignore")
        ...     found = find_run_checkpoint(folder)
        >>> found.name, load_run_checkpoint(found)["frames"]
        ('checkpoint.old', 1)
    """
    folder = Path(folder)
    reasons = []
    for candidate in (folder, folder.with_name(folder.name + ".old")):
        if not candidate.is_dir():
            continue
        try:
            verify_run_checkpoint(candidate)
            return candidate
        except CheckpointError as err:
            if allow_unverified and _is_legacy(candidate) and (candidate / STATE_FILE).is_file():
                return candidate
            reasons.append(str(err))
            warnings.warn(f"skipping checkpoint {candidate}: {err}", stacklevel=2)
    if reasons:
        raise CheckpointError("no good checkpoint: " + " | ".join(reasons))
    return None


def _open_run_checkpoint(
    folder: Path, allow_unverified: bool, map_location: Any
) -> tuple[dict[str, Any], bool]:
    legacy = allow_unverified and _is_legacy(folder)
    if legacy:
        warnings.warn(f"{folder} has no {MANIFEST_FILE}: read unverified.", stacklevel=3)
    else:
        verify_run_checkpoint(folder)
    return load_checkpoint(folder / STATE_FILE, map_location=map_location), legacy


def _read_replay(
    folder: Path, state: dict[str, Any], legacy: bool, map_location: Any
) -> TensorDict | TensorDictChunks:
    """The replay items, opened (checked, not read yet) unless the folder is legacy."""
    size = int(state["replay"]["size"])
    if not size:
        return TensorDict(batch_size=[0])
    replay_path = folder / ("replay" if legacy else REPLAY_FILE)
    if legacy:
        items = read_memmap_tensors(replay_path)
    else:
        items = TensorDictChunks(replay_path, map_location=map_location)
    if items.batch_size != torch.Size([size]):
        raise CheckpointError(
            f"{replay_path} holds {list(items.batch_size)} items, but {STATE_FILE} says {size}."
        )
    return items


def load_run_checkpoint(
    folder: str | os.PathLike,
    *,
    replay_buffer: Any = None,
    allow_unverified: bool = False,
    map_location: str | torch.device | None = "cpu",
) -> dict[str, Any]:
    """Verifies and reads a folder written by :func:`save_run_checkpoint`; returns its state.

    With ``replay_buffer`` (empty, of the same capacity or more), its items and writer
    state are restored: the next write lands where the saved buffer's would. The items are
    read a chunk at a time, each extending the buffer (a memmap storage is filled straight
    into its files), so the buffer is never in memory whole besides its storage.

    Keyword Args:
        replay_buffer: the buffer to restore into (None: the replay is not read).
        allow_unverified: read a folder without a manifest, written before checkpoints
            verified themselves (``state.pt``, and its ``replay/`` memmap through
            :func:`read_memmap_tensors`: plain tensors only, nothing unpickled), with a warning.
        map_location: where tensors go.

    Raises:
        CheckpointError: the folder is damaged, or the buffer cannot take its items.
    """
    folder = Path(folder)
    state, legacy = _open_run_checkpoint(folder, allow_unverified, map_location)
    if replay_buffer is None:
        return state
    if len(replay_buffer):
        raise CheckpointError(f"restoring {folder} needs an empty replay buffer.")
    items = _read_replay(folder, state, legacy, map_location)
    if len(items):
        capacity = replay_buffer.storage.max_size
        if len(items) > capacity:
            raise CheckpointError(
                f"{folder} holds {len(items)} replay items but the buffer takes {capacity}."
            )
        # extending an empty buffer, in order, puts the items back at the same storage indices
        for chunk in items if isinstance(items, TensorDictChunks) else [items]:
            replay_buffer.extend(chunk)
    if "writer" in state["replay"]:  # absent when written without a buffer
        replay_buffer.writer.load_state_dict(state["replay"]["writer"])
    elif "cursor" in state["replay"]:  # written before the writer's state_dict was saved
        replay_buffer.writer.load_state_dict({"_cursor": int(state["replay"]["cursor"])})
    return state


def load_replay(
    folder: str | os.PathLike,
    *,
    allow_unverified: bool = False,
    map_location: str | torch.device | None = "cpu",
) -> TensorDict:
    """The replay items of a run checkpoint folder (in storage order), verified, without a buffer.

    ``allow_unverified`` as in :func:`load_run_checkpoint`; no items: a batch of 0. The
    items are read into memory whole: a buffer larger than RAM is restored with
    :func:`load_run_checkpoint`, which streams them into the buffer's storage.

    Examples:
        >>> import tempfile, pathlib
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> rb = TensorDictReplayBuffer(storage=LazyTensorStorage(8))
        >>> _ = rb.extend(TensorDict({"x": torch.arange(3.0)}, [3]))
        >>> folder = pathlib.Path(tempfile.mkdtemp()) / "checkpoint"
        >>> load_replay(save_run_checkpoint(folder, {}, replay_buffer=rb))["x"].tolist()
        [0.0, 1.0, 2.0]
    """
    folder = Path(folder)
    state, legacy = _open_run_checkpoint(folder, allow_unverified, map_location)
    items = _read_replay(folder, state, legacy, map_location)
    return items.load() if isinstance(items, TensorDictChunks) else items


def check_feature_dim(
    checkpoint: dict[str, Any], expected: int, *, source: str = "checkpoint"
) -> None:
    """Raises when a checkpoint's ``feature_dim`` differs from the configured one.

    Examples:
        >>> check_feature_dim({"feature_dim": 4}, 4)
        >>> check_feature_dim({"feature_dim": 4}, 8, source="phi.pt")
        Traceback (most recent call last):
        ...
        ValueError: phi.pt has feature_dim=4 but the config expects feature_dim=8.
    """
    found = checkpoint.get("feature_dim")
    if found is None:
        raise ValueError(f"{source} has no 'feature_dim' entry; expected feature_dim={expected}.")
    if int(found) != int(expected):
        raise ValueError(
            f"{source} has feature_dim={found} but the config expects feature_dim={expected}."
        )
