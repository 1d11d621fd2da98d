r"""psi's outputs in a frame whose first axis is the task's Q direction (``network.psi_head``).

``Q = psi . w`` is a small difference of large components: with eq. 8's features ``psi_mu``
and ``psi_{||mu||^2}`` each carry ``2 g . sum_t gamma^t (mu_t - g)``, which cancels in Q. An
MLP that outputs psi's components directly has its own errors in each of them, and the errors
do not cancel where the actor takes its actions: Q's action gradient is noisier than a
one-output critic's, and the actor climbs that noise (the value estimates of
`docs/results/learning.md`'s critic diagnostics). :class:`QAlignedHead` reads the MLP's
outputs ``o`` in a rotated frame instead,

    psi = H(w) o,        H(w) = I - 2 v v^T / (v . v),  v = e_1 - w / ||w||,

the Householder reflection that maps ``e_1`` to ``w / ||w||`` (orthogonal and its own
inverse). Then ``psi . w = ||w|| o_1``: the task's Q is one output of the MLP, as SAC's Q is,
and the other outputs hold the rest of psi (what other tasks' ``w`` read of it). ``H`` is
invertible, so the functions psi can be are the same; only which output learns what changes.
``w`` is the weight vector Q applies: the task weights ``w(g)``, then a 1 for each component
weighted 1 (``extra``: psi_H with ``entropy_in="separate"``).

Examples:
    >>> import torch
    >>> from acsf_torchrl.modules import ReacherL2TaskWeights
    >>> head = QAlignedHead(ReacherL2TaskWeights().module, extra=1)
    >>> goal, o = torch.tensor([[0.1, 0.2]]), torch.tensor([[0.5, 1.0, -2.0, 3.0, 0.25]])
    >>> psi = head(o, goal)
    >>> w = head.weights(goal)  # (w(g), 1)
    >>> torch.allclose((psi * w).sum(-1), w.norm(dim=-1) * o[:, 0])  # Q reads o_1 alone
    True
    >>> torch.allclose(head(psi, goal), o)  # H is its own inverse
    True
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

__all__ = ["PSI_HEADS", "QAlignedHead"]

#: ``network.psi_head``: psi's MLP outputs its components (``"plain"``) or reads them in the
#: task's Q frame (``"q_aligned"``, :class:`QAlignedHead`)
PSI_HEADS = ("plain", "q_aligned")


def held_state(module: nn.Module) -> list[str]:
    """The names of ``module``'s parameters and buffers: empty for a fixed closed form, which
    every twin and target copy of psi then computes alike."""
    return [n for n, _ in module.named_parameters()] + [n for n, _ in module.named_buffers()]


class QAlignedHead(nn.Module):
    """``(o, g) -> H(w) o`` with ``w = (w(g), 1 * extra)``: see the module docstring.

    Args:
        task_weights: ``g -> [*B, D]`` task weights, without parameters or buffers (a closed
            form, eq. 8's ``ReacherL2TaskWeights().module``): every twin and target copy of psi
            must read the same ``w``, and no loss may train it through psi.

    Keyword Args:
        extra: components of psi after the features that Q weighs by 1 (1 for psi_H).
    """

    def __init__(self, task_weights: nn.Module, *, extra: int = 0) -> None:
        super().__init__()
        if held := held_state(task_weights):
            raise ValueError(
                f"QAlignedHead needs task weights in closed form, without parameters or "
                f"buffers; these have {held} (learned w): use psi_head='plain' with them."
            )
        if extra < 0:
            raise ValueError(f"extra must be >= 0, got {extra}.")
        self.task_weights, self.extra = task_weights, extra

    def weights(self, goal: Tensor) -> Tensor:
        """``[*B, D + extra]``: the weights ``Q = psi . w`` applies for ``goal``."""
        w = self.task_weights(goal)
        return torch.cat([w, w.new_ones((*w.shape[:-1], self.extra))], -1) if self.extra else w

    def forward(self, out: Tensor, goal: Tensor) -> Tensor:
        """``H(w(goal)) out``; ``out`` may carry leading dimensions before ``goal``'s
        (``[n, *B, D']`` for ``n`` twins against ``[*B, goal_dim]``)."""
        w = self.weights(goal)
        v = -w / w.norm(dim=-1, keepdim=True)
        v[..., 0] += 1.0  # v = e_1 - w / ||w||
        vv = (v * v).sum(-1, keepdim=True)
        # w along e_1 already: v = 0, H = I (the 0 / 0 avoided, its limit kept)
        scale = torch.where(vv > 1e-12, 2.0 / vv.clamp_min(1e-12), torch.zeros_like(vv))
        return out - (scale * (out * v).sum(-1, keepdim=True)) * v
