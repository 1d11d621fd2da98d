"""Training guards: a NaN or infinity stops the run before it reaches the buffer or a step."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import torch
from tensordict import TensorDictBase

from acsf_torchrl._finite import nonfinite

__all__ = ["NonFiniteError", "check_finite", "check_transitions", "check_update"]


class NonFiniteError(FloatingPointError):
    """A NaN or infinity in a transition, a loss, a gradient or a parameter: the run stops."""


def check_finite(
    named: Iterable[tuple[Any, torch.Tensor | None]], *, what: str, where: str
) -> None:
    """Raises :class:`NonFiniteError` naming the first non-finite tensors of ``named``.

    One device sync when all are finite (:func:`acsf_torchrl._finite.nonfinite`: one ``sum``
    per tensor; ``None`` and integer tensors are skipped).
    """
    if bad := _nonfinite_floats(named):
        _refuse(what, bad, where)


def _nonfinite_floats(named: Iterable[tuple[Any, torch.Tensor | None]]) -> list[Any]:
    return nonfinite([(n, t) for n, t in named if t is not None and t.is_floating_point()])


def _refuse(what: str, bad: list[Any], where: str) -> None:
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
    """Refuses an update whose ``loss_*`` or gradients are not finite, before ``optimizer.step()``.

    Losses and gradients in one test (one device sync per update); non-finite losses are
    named first, as the cause of the gradients that follow them.
    """
    where = f"at update {step}: stopped before optimizer.step(), the last checkpoint is untouched"
    named = [(("losses", k), v) for k, v in losses.items() if k.startswith("loss_")]
    named += [(("gradients of", n), p.grad) for n, p in module.named_parameters()]
    if bad := _nonfinite_floats(named):
        what = bad[0][0]
        _refuse(what, [name for kind, name in bad if kind == what], where)
