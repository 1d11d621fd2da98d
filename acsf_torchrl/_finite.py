"""One home for the finiteness test the loss's input checks and the training guards share."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from torch import Tensor


def nonfinite(named: Sequence[tuple[Any, Tensor]]) -> list[Any]:
    """The names of the tensors of ``named`` that hold a NaN or an infinity, in order.

    One device sync when all are finite: a sum of finite numbers that is finite proves them
    all finite (a NaN or infinity makes the sum NaN or infinite), so the test costs one
    ``sum`` per tensor. Only when a sum is not finite (a non-finite entry, or finite ones
    whose sum overflows) does the exact ``isfinite`` test run, to name the tensors.

    Examples:
        >>> import torch
        >>> nonfinite([("a", torch.ones(3)), ("b", torch.tensor([1.0, float("nan")]))])
        ['b']
        >>> nonfinite([("huge", torch.full((4,), 3e38))])  # the sum overflows, no entry does
        []
    """
    if not named:
        return []
    if bool(torch.stack([t.sum() for _, t in named]).isfinite().all()):
        return []
    finite = torch.stack([t.isfinite().all() for _, t in named])
    if bool(finite.all()):
        return []
    return [name for (name, _), ok in zip(named, finite.tolist(), strict=True) if not ok]
