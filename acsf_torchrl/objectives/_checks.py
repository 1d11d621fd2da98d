"""Input checks of SFSACLoss: clear errors naming keys and shapes, raised before any write."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torch import Tensor


def check_keys(tensordict: TensorDictBase, in_keys: Iterable[NestedKey]) -> None:
    """Raise ``KeyError`` naming the first of ``in_keys`` missing from ``tensordict``."""
    for key in in_keys:
        if tensordict.get(key, None) is None:
            raise KeyError(f"SFSACLoss: key {key!r} is missing from the batch.")


def check_batch(tensordict: TensorDictBase, phi: Tensor, w: Tensor, tensor_keys: Any) -> None:
    """Raise ``ValueError`` on shapes other than phi, w ``[*B, D]``, terminated ``[*B, 1]``, or NaN."""
    batch = tuple(tensordict.batch_size)
    features_key = ("next", tensor_keys.features)
    if phi.ndim != len(batch) + 1 or tuple(phi.shape[:-1]) != batch:
        raise ValueError(
            f"SFSACLoss: {features_key!r} has shape {tuple(phi.shape)}, "
            f"expected (*batch, D) with batch={batch}."
        )
    if w.shape != phi.shape:
        raise ValueError(
            f"SFSACLoss: task weights {tensor_keys.task_weights!r} of shape {tuple(w.shape)} and "
            f"features {features_key!r} of shape {tuple(phi.shape)} disagree (D must match)."
        )
    terminated_key = ("next", tensor_keys.terminated)
    terminated = tensordict.get(terminated_key)
    if tuple(terminated.shape) != (*batch, 1):
        raise ValueError(
            f"SFSACLoss: {terminated_key!r} has shape {tuple(terminated.shape)}, "
            f"expected {(*batch, 1)}."
        )
    reward_key = ("next", tensor_keys.reward)
    named = ((features_key, phi), (tensor_keys.task_weights, w), (reward_key, None))
    for key, value in named:
        value = tensordict.get(key, None) if value is None else value
        if value is not None:
            check_finite(value, key)


def check_finite(value: Tensor, key: NestedKey) -> None:
    """Raise on NaN or inf in ``value``: ``ValueError`` eagerly, ``RuntimeError`` when compiled.

    Under ``torch.compile`` a Python ``if`` on a tensor's value splits the graph (dynamo runs
    the rest of the frame eagerly); an async assert stays inside the compiled graph.
    """
    message = f"SFSACLoss: {key!r} (shape {tuple(value.shape)}) holds NaN or inf."
    if torch.compiler.is_compiling():
        torch._assert_async(torch.isfinite(value).all(), message)
    elif not torch.isfinite(value).all():
        raise ValueError(message)


def check_psi(psi: Tensor, phi: Tensor, *, psi_key: NestedKey, entropy_in: str) -> None:
    """Raise ``ValueError`` unless psi has ``D`` outputs (``D + 1`` for ``entropy_in="separate"``)."""
    d_out = phi.shape[-1] + int(entropy_in == "separate")
    if psi.shape[-1] != d_out:
        raise ValueError(
            f"SFSACLoss: {psi_key!r} has shape {tuple(psi.shape)} but features have "
            f"D={phi.shape[-1]}: psi needs {d_out} outputs with entropy_in={entropy_in!r}."
        )
