r"""psi from the successor features of staying put: ``psi(s, a) = phi(s) / (1 - gamma) + delta(s, a)``.

A successor feature is ``~ phi / (1 - gamma)`` where the agent stays (the reacher's finger on its
goal: ``psi_mu ~ 100 g`` at ``gamma = 0.99``). Bootstrapped from ``psi = 0`` with a
Polyak-averaged target, such a component closes only a fraction ``tau (1 - gamma)`` of its gap
per update (e^-2.5 of it is left after 49k updates at ``tau = 0.005``), and ``Q = psi . w`` is a
small difference of such components: the lag shows as a bias of Q per goal
(`docs/results/critic_accuracy.md`). With

    psi(s, a) = b(s) + delta(s, a),        b(s) = phi'(s) / (1 - gamma)

the network learns only ``delta``, what moving changes. ``b`` is exactly the successor feature
of a state the agent never leaves, so ``delta`` starts right there; elsewhere the TD fixed point
is the same as without ``b`` (``b`` is a potential in feature space, Ng et al. 1999: ``delta``'s
reward is ``phi + gamma b(s') - b(s)``), whatever ``gamma`` ``b`` was built with. ``b`` depends
on the state only, so it changes neither the actor's gradient, nor which twin is the lower in
Q, nor which policy GPI picks for a task.

``phi'`` is ``phi`` of the current observation, standardised as the loss sees it (a
:class:`~acsf_torchrl.modules.FeatureStandardizer`'s kept features), and ``0`` for outputs
beyond the features (psi_H). It needs features of the next observation alone (eq. 8's), read
here from the observation psi gets.

Examples:
    >>> import torch
    >>> from acsf_torchrl.modules import ReacherL2Features, SuccessorFeatureNet
    >>> baseline = SuccessorBaseline(state_features(ReacherL2Features()), 4, gamma=0.9, extra=1)
    >>> obs = torch.cat([torch.zeros(6), torch.tensor([0.1, 0.2])])
    >>> baseline(obs)  # (1, mu, ||mu||^2) / (1 - gamma), then psi_H's 0
    tensor([10.0000,  1.0000,  2.0000,  0.5000,  0.0000])
    >>> psi = SuccessorFeatureNet(8, 2, 2, 4, num_cells=(8,), entropy_component=True,
    ...                           baseline=baseline)
    >>> torch.nn.init.zeros_(psi.module.mlp[-1].weight), torch.nn.init.zeros_(psi.module.mlp[-1].bias)
    ... # doctest: +ELLIPSIS
    (...)
    >>> psi.module(obs, torch.zeros(2), torch.zeros(2))  # delta = 0: psi is the baseline
    tensor([10.0000,  1.0000,  2.0000,  0.5000,  0.0000], grad_fn=<AddBackward0>)
"""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule
from torch import Tensor, nn

from acsf_torchrl import keys
from acsf_torchrl.modules.feature_scaling import FeatureStandardizer

__all__ = ["BaselinedMLP", "SuccessorBaseline", "state_features"]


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
    held = [name for name, _ in phi.module.named_parameters()]
    held += [name for name, _ in phi.module.named_buffers()]
    if held:
        raise ValueError(
            f"psi's baseline needs fixed features without parameters or buffers; this phi has {held}."
        )
    return phi.module


class SuccessorBaseline(nn.Module):
    """``b(s) = phi'(s) / (1 - gamma)``, padded with ``extra`` zeros: ``[*B, obs] -> [*B, D' + extra]``.

    Args:
        features: ``observation -> [*B, D]`` raw features of the state (:func:`state_features`).
        feature_dim: ``D``, the raw features' size.

    Keyword Args:
        gamma: the discount of the loss psi is trained with.
        scaler: the loss's feature standardiser (None: the raw features, ``D' = D``).
        extra: outputs of psi after the features (1 for psi_H), whose baseline is 0.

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
    ) -> None:
        super().__init__()
        if not 0.0 <= gamma < 1.0:
            raise ValueError(f"gamma must be in [0, 1), got {gamma}.")
        if scaler is not None and scaler.loc.numel() != feature_dim:
            raise ValueError(
                f"the scaler standardises {scaler.loc.numel()} features, the baseline has "
                f"feature_dim={feature_dim}: expected the same D."
            )
        loc = scaler.loc if scaler is not None else torch.zeros(feature_dim)
        scale = scaler.scale if scaler is not None else torch.ones(feature_dim)
        kept = scaler.kept if scaler is not None else torch.ones(feature_dim, dtype=torch.bool)
        # phi' = ((phi - loc) / scale)[kept], then / (1 - gamma), then the extra zero columns
        weight = torch.diag(1.0 / scale)[:, kept] / (1.0 - gamma)
        bias = -(loc / scale)[kept] / (1.0 - gamma)
        self.features = features
        self.register_buffer("weight", nn.functional.pad(weight, (0, extra)))
        self.register_buffer("bias", nn.functional.pad(bias, (0, extra)))
        self.feature_dim, self.out_features = feature_dim, int(kept.sum()) + extra

    def forward(self, observation: Tensor) -> Tensor:
        return self.features(observation) @ self.weight + self.bias


class BaselinedMLP(nn.Module):
    """``mlp(*inputs) + baseline(inputs[0])``: psi's MLP (``delta``) on its baseline.

    The first input is the observation (psi's ``in_keys`` start with it). The batched twin pass
    (:func:`~acsf_torchrl.modules.twins.stacked_forward`) runs ``mlp`` and adds the baseline.
    """

    def __init__(self, mlp: nn.Module, baseline: SuccessorBaseline) -> None:
        super().__init__()
        self.mlp, self.baseline = mlp, baseline

    def forward(self, *inputs: Tensor) -> Tensor:
        return self.mlp(*inputs) + self.baseline(inputs[0])
