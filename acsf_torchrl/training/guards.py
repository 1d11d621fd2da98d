"""Training guards: a NaN or infinity stops the run before it reaches the buffer or a step."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import torch
from tensordict import TensorDictBase

__all__ = ["NonFiniteError", "check_finite", "check_transitions", "check_update"]


class NonFiniteError(FloatingPointError):
    """A NaN or infinity in a transition, a loss, a gradient or a parameter: the run stops."""


def check_finite(
    named: Iterable[tuple[Any, torch.Tensor | None]], *, what: str, where: str
) -> None:
    """Raises :class:`NonFiniteError` naming the first non-finite tensor of ``named``.

    One device sync for all of them. A sum of finite numbers that is finite proves them all
    finite (a NaN or infinity makes the sum NaN or infinite), so the check costs one ``sum``
    per tensor; only when a sum is not finite (a non-finite entry, or finite ones whose sum
    overflows) does the exact ``isfinite`` test run, to name the tensors or to let them pass.
    """
    named = [(n, t) for n, t in named if t is not None and t.is_floating_point()]
    if not named:
        return
    if bool(torch.stack([t.sum() for _, t in named]).isfinite().all()):
        return
    finite = torch.stack([t.isfinite().all() for _, t in named])
    if bool(finite.all()):
        return
    bad = [name for (name, _), ok in zip(named, finite.tolist(), strict=True) if not ok]
    more = f" (and {len(bad) - 4} more)" if len(bad) > 4 else ""
    names = ", ".join(repr(name) for name in bad[:4])
    raise NonFiniteError(f"non-finite {what} {names}{more} {where}.")


def check_transitions(data: TensorDictBase, *, frames: int) -> None:
    """Refuses a collected batch with a NaN or infinity before it enters the replay buffer."""
    check_finite(
        data.items(include_nested=True, leaves_only=True),
        what="transition entries",
        where=f"in the batch collected after {frames} frames: it is not added to the replay "
        "buffer and the run stops (the env or the features produced it)",
    )


def check_update(
    losses: Mapping[str, torch.Tensor] | TensorDictBase, module: torch.nn.Module, *, step: int
) -> None:
    """Refuses an update whose ``loss_*`` or gradients are not finite, before ``optimizer.step()``."""
    where = f"at update {step}: stopped before optimizer.step(), the last checkpoint is untouched"
    check_finite(
        ((k, v) for k, v in losses.items() if k.startswith("loss_")), what="losses", where=where
    )
    check_finite(
        ((n, p.grad) for n, p in module.named_parameters()), what="gradients of", where=where
    )
