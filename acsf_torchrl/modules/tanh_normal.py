r"""TorchRL's ``TanhNormal`` on the ``(-1, 1)`` box, built only when something more than a
reparameterised draw and its log-prob is asked of it.

A SAC update draws ``a = tanh(loc + eps scale)`` and scores it twice (the actor's loss and the
bootstrapped target: TorchRL's ``SACLoss`` through ``compute_rsample_log_prob``). On a CPU at
batch 256, building the ``TanhNormal`` (its ``Normal``, ``Independent`` and transforms, with
their argument checks) costs about as much as that arithmetic (``docs/results/profile.md``).
:class:`LazyTanhNormal` computes ``rsample_and_log_prob`` from ``(loc, scale)`` directly, the
same operations in the same order as ``TanhNormal``'s (:func:`tanh_normal_rsample_log_prob`),
and builds the ``TanhNormal`` it is on first use of anything else.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor
from torch.nn import functional as F
from torchrl.modules import TanhNormal
from torchrl.modules.distributions.utils import safetanh_noeps

__all__ = ["LazyTanhNormal", "tanh_normal_rsample_log_prob"]

_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))


def tanh_normal_rsample_log_prob(loc: Tensor, scale: Tensor) -> tuple[Tensor, Tensor]:
    """``TanhNormal(loc, scale).rsample_and_log_prob()`` on the ``(-1, 1)`` box (last dim the
    event): the same numbers, pathwise gradients and RNG draw.

    Normal's ``normal_`` draw, TorchRL's safe tanh (clamped to ``1 - resolution``), Normal's
    log-prob summed over the action (``Independent``) minus torch's ``tanh`` log-det, each as
    those classes compute it.

    Examples:
        >>> import torch
        >>> from torchrl.modules import TanhNormal
        >>> loc, scale = torch.randn(4, 2), torch.rand(4, 2) + 0.1
        >>> _ = torch.manual_seed(0)
        >>> action, log_prob = tanh_normal_rsample_log_prob(loc, scale)
        >>> _ = torch.manual_seed(0)
        >>> ref_action, ref_log_prob = TanhNormal(loc, scale).rsample_and_log_prob()
        >>> torch.equal(action, ref_action), torch.equal(log_prob, ref_log_prob)
        (True, True)
    """
    eps = torch.empty(loc.shape, dtype=loc.dtype, device=loc.device).normal_()
    preimage = loc + eps * scale
    action = safetanh_noeps(preimage)
    var = scale**2
    log_prob = (-((preimage - loc) ** 2) / (2 * var) - scale.log() - _LOG_SQRT_2PI).sum(-1)
    log_det = 2.0 * (math.log(2.0) - preimage - F.softplus(-2.0 * preimage))
    return action, log_prob - log_det.sum(-1)


class LazyTanhNormal(TanhNormal):
    """A ``TanhNormal(loc, scale)`` on the ``(-1, 1)`` box whose ``rsample_and_log_prob()``
    skips building it (:func:`tanh_normal_rsample_log_prob`).

    Anything else (``mode``, ``sample``, ``log_prob``, ``batch_shape``, a ``sample_shape``...)
    builds TorchRL's ``TanhNormal`` from the same arguments first and is then exactly it;
    ``isinstance(dist, TanhNormal)`` holds throughout. Under ``torch.compile`` it is built at
    once. :func:`~acsf_torchrl.modules.make_actor` uses it for actions on ``(-1, 1)``: TorchRL's
    ``SACLoss`` gets the same numbers from it, and a faster update.

    Args:
        loc: the Normal's mean before the tanh, ``[*B, A]``.
        scale: its standard deviation, ``[*B, A]``.
        low: the action box's lower bound: ``-1`` (other boxes: ``TanhNormal``).
        high: its upper bound: ``1``.

    Raises:
        ValueError: for bounds other than ``(-1, 1)``.

    Examples:
        >>> import torch
        >>> from torchrl.modules import TanhNormal
        >>> loc, scale = torch.randn(4, 2), torch.rand(4, 2) + 0.1
        >>> dist = LazyTanhNormal(loc, scale)
        >>> _ = torch.manual_seed(0)
        >>> action, log_prob = dist.rsample_and_log_prob()  # nothing built
        >>> _ = torch.manual_seed(0)
        >>> torch.equal(action, TanhNormal(loc, scale).rsample_and_log_prob()[0])
        True
        >>> mode = TanhNormal(loc, scale).deterministic_sample
        >>> dist.batch_shape, torch.equal(dist.deterministic_sample, mode)  # built now
        (torch.Size([4]), True)
    """

    def __init__(
        self,
        loc: Tensor,
        scale: Tensor,
        low: Tensor | float = -1.0,
        high: Tensor | float = 1.0,
    ) -> None:
        if torch.compiler.is_compiling():
            super().__init__(loc, scale, low=low, high=high)
            return
        unit_box = (torch.as_tensor(low) == -1).all() and (torch.as_tensor(high) == 1).all()
        if not bool(unit_box):
            raise ValueError(
                f"LazyTanhNormal is TanhNormal on the (-1, 1) box, got low={low}, high={high}: "
                "use torchrl.modules.TanhNormal for other bounds."
            )
        self.__dict__["_lazy_args"] = (loc, scale, low, high)

    def _build(self) -> None:
        loc, scale, low, high = self.__dict__.pop("_lazy_args")
        super().__init__(loc, scale, low=low, high=high)

    def __getattr__(self, name: str):
        # only reached for an attribute not set yet: everything TanhNormal's __init__ sets
        if name == "_lazy_args" or "_lazy_args" not in self.__dict__:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        self._build()
        return getattr(self, name)

    def rsample_and_log_prob(
        self, sample_shape: torch.Size | tuple[int, ...] = ()
    ) -> tuple[Tensor, Tensor]:
        lazy = self.__dict__.get("_lazy_args")
        if lazy is None or len(sample_shape):
            return super().rsample_and_log_prob(sample_shape)
        return tanh_normal_rsample_log_prob(lazy[0], lazy[1])
