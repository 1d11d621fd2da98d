"""Input checks of SFSACLoss: clear errors naming keys, shapes and dtypes, raised before any write."""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Mapping
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torch import Tensor

from acsf_torchrl._finite import nonfinite
from acsf_torchrl.objectives._sac_args import CRITIC_LOSS_KEYS, SCALAR_OUTPUT_MODES


def check_keys(tensordict: TensorDictBase, in_keys: Iterable[NestedKey]) -> None:
    """Raise ``KeyError`` naming the first of ``in_keys`` missing from ``tensordict``."""
    for key in in_keys:
        if tensordict.get(key, None) is None:
            raise KeyError(f"SFSACLoss: key {key!r} is missing from the batch.")


def check_batch(
    tensordict: TensorDictBase,
    phi: Tensor,
    w: Tensor,
    tensor_keys: Any,
    *,
    in_keys: Iterable[NestedKey],
    dtype: torch.dtype,
) -> None:
    """Refuse a batch the loss would silently get wrong.

    ``ValueError`` on an empty batch, shapes other than phi, w ``[*B, D]``, terminated
    ``[*B, 1]``, or NaN / inf in any floating input; ``TypeError`` on a ``terminated`` that is
    not ``torch.bool`` (``~`` on an int flips gamma's sign: ``~0 == -1``) or a floating input
    whose dtype is not the networks' ``dtype``.
    """
    batch = tuple(tensordict.batch_size)
    if tensordict.batch_size.numel() == 0:
        raise ValueError(f"SFSACLoss: the batch is empty (batch_size={batch}).")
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
    if terminated.dtype != torch.bool:
        raise TypeError(
            f"SFSACLoss: {terminated_key!r} has dtype {terminated.dtype}, expected torch.bool "
            "(cast it with .bool(): the bootstrap mask is ~terminated, and ~ of an int is -1 - x)."
        )
    floats = {key: tensordict.get(key) for key in in_keys}
    floats[tensor_keys.task_weights] = w
    reward_key = ("next", tensor_keys.reward)
    if tensordict.get(reward_key, None) is not None:
        floats[reward_key] = tensordict.get(reward_key)
    floats = {k: v for k, v in floats.items() if torch.is_floating_point(v)}
    for key, value in floats.items():
        if value.dtype != dtype:
            raise TypeError(
                f"SFSACLoss: {key!r} has dtype {value.dtype}, expected {dtype} (the networks' "
                "dtype): cast the batch, e.g. with a DoubleToFloat transform or .float()."
            )
    check_finite(floats)


def check_finite(values: Mapping[NestedKey, Tensor]) -> None:
    """Raise on NaN or inf in any of ``values``: ``ValueError`` eagerly, ``RuntimeError`` compiled.

    Under ``torch.compile`` a Python ``if`` on a tensor's value splits the graph (dynamo runs
    the rest of the frame eagerly); an async assert stays inside the compiled graph. Eagerly,
    :func:`acsf_torchrl._finite.nonfinite`: one ``sum`` per key and a single device sync.
    """

    def message(key: NestedKey, value: Tensor) -> str:
        return f"SFSACLoss: {key!r} (shape {tuple(value.shape)}) holds NaN or inf."

    if torch.compiler.is_compiling():
        for key, value in values.items():
            # private in torch, no public in-graph assert: pinned by tests/test_private_names.py
            torch._assert_async(torch.isfinite(value).all(), message(key, value))
        return
    bad = nonfinite(list(values.items()))
    if bad:
        raise ValueError(message(bad[0], values[bad[0]]))


def check_psi(psi: Tensor, phi: Tensor, *, psi_key: NestedKey, entropy_in: str) -> None:
    """Raise ``ValueError`` unless psi has ``D`` outputs (``D + 1`` for ``entropy_in="separate"``)."""
    d_out = phi.shape[-1] + int(entropy_in == "separate")
    if psi.shape[-1] != d_out:
        raise ValueError(
            f"SFSACLoss: {psi_key!r} has shape {tuple(psi.shape)} but features have "
            f"D={phi.shape[-1]}: psi needs {d_out} outputs with entropy_in={entropy_in!r}."
        )


def warn_entropy_scale(w: Tensor, *, atol: float = 1e-3) -> None:
    """Warn when ``sum(w) != 1``: with the bonus in every feature the temperature is scaled.

    With ``entropy_in="features"`` (eq. 5) ``Q = psi . w`` carries ``sum(w)`` times the
    entropy bonus of each feature, so the effective temperature is ``alpha * sum(w)``.
    """
    total = w.detach().sum(-1)
    if (total - 1).abs().max() <= atol:
        return
    low, high = float(total.min()), float(total.max())
    warnings.warn(
        f"SFSACLoss(entropy_in='features'): sum(w) spans [{low:.3g}, {high:.3g}] in this batch, "
        "not 1: Q = psi . w carries the entropy bonus times sum(w), so the effective temperature "
        "is alpha * sum(w) (negative where sum(w) < 0). Use entropy_in='separate' (psi with "
        "entropy_component=True) for the soft Q of any w, or task weights that sum to 1. "
        "Checked on the first batch only.",
        UserWarning,
        stacklevel=4,
    )


TWIN_RULES = ("feature_mean", "q", "elementwise")
ENTROPY_PLACEMENTS = ("features", "separate")
PSI_LOSSES = ("per_feature", "q", "task_metric")
ENTROPY_LOSSES = ("in_q", "own")


def check_options(loss: Any, task_metric: Tensor | None) -> str | None:
    """Refuse SFSACLoss options by name, read from ``loss``'s attributes once they are set.

    Returns ``scalar_output_mode`` as the loss uses it.
    """
    twin_rule, entropy_in, psi_loss = loss.twin_rule, loss.entropy_in, loss.psi_loss
    entropy_loss, reduction, loss_function = loss.entropy_loss, loss.reduction, loss.loss_function
    scalar_output_mode, critic_loss_key = loss.scalar_output_mode, loss.critic_loss_key
    for name, value, allowed in (
        ("twin_rule", twin_rule, TWIN_RULES),
        ("entropy_in", entropy_in, ENTROPY_PLACEMENTS),
        ("psi_loss", psi_loss, PSI_LOSSES),
        ("entropy_loss", entropy_loss, ENTROPY_LOSSES),
        ("reduction", reduction, ("mean", "sum", "none")),
        ("scalar_output_mode", scalar_output_mode, SCALAR_OUTPUT_MODES),
        ("critic_loss_key", critic_loss_key, CRITIC_LOSS_KEYS),
    ):
        if value not in allowed:
            raise ValueError(f"{name} must be one of {allowed}, got {value!r}.")
    if psi_loss == "task_metric" and loss_function != "l2":
        raise ValueError(
            f"psi_loss='task_metric' is a quadratic form: it needs loss_function='l2', "
            f"got {loss_function!r} (psi_loss='q' accepts any distance)."
        )
    if entropy_loss == "own" and entropy_in != "separate":
        raise ValueError(
            "entropy_loss='own' regresses the separate entropy component psi_H on its own: it "
            f"needs entropy_in='separate', got {entropy_in!r}."
        )
    if task_metric is not None and psi_loss != "task_metric":
        raise ValueError(f"task_metric is only used by psi_loss='task_metric', not {psi_loss!r}.")
    if reduction == "none" and scalar_output_mode is None:
        warnings.warn(  # SACLoss's behaviour: per-sample losses leave no room for scalars
            "SFSACLoss with reduction='none' leaves the scalar diagnostics (alpha, entropy, "
            "q_value, psi_td_error) out of its output; pass scalar_output_mode='exclude' to "
            "silence this or 'non_tensor' to keep them as non-tensor entries.",
            UserWarning,
            stacklevel=3,
        )
        return "exclude"
    return scalar_output_mode


def as_task_metric(task_metric: Tensor) -> Tensor:
    """``task_metric`` as a float32 ``[D', D']`` symmetric matrix, or a ``ValueError``."""
    task_metric = torch.as_tensor(task_metric, dtype=torch.float32)
    if task_metric.ndim != 2 or task_metric.shape[0] != task_metric.shape[1]:
        raise ValueError(
            f"task_metric must be a square [D', D'] matrix, got shape {tuple(task_metric.shape)}."
        )
    if not torch.allclose(task_metric, task_metric.T, atol=1e-6):
        raise ValueError("task_metric must be symmetric (a second moment E[w w^T]).")
    return task_metric
