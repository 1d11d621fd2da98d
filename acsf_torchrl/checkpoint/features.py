"""Save and load a learned ``phi`` / ``w`` pair, so RL recipes can plug pretrained features in.

Checkpoint format (a dict, written by :func:`save_decomposition` through
:func:`~acsf_torchrl.checkpoint.save_checkpoint`, read back with ``weights_only=True``)::

    {
        "format": "acsf_decomposition", "version": 1,
        "method": str,              # which decomposition produced it
        "feature_dim": int,         # D, checked against the config on load
        "phi_class": str,           # a name in MODULE_CLASSES, e.g. "FeatureNet"
        "phi_args": list,           # positional constructor arguments, e.g. [obs_dim, act_dim, D]
        "phi_kwargs": dict,         # keyword constructor arguments, e.g. {"num_cells": [256, 256]}
        "phi": dict,                # state dict
        "w_class", "w_args", "w_kwargs", "w": the same for w(g), or None when there is none
        "heads": Tensor[K, D] | None,  # stage-wise baseline: one w per training task
        "metrics": dict[str, float],   # reward MSE / R^2 at save time
        "sha256": str,              # of every other entry, checked on load (absent: older files)
    }

so ``FeatureNet(*ckpt["phi_args"], **ckpt["phi_kwargs"]).load_state_dict(ckpt["phi"])``
rebuilds ``phi`` (and likewise ``w``); :func:`load_decomposition` does exactly that.
"""

from __future__ import annotations

import hashlib
import os
import warnings
from pathlib import Path
from typing import Any

import torch
from tensordict.nn import TensorDictModuleBase

from acsf_torchrl.checkpoint.files import CheckpointError, load_checkpoint, save_checkpoint
from acsf_torchrl.checkpoint.run import check_feature_dim
from acsf_torchrl.modules import FeatureNet, ReacherL2Features, ReacherL2TaskWeights, TaskWeightNet

__all__ = ["MODULE_CLASSES", "build_module", "load_decomposition", "save_decomposition"]

#: The module classes a checkpoint may name.
MODULE_CLASSES: dict[str, type[TensorDictModuleBase]] = {
    "FeatureNet": FeatureNet,
    "TaskWeightNet": TaskWeightNet,
    "ReacherL2Features": ReacherL2Features,
    "ReacherL2TaskWeights": ReacherL2TaskWeights,
}
_FORMAT, _VERSION = "acsf_decomposition", 1


def build_module(spec: dict[str, Any]) -> TensorDictModuleBase:
    """Builds ``MODULE_CLASSES[spec["class"]](*spec["args"], **spec["kwargs"])``.

    Examples:
        >>> build_module({"class": "FeatureNet", "args": [8, 2, 4], "kwargs": {}}).feature_dim
        4
        >>> build_module({"class": "Linear", "args": [], "kwargs": {}})
        Traceback (most recent call last):
        ...
        ValueError: unknown module class 'Linear': expected one of ['FeatureNet', 'TaskWeightNet', 'ReacherL2Features', 'ReacherL2TaskWeights'].
    """
    name = spec["class"]
    if name not in MODULE_CLASSES:
        raise ValueError(f"unknown module class {name!r}: expected one of {list(MODULE_CLASSES)}.")
    return MODULE_CLASSES[name](*spec.get("args", ()), **spec.get("kwargs", {}))


def _plain(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def _entries(prefix: str, spec: dict[str, Any] | None, module: TensorDictModuleBase | None) -> dict:
    if spec is None or module is None:
        return {prefix: None, f"{prefix}_class": None, f"{prefix}_args": [], f"{prefix}_kwargs": {}}
    return {
        prefix: {k: v.detach().cpu() for k, v in module.state_dict().items()},
        f"{prefix}_class": spec["class"],
        f"{prefix}_args": [_plain(a) for a in spec.get("args", ())],
        f"{prefix}_kwargs": {k: _plain(v) for k, v in spec.get("kwargs", {}).items()},
    }


def _digest(checkpoint: dict[str, Any]) -> str:
    """sha256 of every entry but ``"sha256"``: tensors by dtype, shape and bytes, the rest by repr."""
    digest = hashlib.sha256()

    def feed(value: Any) -> None:
        if isinstance(value, torch.Tensor):
            t = value.detach().cpu().contiguous()
            digest.update(f"{t.dtype}{tuple(t.shape)}".encode())
            digest.update(t.reshape(-1).view(torch.uint8).numpy().tobytes())
        elif isinstance(value, dict):
            for key, item in value.items():
                digest.update(repr(key).encode())
                feed(item)
        elif isinstance(value, list | tuple):
            digest.update(f"{type(value).__name__}{len(value)}".encode())
            for item in value:
                feed(item)
        else:
            digest.update(repr(value).encode())

    feed({k: v for k, v in checkpoint.items() if k != "sha256"})
    return digest.hexdigest()


def save_decomposition(
    path: str | os.PathLike,
    *,
    method: str,
    phi_spec: dict[str, Any],
    phi: TensorDictModuleBase,
    task_weights_spec: dict[str, Any] | None = None,
    task_weights: TensorDictModuleBase | None = None,
    heads: torch.Tensor | None = None,
    metrics: dict[str, float] | None = None,
) -> Path:
    """Writes ``phi`` (and ``w`` or the stage-wise heads) in the format of the module docstring.

    Args:
        path: destination file (written atomically).

    Keyword Args:
        method: name of the decomposition method.
        phi_spec: ``{"class": ..., "args": [...], "kwargs": {...}}`` that built ``phi``.
        phi: the feature module.
        task_weights_spec: same for ``w`` (None when there is no ``w(g)`` network).
        task_weights: the task-weight module.
        heads: ``[K, D]`` per-task weights of the stage-wise baseline.
        metrics: reward metrics to keep with the checkpoint.

    Examples:
        >>> import tempfile
        >>> spec = {"class": "FeatureNet", "args": [8, 2, 4], "kwargs": {"num_cells": (16,)}}
        >>> phi = build_module(spec)
        >>> path = save_decomposition(tempfile.mkdtemp() + "/phi_w.pt", method="joint",
        ...                           phi_spec=spec, phi=phi)
        >>> phi2, w, ckpt = load_decomposition(path, feature_dim=4)
        >>> all(torch.equal(a, b) for a, b in zip(phi.parameters(), phi2.parameters())), w
        (True, None)
        >>> load_decomposition(path, feature_dim=8)
        Traceback (most recent call last):
        ...
        ValueError: ...phi_w.pt has feature_dim=4 but the config expects feature_dim=8.
    """
    checkpoint = {
        "format": _FORMAT,
        "version": _VERSION,
        "method": method,
        "feature_dim": int(phi.feature_dim),
        **_entries("phi", phi_spec, phi),
        **_entries("w", task_weights_spec, task_weights),
        "heads": None if heads is None else heads.detach().cpu(),
        "metrics": dict(metrics or {}),
    }
    checkpoint["sha256"] = _digest(checkpoint)
    return save_checkpoint(checkpoint, path)


def load_decomposition(
    path: str | os.PathLike,
    *,
    feature_dim: int,
    device: torch.device | str = "cpu",
) -> tuple[TensorDictModuleBase, TensorDictModuleBase | None, dict[str, Any]]:
    """Rebuilds ``phi`` and ``w`` from a checkpoint written by :func:`save_decomposition`.

    Args:
        path: the checkpoint file.

    Keyword Args:
        feature_dim: the ``D`` the caller's config expects; a different one is an error.
        device: where the modules go.

    Returns:
        ``(phi, w, checkpoint)``; ``w`` is None when the checkpoint has no ``w(g)``
        network (the stage-wise baseline: see ``checkpoint["heads"]``).

    Raises:
        FileNotFoundError: no file at ``path``.
        ValueError: not a decomposition checkpoint, ``feature_dim`` differs, or the file
            changed since it was written (``CheckpointError``: its ``sha256`` differs).
    """
    checkpoint = load_checkpoint(path)
    if checkpoint.get("format") != _FORMAT:
        raise ValueError(f"{path} is not a phi / w checkpoint (no format={_FORMAT!r} entry).")
    if "sha256" not in checkpoint:
        warnings.warn(f"{path} has no sha256 entry (an older file): read unverified.", stacklevel=2)
    elif _digest(checkpoint) != checkpoint["sha256"]:
        raise CheckpointError(
            f"{path} is damaged: its contents differ from the sha256 recorded when it was written."
        )
    check_feature_dim(checkpoint, feature_dim, source=str(path))
    modules = []
    for prefix in ("phi", "w"):
        if checkpoint[prefix] is None:
            modules.append(None)
            continue
        spec = {k: checkpoint[f"{prefix}_{k}"] for k in ("class", "args", "kwargs")}
        module = build_module(spec)
        module.load_state_dict(checkpoint[prefix])
        modules.append(module.to(device))
    return modules[0], modules[1], checkpoint
