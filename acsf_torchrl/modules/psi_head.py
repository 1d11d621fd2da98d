r"""psi's outputs read in a frame where the own task's Q is one output (``network.psi_head``).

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

:class:`GoalCentredHead` reads them in eq. 8's own frame moved to the goal instead: the features
of the finger's offset from the goal, ``phi_g = (1, mu - g, ||mu - g||^2) = C(g) phi``, a linear
map of eq. 8's ``phi = (1, mu, ||mu||^2)``, so their successor features are ``C(g) psi``.
The MLP outputs ``o = C(g) psi`` and the head returns ``psi = C(g)^-1 o``:

    psi_1 = o_1,   psi_mu = o_mu + g o_1,   psi_{||mu||^2} = o_q + 2 g . o_mu + ||g||^2 o_1.

Then ``Q = psi . w(g) = -o_q`` (plus psi_H): the own task's Q is one output, as with
:class:`QAlignedHead`, and the others have a meaning of their own that varies smoothly with
the goal: ``o_mu = sum_t gamma^t (mu_t - g)``, the discounted offset from the goal, which
other tasks' ``w`` read. Only eq. 8's features and weights have this frame.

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
    >>> centred = GoalCentredHead(ReacherL2TaskWeights().module, extra=1)
    >>> psi = centred(o, goal)
    >>> torch.allclose((psi * centred.weights(goal)).sum(-1), -o[:, 3] + o[:, 4])  # -o_q + psi_H
    True
    >>> torch.allclose(centred.centre(psi, goal), o)
    True
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

__all__ = ["PSI_HEADS", "GoalCentredHead", "QAlignedHead"]

#: ``network.psi_head``: psi's MLP outputs its components (``"plain"``), reads them in the
#: task's Q frame (``"q_aligned"``, :class:`QAlignedHead`) or in eq. 8's frame moved to the goal
#: (``"goal_centred"``, :class:`GoalCentredHead`)
PSI_HEADS = ("plain", "q_aligned", "goal_centred")


def held_state(module: nn.Module) -> list[str]:
    """The names of ``module``'s parameters and buffers: empty for a fixed closed form, which
    every twin and target copy of psi then computes alike."""
    return [n for n, _ in module.named_parameters()] + [n for n, _ in module.named_buffers()]


class _ClosedFormHead(nn.Module):
    """A head on closed-form task weights ``g -> [*B, D]`` and ``extra`` components weighted 1."""

    def __init__(self, task_weights: nn.Module, *, extra: int = 0) -> None:
        super().__init__()
        if held := held_state(task_weights):
            raise ValueError(
                f"{type(self).__name__} needs task weights in closed form, without parameters "
                f"or buffers; these have {held} (learned w): use psi_head='plain' with them."
            )
        if extra < 0:
            raise ValueError(f"extra must be >= 0, got {extra}.")
        self.task_weights, self.extra = task_weights, extra

    def weights(self, goal: Tensor) -> Tensor:
        """``[*B, D + extra]``: the weights ``Q = psi . w`` applies for ``goal``."""
        w = self.task_weights(goal)
        return torch.cat([w, w.new_ones((*w.shape[:-1], self.extra))], -1) if self.extra else w


class QAlignedHead(_ClosedFormHead):
    """``(o, g) -> H(w) o`` with ``w = (w(g), 1 * extra)``: see the module docstring.

    Args:
        task_weights: ``g -> [*B, D]`` task weights, without parameters or buffers (a closed
            form, eq. 8's ``ReacherL2TaskWeights().module``): every twin and target copy of psi
            must read the same ``w``, and no loss may train it through psi.

    Keyword Args:
        extra: components of psi after the features that Q weighs by 1 (1 for psi_H).
    """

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


class GoalCentredHead(_ClosedFormHead):
    """``(o, g) -> C(g)^-1 o``: eq. 8's successor features from those of the goal's frame (the
    module docstring). ``task_weights`` must be eq. 8's ``w(g) = (-||g||^2, 2 g, -1)``, which
    is checked on a few goals.

    Args:
        task_weights: ``g -> [*B, 2 + goal_dim]``, eq. 8's ``ReacherL2TaskWeights().module``.

    Keyword Args:
        extra: components of psi after the features, weighted 1 and left as they are.
    """

    def __init__(self, task_weights: nn.Module, *, extra: int = 0) -> None:
        super().__init__(task_weights, extra=extra)
        g = torch.tensor([[0.0, 0.0], [0.1, -0.2], [-0.3, 0.05]])
        eq8 = torch.cat([-(g * g).sum(-1, keepdim=True), 2 * g, -torch.ones(3, 1)], -1)
        got = task_weights(g)
        if got.shape != eq8.shape or not torch.allclose(got, eq8, atol=1e-6):
            raise ValueError(
                "GoalCentredHead needs eq. 8's task weights w(g) = (-||g||^2, 2 g, -1) on a 2-d "
                f"goal; these give {got.tolist()} for the goals {g.tolist()}."
            )

    def forward(self, out: Tensor, goal: Tensor) -> Tensor:
        """``C(goal)^-1 out``; ``out`` may carry leading dimensions before ``goal``'s."""
        k = goal.shape[-1]
        one, mu, q = out[..., :1], out[..., 1 : 1 + k], out[..., 1 + k : 2 + k]
        q = q + 2 * (goal * mu).sum(-1, keepdim=True) + (goal * goal).sum(-1, keepdim=True) * one
        return torch.cat([one, mu + goal * one, q, out[..., 2 + k :]], -1)

    def centre(self, psi: Tensor, goal: Tensor) -> Tensor:
        """``C(goal) psi``: the inverse of :meth:`forward`, eq. 8's psi in the goal's frame."""
        k = goal.shape[-1]
        one, mu, q = psi[..., :1], psi[..., 1 : 1 + k], psi[..., 1 + k : 2 + k]
        q = q - 2 * (goal * mu).sum(-1, keepdim=True) + (goal * goal).sum(-1, keepdim=True) * one
        return torch.cat([one, mu - goal * one, q, psi[..., 2 + k :]], -1)
