"""Checkpoint io: atomic writes, safe loads (``weights_only=True``), clear mismatch errors."""

from __future__ import annotations

import os
import random
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

__all__ = [
    "check_feature_dim",
    "get_rng_state",
    "load_checkpoint",
    "save_checkpoint",
    "set_rng_state",
]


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
