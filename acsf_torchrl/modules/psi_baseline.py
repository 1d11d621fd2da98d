r"""psi on a baseline: ``psi(s, a, g) = b + delta(s, a, g)``, ``b = phi' / (1 - gamma)`` of a fixed state.

A successor feature is ``~ phi / (1 - gamma)`` where the agent stays (the reacher's finger on its
goal: ``psi_mu ~ 100 g`` at ``gamma = 0.99``). Bootstrapped from ``psi = 0`` with a
Polyak-averaged target, such a component closes only a fraction ``tau (1 - gamma)`` of its gap
per update (e^-2.5 of it is left after 49k updates at ``tau = 0.005``), and ``Q = psi . w`` is a
small difference of such components: the lag shows as a bias of Q per goal
(`docs/results/critic_accuracy.md`). With

    psi(s, a, g) = b + delta(s, a, g),        b = phi'(x) / (1 - gamma)

the network learns only ``delta``. ``b`` is exactly the successor feature of staying at ``x``
forever, so ``delta`` starts right where the agent stays there; elsewhere the TD fixed point is
the same as without ``b`` (``b`` is a potential in feature space, Ng et al. 1999), whatever
``gamma`` ``b`` was built with. ``x`` is one of:

- ``reads="goal"``: the state the goal asks for (eq. 8: the finger at ``g``), ``b(g)``: the same
  for every state and action of a goal, so it changes neither the actor's gradient nor which
  twin is the lower in Q, only where psi's slowest part starts: ``delta``'s reward is
  ``phi(s') - phi(x_g)``, 0 on the goal. GPI, comparing the psi of policies for other goals,
  reads each one's ``b(g_i)`` as what it is: the successor features of ending at ``g_i``.
- ``reads="observation"``: the current state, ``b(s)``: action-free and the same for every
  policy (GPI's choice unchanged), but ``delta``'s reward becomes ``(phi(s') - phi(s)) / (1 -
  gamma)``, a one-step change 1 / (1 - gamma) times too loud until bootstrapping cancels it
  with the steps after: a myopic critic early on (`docs/results/learning.md`).

``phi'`` is ``phi`` of ``x``, standardised as the loss sees it (a
:class:`~acsf_torchrl.modules.FeatureStandardizer`'s kept features), and ``0`` for outputs
beyond the features (psi_H). It needs features of the next observation alone (eq. 8's); for
``reads="goal"``, features that read only the entries the goal is for, so that phi's
computation applied to the goal gives the features of the state at the goal (eq. 8's read the
finger's xy, the last two entries: the goal is a finger xy).

Examples:
    >>> import torch
    >>> from acsf_torchrl.modules import ReacherL2Features, SuccessorFeatureNet
    >>> phi = state_features(ReacherL2Features())
    >>> baseline = SuccessorBaseline(phi, 4, gamma=0.9, extra=1, reads="goal")
    >>> goal = torch.tensor([0.1, 0.2])
    >>> baseline(goal)  # (1, g, ||g||^2) / (1 - gamma), then psi_H's 0
    tensor([10.0000,  1.0000,  2.0000,  0.5000,  0.0000])
    >>> psi = SuccessorFeatureNet(8, 2, 2, 4, num_cells=(8,), entropy_component=True,
    ...                           baseline=baseline)
    >>> torch.nn.init.zeros_(psi.module.mlp[-1].weight), torch.nn.init.zeros_(psi.module.mlp[-1].bias)
    ... # doctest: +ELLIPSIS
    (...)
    >>> psi.module(torch.randn(8), torch.zeros(2), goal)  # delta = 0: psi is the baseline
    tensor([10.0000,  1.0000,  2.0000,  0.5000,  0.0000], grad_fn=<AddBackward0>)
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict.nn import TensorDictModule
from torch import Tensor, nn

from acsf_torchrl import keys
from acsf_torchrl.modules.feature_scaling import FeatureStandardizer
from acsf_torchrl.modules.psi_head import GoalCentredHead, QAlignedHead, held_state

__all__ = ["BASELINE_INPUTS", "BaselinedMLP", "SuccessorBaseline", "state_features"]

#: what a baseline's state is read from: psi's first input, or its last (the goal)
BASELINE_INPUTS = ("observation", "goal")


def state_features(phi: TensorDictModule) -> nn.Module:
    """``phi``'s computation as a function of one observation: ``phi`` must read the next
    observation alone (``phi(s')``, as eq. 8's features) and hold no parameters or buffers, so
    that the baseline is fixed and the same in every twin and target."""
    if list(phi.in_keys) != [keys.NEXT_OBSERVATION]:
        raise ValueError(
            f"psi's baseline needs features of the next observation alone, read from "
            f"{keys.NEXT_OBSERVATION}; this phi reads {list(phi.in_keys)} (learned features read "
            "s, a and s'): use psi without a baseline for it."
        )
    if held := held_state(phi.module):
        raise ValueError(
            f"psi's baseline needs fixed features without parameters or buffers; this phi has {held}."
        )
    return phi.module


class SuccessorBaseline(nn.Module):
    """``b = phi'(x) / (1 - gamma)``, padded with ``extra`` zeros: ``[*B, in] -> [*B, D' + extra]``.

    Args:
        features: ``x -> [*B, D]`` raw features of the state (:func:`state_features`).
        feature_dim: ``D``, the raw features' size.

    Keyword Args:
        gamma: the discount of the loss psi is trained with.
        scaler: the loss's feature standardiser (None: the raw features, ``D' = D``).
        extra: outputs of psi after the features (1 for psi_H), whose baseline is 0.
        reads: which of psi's inputs ``x`` is: ``"goal"`` or ``"observation"`` (module docstring).

    ``b(s) = phi(s) @ weight + bias``, with the standardisation and ``1 / (1 - gamma)`` folded
    into the two float buffers (so the twins' and targets' copies, like psi's other buffers,
    follow the module to its device and dtype).
    """

    weight: Tensor
    bias: Tensor

    def __init__(
        self,
        features: nn.Module,
        feature_dim: int,
        *,
        gamma: float,
        scaler: FeatureStandardizer | None = None,
        extra: int = 0,
        reads: str = "goal",
    ) -> None:
        super().__init__()
        if reads not in BASELINE_INPUTS:
            raise ValueError(f"reads must be one of {BASELINE_INPUTS}, got {reads!r}.")
        if not 0.0 <= gamma < 1.0:
            raise ValueError(f"gamma must be in [0, 1), got {gamma}.")
        if scaler is not None and scaler.loc.numel() != feature_dim:
            raise ValueError(
                f"the scaler standardises {scaler.loc.numel()} features, the baseline has "
                f"feature_dim={feature_dim}: expected the same D."
            )
        # the scaler's map phi -> phi' is affine: its matrix and offset, read off the scaler's own
        # standardize_features, then / (1 - gamma), then the extra zero columns
        standardize = scaler.standardize_features if scaler is not None else (lambda x: x)
        bias = standardize(torch.zeros(feature_dim))
        weight = standardize(torch.eye(feature_dim)) - bias
        self.features = features
        self.register_buffer("weight", nn.functional.pad(weight / (1.0 - gamma), (0, extra)))
        self.register_buffer("bias", nn.functional.pad(bias / (1.0 - gamma), (0, extra)))
        self.feature_dim, self.out_features = feature_dim, bias.numel() + extra
        self.reads = reads

    def forward(self, x: Tensor) -> Tensor:
        return self.features(x) @ self.weight + self.bias

    def pick(self, inputs: Sequence[Tensor]) -> Tensor:
        """``x`` among psi's inputs ``(observation, action, goal)``."""
        return inputs[0] if self.reads == "observation" else inputs[-1]


class BaselinedMLP(nn.Module):
    """``head(mlp(*inputs), g) + baseline(x)``: psi's MLP (``delta``) on its baseline.

    ``x`` is the first input (the observation) or the last (the goal), as
    :meth:`SuccessorBaseline.pick` says; ``baseline=None`` adds nothing. ``head`` (a
    :class:`~acsf_torchrl.modules.psi_head.QAlignedHead` or
    :class:`~acsf_torchrl.modules.psi_head.GoalCentredHead`, or None for the MLP's outputs as
    they are) reads the MLP's outputs in a frame of the goal ``g`` (``g`` the last input). The
    batched twin pass (:func:`~acsf_torchrl.modules.twins.stacked_forward`) runs ``mlp``, then
    the head, then adds the baseline.
    """

    def __init__(
        self,
        mlp: nn.Module,
        baseline: SuccessorBaseline | None = None,
        head: QAlignedHead | GoalCentredHead | None = None,
    ) -> None:
        super().__init__()
        self.mlp, self.baseline, self.head = mlp, baseline, head

    def forward(self, *inputs: Tensor) -> Tensor:
        out = self.mlp(*inputs)
        if self.head is not None:
            out = self.head(out, inputs[-1])
        if self.baseline is None:
            return out
        return out + self.baseline(self.baseline.pick(inputs))
