"""The chunked tensordict format: raw leaf files, written and read a chunk of rows at a time.

A replay buffer on ``LazyMemmapStorage`` exists to be larger than RAM, so its checkpoint
must not need it in memory: :func:`~acsf_torchrl.checkpoint.save_tensordict` copies each
leaf into one ``torch.save`` file, and ``torch.load`` reads a file back whole. This format
holds about a chunk (:data:`CHUNK_BYTES`) in memory at a time besides the storage itself,
whatever the size of the buffer:

      <name>.pt        the index (save_checkpoint): format, version 2, batch size, byte
                       order, and per entry its key, dtype, shape, bytes and sha256
      <name>.<i>.raw   entry i's bytes in C order, row after row: no header, nothing pickled

A leaf is written a chunk of rows at a time, each chunk a view of the storage (a memmap
storage's rows go from its files to the raw file); it is read back a chunk of rows of every
entry at a time (:class:`TensorDictChunks`), which a replay buffer extends with, so a memmap
storage is refilled straight into its files. The index records each raw file's size and
sha256, checked when it is read: a truncated or changed file is refused by name.
"""

from __future__ import annotations

import hashlib
import os
import sys
from collections.abc import Iterator
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase, is_leaf_nontensor

from acsf_torchrl.checkpoint.files import (
    _MEMMAP_DTYPES,
    TENSORDICT_FORMAT,
    CheckpointError,
    _tensordict_from_payload,
    atomic_file,
    load_checkpoint,
    save_checkpoint,
)

__all__ = ["CHUNK_BYTES", "TensorDictChunks", "save_tensordict_chunked"]

CHUNKED_VERSION = 2
CHUNK_BYTES = 64 << 20
"""The default size of a chunk: about what saving or loading holds in memory at once.

Read when each call starts (set it to change the default of every later call)."""
_DTYPES = {
    **_MEMMAP_DTYPES,
    "torch.complex64": torch.complex64,
    "torch.complex128": torch.complex128,
}


def _raw_path(path: Path, index: int) -> Path:
    # derived from the index's name, never read from it: an index cannot point elsewhere
    return path.with_name(f"{path.stem}.{index}.raw")


def _as_bytes(value: torch.Tensor) -> Any:
    """A contiguous CPU tensor's bytes as a buffer (a view: nothing copied)."""
    return value.reshape(-1).view(torch.uint8).numpy()


def _rows_per_chunk(row_bytes: int, chunk_bytes: int) -> int:
    return max(1, chunk_bytes // max(1, row_bytes))


def save_tensordict_chunked(
    data: TensorDictBase, path: str | os.PathLike, *, chunk_bytes: int | None = None
) -> list[Path]:
    """Writes the tensor leaves of ``data`` as the index ``path`` and one raw file per leaf.

    Each leaf goes out ``chunk_bytes`` at a time (a chunk of rows along the first batch
    dimension, one row at least), so a memmap-backed ``data`` is never copied into memory
    whole. Each raw file is written beside its name and renamed into place; the index is
    written last (:func:`save_checkpoint`, atomic), with the sizes and hashes of the raw
    files: a write cut short is refused by :class:`TensorDictChunks`, never read.

    Args:
        data: a tensordict of tensors with at least one batch dimension; a non-tensor entry
            is refused, as by :func:`~acsf_torchrl.checkpoint.save_tensordict`.
        path: the index file; the raw files are ``<stem>.<i>.raw`` beside it.

    Keyword Args:
        chunk_bytes: the most bytes of a leaf handled at once (default :data:`CHUNK_BYTES`).

    Returns:
        The files written: the index, then the raw files.

    Examples:
        >>> import tempfile, pathlib
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "data.pt"
        >>> data = TensorDict({"x": torch.arange(5), "next": {"y": torch.ones(5, 2)}}, [5])
        >>> [p.name for p in save_tensordict_chunked(data, path, chunk_bytes=16)]
        ['data.pt', 'data.0.raw', 'data.1.raw']
        >>> [chunk.batch_size[0] for chunk in TensorDictChunks(path, chunk_bytes=32)]
        [2, 2, 1]
        >>> (TensorDictChunks(path).load() == data).all()
        True
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    chunk_bytes = CHUNK_BYTES if chunk_bytes is None else int(chunk_bytes)
    if not data.batch_dims:
        raise ValueError("save_tensordict_chunked needs a batch dimension to chunk along.")
    entries, written = [], []
    leaves = data.items(include_nested=True, leaves_only=True, is_leaf=is_leaf_nontensor)
    for index, (key, value) in enumerate(leaves):
        name = key if isinstance(key, str) else ".".join(key)
        if not isinstance(value, torch.Tensor):
            raise TypeError(
                f"save_tensordict_chunked stores tensors only, but entry {name!r} is a "
                f"{type(value).__name__}."
            )
        if str(value.dtype) not in _DTYPES:
            raise TypeError(f"entry {name!r} has dtype {value.dtype}, which is not stored raw.")
        raw = _raw_path(path, index)
        record = _write_raw(value.detach(), raw, chunk_bytes)
        entries.append(
            {
                "key": [key] if isinstance(key, str) else list(key),
                "dtype": str(value.dtype),
                "shape": list(value.shape),
                **record,
            }
        )
        written.append(raw)
    index = {
        "format": TENSORDICT_FORMAT,
        "version": CHUNKED_VERSION,
        "batch_size": list(data.batch_size),
        "byteorder": sys.byteorder,
        "entries": entries,
    }
    return [save_checkpoint(index, path), *written]


def _write_raw(value: torch.Tensor, raw: Path, chunk_bytes: int) -> dict[str, Any]:
    rows = _rows_per_chunk(value[:1].nbytes, chunk_bytes)
    digest = hashlib.sha256()
    with atomic_file(raw) as f:
        for start in range(0, value.shape[0], rows):
            # a view of the storage's rows; copied only from another device or layout
            chunk = _as_bytes(value[start : start + rows].cpu().contiguous())
            digest.update(chunk)
            f.write(chunk)
    return {"bytes": value.nbytes, "sha256": digest.hexdigest()}


class TensorDictChunks:
    """A tensordict file read a chunk of rows at a time: iterate it, or :meth:`load` it whole.

    Opening checks the index and the size of every raw file (a missing or truncated one is
    refused by name); reading checks each raw file's sha256 once its last chunk is read,
    and raises, naming it, before the iteration ends. Files of the single-file format
    (:func:`~acsf_torchrl.checkpoint.save_tensordict`, version 1) are read whole, as before,
    and given out as one chunk.

    Args:
        path: the index written by :func:`save_tensordict_chunked` (or a version 1 file).

    Keyword Args:
        chunk_bytes: the most bytes of a chunk, all its entries together (default
            :data:`CHUNK_BYTES`; one row at least).
        map_location: where the chunks' tensors go.

    Raises:
        FileNotFoundError: no file at ``path``.
        CheckpointError: the index or a raw file is damaged, or not in this format.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        chunk_bytes: int | None = None,
        map_location: str | torch.device | None = "cpu",
    ) -> None:
        self.path = Path(path)
        self.chunk_bytes = CHUNK_BYTES if chunk_bytes is None else int(chunk_bytes)
        self.map_location = map_location
        payload = load_checkpoint(self.path, map_location=map_location)
        if not isinstance(payload, dict) or payload.get("format") != TENSORDICT_FORMAT:
            found = payload.get("format") if isinstance(payload, dict) else None
            raise CheckpointError(
                f"{self.path} is not a tensordict file (format {found!r}, expected "
                f"{TENSORDICT_FORMAT!r})."
            )
        self._whole, self.entries, self.files = None, [], []
        if payload.get("version", 1) != CHUNKED_VERSION:  # the single-file format
            self._whole = _tensordict_from_payload(self.path, payload)
            self.batch_size = self._whole.batch_size
            return
        try:
            self.batch_size = torch.Size(payload["batch_size"])
            entries = list(payload["entries"])
            byteorder = payload["byteorder"]
        except (KeyError, TypeError, ValueError) as err:
            raise CheckpointError(f"{self.path} is a damaged index: {err!r}") from err
        if not self.batch_size:
            raise CheckpointError(f"{self.path} is a damaged index: no batch dimension.")
        if byteorder != sys.byteorder:
            raise CheckpointError(
                f"{self.path} was written {byteorder}-endian; this machine is {sys.byteorder}."
            )
        for index, entry in enumerate(entries):
            self.entries.append(self._check_entry(index, entry))
            self.files.append(_raw_path(self.path, index))

    def _check_entry(self, index: int, entry: Any) -> dict[str, Any]:
        raw = _raw_path(self.path, index)
        try:
            key, dtype = tuple(entry["key"]), _DTYPES[entry["dtype"]]
            shape, nbytes, sha256 = torch.Size(entry["shape"]), int(entry["bytes"]), entry["sha256"]
        except (KeyError, TypeError, ValueError) as err:
            raise CheckpointError(f"{self.path}: entry {index} is damaged: {err!r}") from err
        name = ".".join(map(str, key))
        if not key or not all(isinstance(part, str) for part in key):
            raise CheckpointError(f"{self.path}: entry {index} has the key {key!r}.")
        if (
            shape[: len(self.batch_size)] != self.batch_size
            or nbytes != shape.numel() * dtype.itemsize
        ):
            raise CheckpointError(
                f"{self.path}: entry {name!r} has shape {list(shape)} and {nbytes} bytes, "
                f"expected batch size {list(self.batch_size)}."
            )
        if not raw.is_file():
            raise CheckpointError(f"{raw} is missing (entry {name!r} of {self.path}).")
        if raw.stat().st_size != nbytes:
            raise CheckpointError(
                f"{raw} is damaged: {raw.stat().st_size} bytes, but {nbytes} were written."
            )
        row_bytes = shape[1:].numel() * dtype.itemsize
        return {
            "key": key,
            "dtype": dtype,
            "shape": shape,
            "row_bytes": row_bytes,
            "sha256": sha256,
        }

    def __len__(self) -> int:
        return self.batch_size[0] if self.batch_size else 1

    def _to(self, data: TensorDict) -> TensorDict:
        device = self.map_location
        return data if device is None or torch.device(device).type == "cpu" else data.to(device)

    def __iter__(self) -> Iterator[TensorDict]:
        if self._whole is not None:
            yield self._whole
            return
        row_bytes = sum(entry["row_bytes"] for entry in self.entries)
        rows = _rows_per_chunk(row_bytes, self.chunk_bytes)
        with ExitStack() as stack:
            files = [stack.enter_context(raw.open("rb")) for raw in self.files]
            digests = [hashlib.sha256() for _ in self.files]
            for start in range(0, len(self), rows):
                stop = min(start + rows, len(self))
                chunk = TensorDict(batch_size=[stop - start, *self.batch_size[1:]])
                for entry, f, digest, raw in zip(
                    self.entries, files, digests, self.files, strict=True
                ):
                    value = torch.empty((stop - start, *entry["shape"][1:]), dtype=entry["dtype"])
                    self._read_into(value, f, digest, raw)
                    chunk.set(entry["key"], value)
                yield self._to(chunk)
            self._check_digests(digests)

    def load(self) -> TensorDict:
        """The whole tensordict in memory, each raw file read straight into its tensor."""
        if self._whole is not None:
            return self._whole
        data = TensorDict(batch_size=self.batch_size)
        digests = []
        for entry, raw in zip(self.entries, self.files, strict=True):
            value, digest = torch.empty(entry["shape"], dtype=entry["dtype"]), hashlib.sha256()
            rows = _rows_per_chunk(entry["row_bytes"], self.chunk_bytes)
            with raw.open("rb") as f:
                for start in range(0, len(self), rows):
                    self._read_into(value[start : start + rows], f, digest, raw)
            data.set(entry["key"], value)
            digests.append(digest)
        self._check_digests(digests)
        return self._to(data)

    @staticmethod
    def _read_into(value: torch.Tensor, f: Any, digest: Any, raw: Path) -> None:
        buffer = _as_bytes(value)
        if f.readinto(buffer) != buffer.nbytes:
            raise CheckpointError(f"{raw} is damaged: it ended early while being read.")
        digest.update(buffer)

    def _check_digests(self, digests: list[Any]) -> None:
        for entry, digest, raw in zip(self.entries, digests, self.files, strict=True):
            if digest.hexdigest() != entry["sha256"]:
                raise CheckpointError(
                    f"{raw} is damaged: its sha256 differs from the one recorded when it was "
                    "written."
                )
