"""Single-file formats: a state dict (:func:`save_checkpoint`) and a tensordict file.

Nothing here unpickles code: every file is read with ``torch.load(weights_only=True)``
(tensors, numbers, strings, lists, dicts) or ``json``. A tensordict file holds its tensors
in memory when written and read; the chunked format for data larger than RAM (a replay
buffer) is :mod:`acsf_torchrl.checkpoint.chunked`. The run checkpoint folder built on these
formats is :mod:`acsf_torchrl.checkpoint.run`.
"""

from __future__ import annotations

import contextlib
import json
import os
import pickle
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any, BinaryIO

import torch
from tensordict import TensorDict, TensorDictBase, is_leaf_nontensor

__all__ = [
    "CheckpointError",
    "load_checkpoint",
    "load_tensordict",
    "read_memmap_tensors",
    "save_checkpoint",
    "save_tensordict",
]

TENSORDICT_FORMAT, TENSORDICT_VERSION = "acsf_torchrl.tensordict", 1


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
    with atomic_file(path) as f:
        torch.save(obj, f)
    return path


@contextlib.contextmanager
def atomic_file(path: Path) -> Iterator[BinaryIO]:
    """A binary file that replaces ``path`` in one ``os.replace`` when the block ends.

    The bytes go to a temporary file in the same folder, flushed and fsynced before the
    rename; an error in the block removes it and leaves ``path`` as it was.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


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
        CheckpointError: the file holds more than tensors and plain containers (a pickle that
            would run code when loaded): refused by name, never loaded.

    Examples:
        >>> load_checkpoint("/nonexistent/ckpt.pt")
        Traceback (most recent call last):
        ...
        FileNotFoundError: no checkpoint at /nonexistent/ckpt.pt
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {path}")
    try:
        return torch.load(path, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as err:  # torch's own message advises weights_only=False
        raise CheckpointError(
            f"{path} holds objects other than tensors and plain containers: refused, not "
            "loaded (loading it unrestricted could run code). Rewrite it with save_checkpoint."
        ) from err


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

    A file of the chunked format (:func:`~acsf_torchrl.checkpoint.save_tensordict_chunked`)
    is read too, whole, chunk by chunk into its tensors.

    Raises:
        FileNotFoundError: no file at ``path``.
        CheckpointError: the file is not in this format, or its entries disagree.
    """
    payload = load_checkpoint(path, map_location=map_location)
    if (
        isinstance(payload, dict)
        and payload.get("version", TENSORDICT_VERSION) != TENSORDICT_VERSION
    ):
        from acsf_torchrl.checkpoint.chunked import TensorDictChunks  # built on this module

        return TensorDictChunks(path, map_location=map_location).load()
    return _tensordict_from_payload(Path(path), payload)


def _tensordict_from_payload(path: Path, payload: Any) -> TensorDict:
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
