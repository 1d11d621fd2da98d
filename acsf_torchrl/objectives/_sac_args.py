"""SACLoss in SFSACLoss: the constructor arguments taken over, why the others are refused, and
SACLoss's names and protocols (:class:`SACLossProtocol`).

The full table, argument by argument, is ``docs/sacloss_migration.md``.
"""

from __future__ import annotations

import math
from typing import ClassVar

from tensordict import TensorDictBase, TensorDictParams
from tensordict.nn import TensorDictModule
from torch import Tensor
from torchrl.data import Composite, TensorSpec
from torchrl.objectives.utils import (
    _GAMMA_LMBDA_DEPREC_ERROR,  # private in TorchRL: pinned by tests/test_private_names.py
    ValueEstimators,
    dispatch_value_estimator,
)

CRITIC_LOSS_KEYS = ("loss_psi", "loss_qvalue")
SCALAR_OUTPUT_MODES = (None, "exclude", "non_tensor")


def resolve_psi_network(
    psi_network: TensorDictModule | list[TensorDictModule] | None,
    qvalue_network: TensorDictModule | list[TensorDictModule] | None,
) -> TensorDictModule | list[TensorDictModule]:
    """The psi network, given as ``psi_network`` or under SACLoss's name ``qvalue_network``."""
    if psi_network is not None and qvalue_network is not None:
        raise TypeError(
            "SFSACLoss: got both psi_network and qvalue_network; they name the same critic "
            "(qvalue_network is SACLoss's name for it): pass one."
        )
    network = psi_network if psi_network is not None else qvalue_network
    if network is None:
        raise TypeError("SFSACLoss needs the psi critic: psi_network= (or qvalue_network=).")
    return network


def refuse_sac_only_arguments(
    *, value_network: object, delay_actor: bool, gamma: float | None, priority_key: str | None
) -> None:
    """Raise, naming the argument, for SACLoss options that have no meaning in SF-SAC."""
    if value_network is not None:
        raise ValueError(
            "SFSACLoss: value_network is SAC v1's state-value network V(s); SF-SAC is SAC v2 "
            "(the soft value comes from psi and the actor, no V network): pass value_network=None."
        )
    if delay_actor:
        raise ValueError(
            "SFSACLoss: delay_actor=True has no effect to offer: SACLoss reads a target actor only "
            "in SAC v1's value loss; without a value network it samples the next action from the "
            "online actor, as SFSACLoss does. Pass delay_actor=False."
        )
    if gamma is not None:
        raise TypeError(_GAMMA_LMBDA_DEPREC_ERROR)  # SACLoss's own error, word for word
    if priority_key is not None:
        raise RuntimeError(
            "Setting 'priority_key' via the constructor is deprecated, use "
            ".set_keys(priority='some_key') instead."
        )


def log_alpha_bounds(
    min_alpha: float | None, max_alpha: float | None
) -> tuple[float | None, float | None]:
    """``(log min_alpha, log max_alpha)``; ``None`` for a missing bound (``min_alpha=0`` is none)."""
    if min_alpha is not None and not min_alpha >= 0:
        raise ValueError(f"SFSACLoss: min_alpha must be >= 0 or None, got {min_alpha}.")
    if max_alpha is not None and not max_alpha > 0:
        raise ValueError(f"SFSACLoss: max_alpha must be > 0 or None, got {max_alpha}.")
    if min_alpha is not None and max_alpha is not None and min_alpha > max_alpha:
        raise ValueError(f"SFSACLoss: min_alpha={min_alpha} is larger than max_alpha={max_alpha}.")
    low = math.log(min_alpha) if min_alpha else None
    high = None if max_alpha is None else math.log(max_alpha)
    return low, high


class SACLossProtocol:
    """What makes :class:`~acsf_torchrl.objectives.SFSACLoss` answer as ``SACLoss`` does: the
    critic under SACLoss's names (optimisers and updaters written for it find psi), the value
    estimator (TD(0), ``gamma``), the temperature, and LossModule's protected reduction
    helpers, used as ``SACLoss`` uses them (pinned by ``tests/test_private_names.py``)."""

    default_value_estimator = ValueEstimators.TD0
    SUPPORTED_VALUE_ESTIMATORS: ClassVar[tuple[ValueEstimators, ...]] = (ValueEstimators.TD0,)

    @property
    def qvalue_network(self) -> TensorDictModule:
        """The psi network under SACLoss's name."""
        return self.psi_network

    @property
    def qvalue_network_params(self) -> TensorDictParams:
        """The stacked twin psi parameters under SACLoss's name."""
        return self.psi_network_params

    @property
    def target_qvalue_network_params(self) -> TensorDictParams:
        """The target psi parameters under SACLoss's name."""
        return self.target_psi_network_params

    def _target_entropy(self, target_entropy: str | float, action_spec: TensorSpec | None) -> float:
        if target_entropy != "auto":
            return float(target_entropy)
        spec = action_spec if action_spec is not None else getattr(self.actor_network, "spec", None)
        if spec is None:
            raise ValueError("target_entropy='auto' needs an action_spec or an actor with a spec.")
        if isinstance(spec, Composite):
            spec = spec[self.tensor_keys.action]
        return -float(spec.shape[-1:].numel())

    def make_value_estimator(
        self, value_type: ValueEstimators | None = None, **hyperparams
    ) -> None:
        """Set the discount: ``make_value_estimator(gamma=0.99)``; only TD(0) is supported."""
        value_type, hp = self._prepare_value_estimator_kwargs(value_type, **hyperparams)
        if value_type is not None:
            supported = self.SUPPORTED_VALUE_ESTIMATORS
            dispatch_value_estimator(self, value_type, supported=supported, **hp)

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass  # the estimator only holds gamma; the target is computed in _psi_target

    @property
    def _alpha(self) -> Tensor:
        if self.min_log_alpha is not None or self.max_log_alpha is not None:
            self.log_alpha.data.clamp_(self.min_log_alpha, self.max_log_alpha)  # as SACLoss
        return self.log_alpha.detach().exp()

    # LossModule's protected helpers, as SACLoss uses them: pinned by tests/test_private_names.py
    def _reduce(self, loss: Tensor, tensordict: TensorDictBase) -> Tensor:
        weights = self._maybe_get_priority_weight(tensordict)
        return self._reduce_loss(loss, tensordict=tensordict, weights=weights)
