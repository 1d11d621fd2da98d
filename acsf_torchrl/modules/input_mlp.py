"""What the actor and the critic read: TorchRL's MLP with its inputs prepared.

Two options, both off by default (then the network is TorchRL's plain ``MLP``), the same for
the actor, psi and SAC's Q when the recipe builds them:

- the **goal offset**: ``goal - observation[..., start:stop]`` appended to the inputs, the goal
  relative to the point it is for (dm_control's ``to_target``);
- **standardised inputs**: ``(x - loc) / scale`` entry by entry on the concatenated inputs,
  with fixed statistics (:func:`calibrate_inputs`, saved with the parameters as buffers). The
  reacher's finger and goal positions vary by ~0.1 where its velocities vary by ~2: raw, the
  first layer sees the positions that the reward depends on ~20 times fainter.

The preparation is :meth:`InputMLP.prepare`, the one place it is written: the batched twin pass
(:func:`~acsf_torchrl.modules.twins.stacked_forward`) calls it too.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import MLP

__all__ = ["InputMLP", "calibrate_inputs", "check_goal_offset", "make_mlp"]


def check_goal_offset(goal_offset: Sequence[int], goal_dim: int | None = None) -> None:
    """Raises ``ValueError`` unless ``goal_offset = (start, stop)`` is a slice, of ``goal_dim``
    entries when that is given."""
    if len(goal_offset) != 2 or not 0 <= goal_offset[0] < goal_offset[1]:
        raise ValueError(
            f"goal_offset must be (start, stop) with 0 <= start < stop, got {tuple(goal_offset)}."
        )
    if goal_dim is not None and goal_offset[1] - goal_offset[0] != goal_dim:
        raise ValueError(
            f"goal_offset {tuple(goal_offset)} slices {goal_offset[1] - goal_offset[0]} "
            f"observation entries: expected as many as the goal has, goal_dim={goal_dim}."
        )


class InputMLP(MLP):
    """TorchRL's ``MLP`` that appends the goal offset to its inputs and / or standardises them.

    Every other argument is TorchRL ``MLP``'s.

    Keyword Args:
        goal_offset: ``(start, stop)``: the inputs end with ``goal - observation[..., start:stop]``,
            the first input being the observation and the last the goal. It is computed at
            every call, so a relabelled goal gets its own offset. ``in_features`` counts it.
        standardize: ``(x - input_loc) / input_scale`` on the concatenated inputs (offset
            included); the buffers start at ``0`` and ``1`` (no change) until
            :meth:`set_input_stats` or :func:`calibrate_inputs` sets them, and a state dict
            restores them.

    Examples:
        >>> import torch
        >>> mlp = InputMLP(goal_offset=(1, 3), in_features=7, out_features=1, num_cells=[4])
        >>> obs, goal = torch.randn(2, 3), torch.randn(2, 2)
        >>> plain = MLP(in_features=7, out_features=1, num_cells=[4])
        >>> _ = plain.load_state_dict(mlp.state_dict())
        >>> torch.equal(mlp(obs, goal), plain(obs, goal, goal - obs[:, 1:3]))
        True
        >>> scaled = InputMLP(standardize=True, in_features=5, out_features=1, num_cells=[4])
        >>> scaled.set_input_stats(torch.tensor([[0.0] * 5, [2.0] * 5]))
        >>> scaled.input_loc, scaled.input_scale
        (tensor([1., 1., 1., 1., 1.]), tensor([1.4142, 1.4142, 1.4142, 1.4142, 1.4142]))
    """

    def __init__(
        self,
        *args,
        goal_offset: Sequence[int] | None = None,
        standardize: bool = False,
        **kwargs,
    ) -> None:
        super().__init__(*args, **kwargs)
        self.goal_offset = None
        if goal_offset is not None:
            check_goal_offset(goal_offset)
            self.goal_offset = (int(goal_offset[0]), int(goal_offset[1]))
        self.standardize = standardize
        if standardize:
            width = self[0].in_features
            self.register_buffer("input_loc", torch.zeros(width))
            self.register_buffer("input_scale", torch.ones(width))

    def raw_inputs(self, inputs: Sequence[torch.Tensor]) -> torch.Tensor:
        """The inputs concatenated, the goal offset after them: what standardising sees."""
        inputs = list(inputs)
        if self.goal_offset is not None:
            start, stop = self.goal_offset
            goal, point = inputs[-1], inputs[0][..., start:stop]
            if goal.shape[-1] != point.shape[-1]:
                raise ValueError(
                    f"goal of size {goal.shape[-1]} against observation[..., {start}:{stop}] of "
                    f"size {point.shape[-1]}: goal_offset must slice as many entries as the goal has."
                )
            inputs.append(goal - point)
        return torch.cat(inputs, -1) if len(inputs) > 1 else inputs[0]

    def prepare(self, inputs: Sequence[torch.Tensor]) -> torch.Tensor:
        """The first layer's input: :meth:`raw_inputs`, standardised when ``standardize``."""
        x = self.raw_inputs(inputs)
        return (x - self.input_loc) / self.input_scale if self.standardize else x

    def set_input_stats(self, x: torch.Tensor, *, constant_tol: float = 1e-6) -> None:
        """Sets ``input_loc`` / ``input_scale`` to the mean and std of ``x`` (``[N, in_features]``,
        :meth:`raw_inputs`); an entry with std at most ``constant_tol`` keeps scale 1."""
        if not self.standardize:
            raise ValueError("set_input_stats needs an InputMLP built with standardize=True.")
        x = x.reshape(-1, x.shape[-1]).to(self.input_loc)
        if x.shape[0] < 2 or x.shape[-1] != self.input_loc.numel():
            raise ValueError(
                f"input statistics need [N >= 2, {self.input_loc.numel()}] inputs, got "
                f"{tuple(x.shape)}."
            )
        std = x.std(0)
        self.input_loc.copy_(x.mean(0))
        self.input_scale.copy_(torch.where(std > constant_tol, std, torch.ones_like(std)))

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        return super().forward(self.prepare(inputs))


def make_mlp(
    in_features: int,
    out_features: int,
    num_cells: Sequence[int],
    activation: type[nn.Module],
    layer_norm: bool = False,
    *,
    goal_offset: Sequence[int] | None = None,
    goal_dim: int = 0,
    standardize: bool = False,
) -> MLP:
    """TorchRL's ``MLP`` (LayerNorm between each hidden ``Linear`` and its activation when
    ``layer_norm``), an :class:`InputMLP` when ``goal_offset`` or ``standardize`` is set
    (``in_features`` then without the offset, which adds ``goal_dim``)."""
    norm = {"norm_class": nn.LayerNorm, "norm_kwargs": [{"normalized_shape": n} for n in num_cells]}
    options = {
        "out_features": out_features,
        "num_cells": list(num_cells),
        "activation_class": activation,
        **(norm if layer_norm else {}),
    }
    if goal_offset is None and not standardize:
        return MLP(in_features=in_features, **options)
    if goal_offset is not None:
        check_goal_offset(goal_offset, goal_dim)
        in_features += goal_dim
    return InputMLP(
        in_features=in_features, goal_offset=goal_offset, standardize=standardize, **options
    )


def calibrate_inputs(network: nn.Module, batch: TensorDictBase) -> int:
    """Sets every standardising :class:`InputMLP` in ``network`` to its inputs' statistics on
    ``batch``; returns how many it set.

    An ``InputMLP`` is found as the module of a :class:`~tensordict.nn.TensorDictModule` (psi,
    SAC's Q) or as the ``mlp`` of one (the actor's Gaussian head); that module's ``in_keys``
    say what it reads from ``batch``. Call it before a loss copies the network's parameters
    and buffers, so that its target networks get the same statistics.
    """
    count = 0
    for module in network.modules():
        if not isinstance(module, TensorDictModule):
            continue
        mlp = module.module if isinstance(module.module, InputMLP) else None
        mlp = mlp or getattr(module.module, "mlp", None)
        if isinstance(mlp, InputMLP) and mlp.standardize:
            with torch.no_grad():
                mlp.set_input_stats(mlp.raw_inputs([batch.get(key) for key in module.in_keys]))
            count += 1
    return count
