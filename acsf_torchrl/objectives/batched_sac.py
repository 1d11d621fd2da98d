"""TorchRL's ``SACLoss`` with its twin critics run in one batched pass where they allow it."""

from __future__ import annotations

from torchrl.objectives import SACLoss

from acsf_torchrl.modules.twins import stacked_forward

__all__ = ["BatchedSACLoss"]


class BatchedSACLoss(SACLoss):
    """``SACLoss``, same arguments and outputs; vectorised twins via :func:`stacked_forward`.

    With ``deactivate_vmap=False`` and a Q network that :func:`stacked_forward` supports (an
    MLP of ``Linear``, ``LayerNorm`` and elementwise activations), the critics run as one
    batched matmul per layer instead of under ``vmap``: the same numbers without vmap's
    per-call cost (``docs/results/throughput.md``); any other Q network, or
    ``deactivate_vmap=True``, runs exactly as in ``SACLoss``. The recipes' SAC baseline uses
    it, as :class:`~acsf_torchrl.objectives.SFSACLoss` does for psi, so both agents pay the
    same for their critics.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from tensordict.nn import TensorDictModule
        >>> from torchrl.modules import MLP
        >>> from torchrl.objectives import SACLoss
        >>> from acsf_torchrl.modules import make_actor
        >>> actor = make_actor(3, 0, action_dim=1, num_cells=(8,))
        >>> mlp = MLP(in_features=4, out_features=1, num_cells=[8], activation_class=torch.nn.ReLU)
        >>> q = TensorDictModule(mlp, ["observation", "action"], ["state_action_value"])
        >>> td = TensorDict({
        ...     "observation": torch.randn(6, 3), "action": torch.rand(6, 1) * 2 - 1,
        ...     ("next", "observation"): torch.randn(6, 3), ("next", "reward"): torch.randn(6, 1),
        ...     ("next", "done"): torch.zeros(6, 1, dtype=torch.bool),
        ...     ("next", "terminated"): torch.zeros(6, 1, dtype=torch.bool)}, [6])
        >>> batched, plain = BatchedSACLoss(actor, q), SACLoss(actor, q)
        >>> plain.load_state_dict(batched.state_dict())
        <All keys matched successfully>
        >>> _ = torch.manual_seed(0)
        >>> a = batched(td.clone())
        >>> _ = torch.manual_seed(0)
        >>> b = plain(td.clone())
        >>> all(torch.allclose(a[k], b[k]) for k in ("loss_qvalue", "loss_actor", "loss_alpha"))
        True
    """

    def _make_vmap(self) -> None:  # SACLoss's hook: pinned by tests/test_private_names.py
        super()._make_vmap()
        if not self.deactivate_vmap and (batched := stacked_forward(self.qvalue_network)):
            self._vmap_qnetworkN0 = batched
