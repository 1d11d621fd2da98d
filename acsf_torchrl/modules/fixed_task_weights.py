"""Task weights given as numbers, not computed from a goal: ``w`` for goal-free envs."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey
from torch import Tensor, nn

from acsf_torchrl import keys

__all__ = ["FixedTaskWeights"]


class _Constant(nn.Module):
    def __init__(self, weights: Tensor) -> None:
        super().__init__()
        self.register_buffer("weights", weights.detach().clone().float())

    def forward(self, anchor: Tensor) -> Tensor:
        return self.weights.expand(*anchor.shape[:-1], -1).to(anchor.device)


class FixedTaskWeights(TensorDictModule):
    """Writes the same ``w`` for every step: a task given by its weights, not by a goal.

    It reads ``anchor_key`` only for the batch shape (the observation by default, which
    every env has), so it serves goal-free envs: as the ``task_weight_network`` of
    :class:`~acsf_torchrl.objectives.SFSACLoss`, or in a
    :class:`~acsf_torchrl.envs.FeatureRewardTransform`.

    Args:
        weights: ``[D]`` task weights: a tensor or a list of numbers (e.g. from a config).

    Keyword Args:
        anchor_key: a key of the step whose leading dims give the batch shape.
        out_key: where ``w`` is written.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> w = FixedTaskWeights([1.0, -0.5])
        >>> w.feature_dim
        2
        >>> w(TensorDict(observation=torch.zeros(3, 17), batch_size=[3]))["task_weights"]
        tensor([[ 1.0000, -0.5000],
                [ 1.0000, -0.5000],
                [ 1.0000, -0.5000]])
    """

    def __init__(
        self,
        weights: Tensor | Sequence[float],
        *,
        anchor_key: NestedKey = keys.OBSERVATION,
        out_key: NestedKey = keys.TASK_WEIGHTS,
    ) -> None:
        weights = torch.as_tensor(weights, dtype=torch.float32)
        if weights.ndim != 1 or weights.numel() == 0:
            raise ValueError(f"weights must be a non-empty [D], got shape {tuple(weights.shape)}.")
        if not torch.isfinite(weights).all():
            raise ValueError(f"weights must be finite, got {weights.tolist()}.")
        super().__init__(_Constant(weights), in_keys=[anchor_key], out_keys=[out_key])
        self.feature_dim = weights.shape[0]
