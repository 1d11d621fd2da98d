"""Checkpoint io, the one home of every file format the package writes.

Nothing here unpickles code: every file is read with ``torch.load(weights_only=True)``
(tensors, numbers, strings, lists, dicts) or ``json``. The formats:

- one state file (:func:`save_checkpoint`): a dict of tensors and plain values;
- a tensordict file (:func:`save_tensordict`): the tensor leaves of a tensordict, by key;
- a run checkpoint folder (:func:`save_run_checkpoint`)::

      <folder>/state.pt        the run's state (save_checkpoint)
      <folder>/replay.pt       the replay buffer's items (save_tensordict), when it holds any
      <folder>/manifest.json   {"format", "version", "files": {name: {"bytes", "sha256"}}}

  written beside the previous one and swapped in by renames; the previous one stays as
  ``<folder>.old``. The manifest is written last and checked on load, so a damaged or
  incomplete folder is refused by name and :func:`find_run_checkpoint` falls back on the
  previous one.
"""

from __future__ import annotations

import hashlib
import json
import os
import random
import shutil
import tempfile
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase, is_leaf_nontensor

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

RUN_FORMAT, RUN_VERSION = "acsf_torchrl.run_checkpoint", 1
TENSORDICT_FORMAT, TENSORDICT_VERSION = "acsf_torchrl.tensordict", 1
STATE_FILE, REPLAY_FILE, MANIFEST_FILE = "state.pt", "replay.pt", "manifest.json"


class CheckpointError(ValueError):
    """A checkpoint that is damaged, incomplete, or in a format that could execute code."""


def save_checkpoint(obj: dict[str, Any], path: str | os.PathLike) -> Path:
    """Writes ``obj`` with :func:`torch.save` atomically.

    The bytes go to a temporary file in the same folder, which then replaces
    ``path`` in one ``os.replace``: a crash mid-write leaves the previous
    checkpoint intact, never a truncated one.

    Args:
        obj: tensors, state dicts and plain Python values (what
            ``torch.load(weights_only=True)`` accepts back).
        path: destination file.

    Returns:
        The destination path.

    Examples:
        >>> import tempfile, pathlib
        >>> folder = pathlib.Path(tempfile.mkdtemp())
        >>> path = save_checkpoint({"step": 3, "w": torch.ones(2)}, folder / "ckpt.pt")
        >>> load_checkpoint(path)["step"]
        3
        >>> sorted(p.name for p in folder.iterdir())  # no temporary file left behind
        ['ckpt.pt']
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save(obj, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    return path


def load_checkpoint(
    path: str | os.PathLike, *, map_location: str | torch.device | None = "cpu"
) -> dict[str, Any]:
    """Loads a checkpoint written by :func:`save_checkpoint`, never unpickling code.

    Args:
        path: the checkpoint file.

    Keyword Args:
        map_location: where tensors go (``torch.load``'s argument).

    Raises:
        FileNotFoundError: no file at ``path``.

    Examples:
        >>> load_checkpoint("/nonexistent/ckpt.pt")
        Traceback (most recent call last):
        ...
        FileNotFoundError: no checkpoint at /nonexistent/ckpt.pt
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {path}")
    return torch.load(path, map_location=map_location, weights_only=True)


def save_tensordict(data: TensorDictBase, path: str | os.PathLike) -> Path:
    """Writes the tensor leaves of ``data`` to one file that loads without unpickling.

    Unlike ``TensorDict.memmap``, whose non-tensor entries are pickled (and unpickled by
    ``load_memmap``), this format holds tensors only; a non-tensor entry is refused.

    Examples:
        >>> import tempfile, pathlib
        >>> from tensordict import NonTensorData
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "data.pt"
        >>> data = TensorDict({"x": torch.arange(3), "next": {"y": torch.ones(3, 2)}}, [3])
        >>> loaded = load_tensordict(save_tensordict(data, path))
        >>> (loaded == data).all(), loaded.batch_size
        (True, torch.Size([3]))
        >>> data["note"] = NonTensorData("text", batch_size=[3])
        >>> save_tensordict(data, path)
        Traceback (most recent call last):
        ...
        TypeError: save_tensordict stores tensors only, but entry 'note' is a NonTensorData.
    """
    names, values = [], []
    for key, value in data.items(include_nested=True, leaves_only=True, is_leaf=is_leaf_nontensor):
        name = key if isinstance(key, str) else ".".join(key)
        if not isinstance(value, torch.Tensor):
            raise TypeError(
                f"save_tensordict stores tensors only, but entry {name!r} is a {type(value).__name__}."
            )
        value = value.detach().cpu()
        # torch.save writes a view's whole storage: a slice of a large buffer is copied first
        if value.untyped_storage().nbytes() != value.nbytes or not value.is_contiguous():
            value = value.clone(memory_format=torch.contiguous_format)
        names.append([key] if isinstance(key, str) else list(key))
        values.append(value)
    payload = {
        "format": TENSORDICT_FORMAT,
        "version": TENSORDICT_VERSION,
        "batch_size": list(data.batch_size),
        "keys": names,
        "values": values,
    }
    return save_checkpoint(payload, path)


def load_tensordict(
    path: str | os.PathLike, *, map_location: str | torch.device | None = "cpu"
) -> TensorDict:
    """Reads what :func:`save_tensordict` wrote (see its example), never unpickling code.

    Raises:
        FileNotFoundError: no file at ``path``.
        CheckpointError: the file is not in this format, or its entries disagree.
    """
    payload = load_checkpoint(path, map_location=map_location)
    if not isinstance(payload, dict) or payload.get("format") != TENSORDICT_FORMAT:
        raise CheckpointError(
            f"{path} is not a tensordict file written by save_tensordict "
            f"(format {payload.get('format') if isinstance(payload, dict) else None!r}, "
            f"expected {TENSORDICT_FORMAT!r})."
        )
    names, values = payload["keys"], payload["values"]
    batch_size = torch.Size(payload["batch_size"])
    if len(names) != len(values):
        raise CheckpointError(f"{path} holds {len(names)} keys but {len(values)} tensors.")
    data = TensorDict(batch_size=batch_size)
    for name, value in zip(names, values, strict=True):
        if not isinstance(value, torch.Tensor) or value.shape[: len(batch_size)] != batch_size:
            raise CheckpointError(
                f"{path}: entry {'.'.join(name)!r} has shape "
                f"{getattr(value, 'shape', None)}, expected a tensor of batch size {list(batch_size)}."
            )
        data.set(tuple(name), value)
    return data


_MEMMAP_DTYPES = {
    str(d): d
    for d in (
        *(torch.float16, torch.bfloat16, torch.float32, torch.float64, torch.bool),
        *(torch.uint8, torch.int8, torch.int16, torch.int32, torch.int64),
    )
}
# the folder's own metadata; an entry (a key of the tensordict) is a dict instead
_MEMMAP_META = ("shape", "device", "_type", "_format_version", "_class", "_names")


def read_memmap_tensors(folder: str | os.PathLike) -> TensorDict:
    """Reads the plain tensors of a ``TensorDict.memmap`` folder without unpickling or imports.

    ``TensorDict.load_memmap`` unpickles non-tensor entries and imports the classes the
    metadata names; this reader only parses the JSON metadata and the raw ``.memmap``
    bytes, checks their sizes, and refuses anything else. It reads the replay buffers and
    datasets written before the tensor-only format (:func:`save_tensordict`).

    Raises:
        CheckpointError: an entry that is not a plain tensor (a pickle, a tensorclass, a
            nested tensor), a file of the wrong size, or unreadable metadata.

    Examples:
        >>> import tempfile, pathlib
        >>> folder = pathlib.Path(tempfile.mkdtemp()) / "mm"
        >>> data = TensorDict({"x": torch.arange(4.0), "next": {"y": torch.ones(4, 2)}}, [4])
        >>> _ = data.memmap(folder)
        >>> (read_memmap_tensors(folder) == data).all()
        True
    """
    folder = Path(folder)
    try:
        meta = json.loads((folder / "meta.json").read_text())
        batch_size = torch.Size(meta["shape"])
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise CheckpointError(f"{folder}/meta.json is missing or damaged: {err}") from err
    if meta.get("_class", "tensordict:TensorDict") != "tensordict:TensorDict":
        raise CheckpointError(f"{folder} holds a {meta['_class']}, not a plain TensorDict.")
    data = TensorDict(batch_size=batch_size)
    for name, entry in meta.items():
        if name in _MEMMAP_META and not isinstance(entry, dict):
            continue
        if Path(name).name != name or name in ("", ".", ".."):
            raise CheckpointError(f"{folder}/meta.json names an entry {name!r} outside it.")
        if isinstance(entry, dict) and entry.get("type") == "TensorDict":
            data.set(name, read_memmap_tensors(folder / name))
            continue
        dtype = _MEMMAP_DTYPES.get(entry.get("dtype")) if isinstance(entry, dict) else None
        if dtype is None or entry.get("is_nested"):
            raise CheckpointError(
                f"{folder}: entry {name!r} is not a plain tensor ({entry!r}): not read, "
                "since loading it could unpickle code."
            )
        shape = torch.Size(entry["shape"])
        path = folder / f"{name}.memmap"
        nbytes = shape.numel() * dtype.itemsize
        if not path.is_file() or path.stat().st_size != nbytes:
            found = path.stat().st_size if path.is_file() else "no"
            raise CheckpointError(f"{path} is damaged: {found} bytes, expected {nbytes}.")
        value = torch.from_file(str(path), shared=False, size=shape.numel(), dtype=dtype)
        data.set(name, value.reshape(shape))
    return data


# ---------------------------------------------------------------- run checkpoint folders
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
        acsf_torchrl.utils.checkpoint.CheckpointError: .../checkpoint/state.pt is damaged: its sha256 ...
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
    if manifest.get("format") != RUN_FORMAT or manifest.get("version") != RUN_VERSION:
        raise CheckpointError(
            f"{folder} is format {manifest.get('format')!r} version {manifest.get('version')!r}, "
            f"expected {RUN_FORMAT!r} version {RUN_VERSION}."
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
        replay_buffer: a TorchRL replay buffer on a tensor storage (or None: no items).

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
    if size:
        save_tensordict(replay_buffer.storage[:size], tmp / REPLAY_FILE)
    names = [STATE_FILE] + ([REPLAY_FILE] if size else [])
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
) -> TensorDict:
    size = int(state["replay"]["size"])
    if not size:
        return TensorDict(batch_size=[0])
    replay_path = folder / ("replay" if legacy else REPLAY_FILE)
    if legacy:
        items = read_memmap_tensors(replay_path)
    else:
        items = load_tensordict(replay_path, map_location=map_location)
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
    state are restored: the next write lands where the saved buffer's would.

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
        # extending an empty buffer puts the items back at the same storage indices
        replay_buffer.extend(items)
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

    ``allow_unverified`` as in :func:`load_run_checkpoint`; no items: a batch of 0.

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
    return _read_replay(folder, state, legacy, map_location)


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


def get_rng_state() -> dict[str, Any]:
    """The Python, NumPy and torch RNG states, as tensors and plain values.

    Examples:
        >>> state = get_rng_state()
        >>> a = torch.rand(1); set_rng_state(state); b = torch.rand(1)
        >>> torch.equal(a, b)
        True
    """
    kind, keys, pos, has_gauss, cached = np.random.get_state()
    return {
        "python": random.getstate(),
        "numpy": {
            "kind": kind,
            "keys": torch.from_numpy(keys.astype(np.int64)),
            "pos": int(pos),
            "has_gauss": int(has_gauss),
            "cached": float(cached),
        },
        "torch": torch.get_rng_state(),
    }


def set_rng_state(state: dict[str, Any]) -> None:
    """Restores what :func:`get_rng_state` returned (see its example)."""
    python = state["python"]
    random.setstate((python[0], tuple(python[1]), python[2]))
    np_state = state["numpy"]
    np.random.set_state(
        (
            np_state["kind"],
            np_state["keys"].numpy().astype(np.uint32),
            np_state["pos"],
            np_state["has_gauss"],
            np_state["cached"],
        )
    )
    torch.set_rng_state(state["torch"])
