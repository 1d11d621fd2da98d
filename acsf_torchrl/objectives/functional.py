"""The successor-feature math of SF-SAC as functions of tensors: ``Q = psi . w`` (eq. 4), the
target twin, and the psi losses (eq. 12 and the Q-space ones). ``SFSACLoss`` and
``GPIPolicy`` use them; so can a user's own loss.

Shapes: ``psi`` is ``[n, *B, D']`` over ``n`` twins (``D' = D`` or ``D + 1`` with a separate
entropy component ``psi_H``), ``w`` is ``[*B, D]``.
"""

from __future__ import annotations

import torch
from torch import Tensor
from torchrl.objectives.utils import distance_loss

__all__ = ["psi_td_loss", "select_twin", "successor_q", "task_second_moment"]


def successor_q(psi: Tensor, w: Tensor, *, entropy_weight: float = 1.0) -> Tensor:
    """``Q = psi[:D] . w`` (eq. 4), plus ``entropy_weight * psi_H`` when psi has ``D + 1``
    components.

    Examples:
        >>> successor_q(torch.tensor([1.0, 2.0, 0.5]), torch.tensor([1.0, -1.0]))
        tensor(-0.5000)
        >>> successor_q(torch.tensor([1.0, 2.0, 0.5]), torch.tensor([1.0, -1.0]), entropy_weight=0)
        tensor(-1.)
    """
    d = w.shape[-1]
    q = (psi[..., :d] * w).sum(-1)
    if psi.shape[-1] > d and entropy_weight:
        q = q + entropy_weight * psi[..., d]
    return q


def select_twin(psi: Tensor, w: Tensor, rule: str) -> Tensor:
    """One ``[*B, D']`` psi out of the ``[n, *B, D']`` twins: ``"feature_mean"`` (paper, 3.2.1)
    the twin with the lower mean over features, ``"q"`` the one with the lower
    :func:`successor_q`, ``"elementwise"`` the minimum per feature (mixing twins).

    Examples:
        >>> twins = torch.tensor([[[0.0, 3.0]], [[1.0, 1.0]]])  # n = 2, B = 1, D = 2
        >>> w = torch.tensor([[1.0, -1.0]])
        >>> select_twin(twins, w, "q"), select_twin(twins, w, "feature_mean")
        (tensor([[0., 3.]]), tensor([[1., 1.]]))
        >>> select_twin(twins, w, "elementwise")
        tensor([[0., 1.]])
    """
    if rule == "elementwise":
        return psi.min(0).values
    # Section 3.2.1 takes the twin with the lower *mean* over features, Algorithm 1 writes a
    # *sum* over d: the same twin (mean = sum / D).
    score = psi.mean(-1) if rule == "feature_mean" else successor_q(psi, w)
    return psi.take_along_dim(score.argmin(0)[None, ..., None], dim=0)[0]


def task_second_moment(w: Tensor) -> Tensor:
    """``M = E[w w^T]`` over all leading dims of ``w`` (``W^T W / B``), ``[D, D]``: unbiased for
    the distribution the batch's tasks are drawn from.

    Examples:
        >>> task_second_moment(torch.tensor([[1.0, 0.0], [0.0, 2.0]]))
        tensor([[0.5000, 0.0000],
                [0.0000, 2.0000]])
    """
    flat = w.reshape(-1, w.shape[-1])
    return flat.T @ flat / flat.shape[0]


def psi_td_loss(
    psi: Tensor,
    target: Tensor,
    w: Tensor,
    *,
    psi_loss: str,
    loss_function: str = "l2",
    task_metric: Tensor | None = None,
    entropy_loss: str = "in_q",
) -> tuple[Tensor, Tensor]:
    """Per-twin, per-sample loss ``[n, *B]`` of ``psi`` against its TD target ``[*B, D']``, and
    the priority ``[*B]`` (the largest twin's error).

    ``e = psi - target``; ``psi_loss="per_feature"`` (eq. 12): ``mean_k e_k^2`` (``loss_function``
    per component); ``"q"``: the own task's error in Q, ``loss_function(psi . w, target . w)``;
    ``"task_metric"``: ``((e . w)^2 + e^T M e) / 2`` with ``M = task_metric``, or the batch's
    :func:`task_second_moment` when ``None`` (``"l2"`` only). A separate entropy component
    ``psi_H`` has the weight 1: with ``entropy_loss="in_q"`` its error is part of ``e`` (``Q``'s
    error is ``e[:D] . w + e_H``); with ``"own"`` it is regressed in a term of its own,
    ``loss(e[:D]) + loss_function(e_H)``, with ``M`` over ``w`` alone. Under ``"in_q"`` only
    ``psi_H + psi[:D] . w`` is trained, so wherever a weight is the same for every task (eq. 8's
    ``-1`` on ``||mu||^2``) ``psi_H`` and that feature's ``psi`` can drift by opposite amounts
    without changing any loss; ``"own"`` pins each. The priority is ``|e|`` for
    ``"per_feature"``, ``|e . w|`` otherwise (the features' part under ``"own"``).

    Examples:
        >>> w = torch.tensor([[-1.0], [-1.0]])  # the same weight for both tasks
        >>> target = torch.zeros(2, 2)  # [B, D + 1]: one feature and psi_H
        >>> drift = torch.ones(1, 2, 2)  # one twin, psi_1 and psi_H both 1 too high: Q is right
        >>> psi_td_loss(drift, target, w, psi_loss="task_metric")[0]
        tensor([[0., 0.]])
        >>> psi_td_loss(drift, target, w, psi_loss="task_metric", entropy_loss="own")[0]
        tensor([[2., 2.]])
    """
    if entropy_loss == "own" and psi.shape[-1] > w.shape[-1]:  # psi_H in a term of its own
        loss, priority = psi_td_loss(
            psi[..., :-1],
            target[..., :-1],
            w,
            psi_loss=psi_loss,
            loss_function=loss_function,
            task_metric=task_metric,
        )
        h, h_target = psi[..., -1], target[..., -1]
        return loss + distance_loss(h, h_target.expand_as(h), loss_function=loss_function), priority
    if psi_loss == "per_feature":  # eq. 12
        loss = distance_loss(psi, target.expand_as(psi), loss_function=loss_function).mean(-1)
        return loss, (psi - target).detach().norm(dim=-1).max(0).values
    # Q space: psi_H (the separate entropy component) has the fixed weight 1
    w_q = torch.cat([w, torch.ones_like(w[..., :1])], -1) if psi.shape[-1] > w.shape[-1] else w
    q, q_target = (psi * w_q).sum(-1), (target * w_q).sum(-1)
    loss = distance_loss(q, q_target.expand_as(q), loss_function=loss_function)
    if psi_loss == "task_metric":
        metric = task_second_moment(w_q) if task_metric is None else task_metric
        if metric.shape[-1] != w_q.shape[-1]:
            raise ValueError(
                f"SFSACLoss: task_metric has shape {tuple(metric.shape)} but Q weighs "
                f"{w_q.shape[-1]} psi components: it must be [{w_q.shape[-1]}, {w_q.shape[-1]}]."
            )
        error = psi - target
        loss = 0.5 * (loss + ((error @ metric) * error).sum(-1))  # e^T M e, without einsum
    return loss, (q - q_target).detach().abs().max(0).values
