"""TorchRL's ``SoftUpdate`` with less Python per step: the loop's critic-target update."""

from __future__ import annotations

import torch
from torchrl.objectives import SoftUpdate

__all__ = ["FastSoftUpdate"]


class FastSoftUpdate(SoftUpdate):
    """``SoftUpdate`` (same arguments, state and targets), its ``step`` one ``lerp_`` per pair.

    TorchRL's ``step`` reads every parameter's ``.data`` and checks it per pair (what that
    costs per update: ``docs/results/profile.md``, the changes one by one); this one pairs the
    same targets with the same sources (fetched afresh each step, so a loss moved with
    ``.to()`` is followed) and moves them with the same ``lerp_`` under ``no_grad``: the same
    numbers.

    Examples:
        >>> from tensordict.nn import TensorDictModule
        >>> from torchrl.modules import MLP
        >>> from torchrl.objectives import SACLoss
        >>> from acsf_torchrl.modules import make_actor
        >>> q = TensorDictModule(MLP(in_features=4, out_features=1, num_cells=[8]),
        ...                      ["observation", "action"], ["state_action_value"])
        >>> loss = SACLoss(make_actor(3, 0, action_dim=1, num_cells=(8,)), q)
        >>> fast, plain = FastSoftUpdate(loss, tau=0.1), SoftUpdate(loss, tau=0.1)
        >>> with torch.no_grad():
        ...     _ = loss.qvalue_network_params.apply_(lambda p: p.add_(1.0))
        >>> start = loss.target_qvalue_network_params.clone()
        >>> fast.step(); a = loss.target_qvalue_network_params.clone()
        >>> _ = loss.target_qvalue_network_params.update_(start)
        >>> plain.step(); b = loss.target_qvalue_network_params.clone()
        >>> bool((a == b).all()), bool((a != start).any())
        (True, True)
    """

    def step(self) -> None:
        if not self.initialized:
            raise RuntimeError(
                f"{type(self).__name__} must be initialized (init_()) before step()."
            )
        for name in self._target_names:  # as SoftUpdate.step: a loss may refresh them on access
            getattr(self.loss_module, name)
        weight = 1 - self.eps
        targets = self._targets
        with torch.no_grad():
            for key, source in self._sources.items(True, True):
                key = key if isinstance(key, tuple) else (key,)
                target = targets.get(("target_" + key[0], *key[1:]))
                if target.requires_grad:
                    raise RuntimeError("the target parameter is part of a graph.")
                target.lerp_(source, weight)
