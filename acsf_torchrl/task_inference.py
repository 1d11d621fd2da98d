"""Eq. 9 of the paper, in one place: the task weights ``w`` that explain rewards as ``phi . w``.

``min_w sum_i |phi_i . w - r_i|^p (+ l2 ||w||^2)`` is needed at three stages: stage 2 of the
stage-wise baseline refits one head per task (:func:`fit_task_weights`, used by
:class:`~acsf_torchrl.modules.MultiHeadReward`), pretraining and its results tables measure a
reward fit (:func:`reward_metrics`, used by :class:`~acsf_torchrl.objectives.DecompositionLoss`),
and transfer infers a new task's ``w`` or goal from a few rewarded transitions
(:func:`infer_task_weights`, :func:`infer_goal`).

- :func:`solve_task_weights`: ``p = 2`` in closed form ((ridge) least squares).
- :func:`fit_task_weights`: the same per task index of a dataset.
- :func:`infer_task_weights`: any ``1 <= p <= 2`` (iteratively reweighted least squares for
  ``p < 2``; ``p = 1`` is robust to a fraction of corrupted rewards), with input checks that
  refuse an unidentifiable ``w``; computed in float64, returned in the features' dtype.
- :func:`infer_goal`: eq. 9 restricted to the ``w(g)`` of candidate goals.
- :func:`reward_metrics`: reward MSE and R^2.

Why a module of its own at the package's top: modules (reward models), objectives (the
decomposition loss) and transfer all use the equation, and it depends on torch alone, so
each of them imports it from here without importing the others. The names stay importable
from where they were first published, :mod:`acsf_torchrl.objectives` and
:mod:`acsf_torchrl.transfer`, which re-export these very functions.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import torch
from torch import Tensor

__all__ = [
    "fit_task_weights",
    "infer_goal",
    "infer_task_weights",
    "reward_metrics",
    "solve_task_weights",
]


def solve_task_weights(features: Tensor, reward: Tensor, *, l2: float = 0.0) -> Tensor:
    """Eq. 9 with ``p = 2``: ``argmin_w sum_i (phi_i . w - r_i)^2 + l2 * ||w||^2``.

    With ``l2 = 0`` this is :func:`torch.linalg.lstsq` (minimum-norm when ``phi`` is
    rank deficient, via the ``gelsd`` driver); with ``l2 > 0`` it is ridge regression,
    solved as least squares on ``phi`` stacked over ``sqrt(l2) * I``.

    Args:
        features: ``[N, D]`` features of ``N`` rewarded transitions of one task.
        reward: ``[N]`` or ``[N, 1]`` rewards.

    Keyword Args:
        l2: ridge coefficient (eq. 9's optional regularisation), ``>= 0``.

    Returns:
        ``w``, shape ``[D]``.

    Examples:
        >>> phi = torch.randn(50, 4, dtype=torch.float64)
        >>> w_true = torch.tensor([1.0, -2.0, 0.5, 3.0], dtype=torch.float64)
        >>> torch.allclose(solve_task_weights(phi, phi @ w_true), w_true)
        True
        >>> solve_task_weights(phi, phi @ w_true, l2=1e3).norm() < w_true.norm()
        tensor(True)
    """
    if features.ndim != 2:
        raise ValueError(f"features must be [N, D], got shape {tuple(features.shape)}.")
    reward = reward.reshape(-1)
    if reward.shape[0] != features.shape[0]:
        raise ValueError(
            f"features has {features.shape[0]} rows but reward has {reward.shape[0]} entries."
        )
    if l2 < 0:
        raise ValueError(f"l2 must be >= 0, got {l2}.")
    a, b = features, reward.to(features.dtype)
    if l2 > 0:
        eye = torch.eye(a.shape[1], dtype=a.dtype, device=a.device)
        a = torch.cat([a, l2**0.5 * eye], 0)
        b = torch.cat([b, b.new_zeros(a.shape[1])], 0)
    # gelsd (SVD) is CPU-only; on other devices lstsq's default (QR) needs full rank.
    driver = "gelsd" if a.device.type == "cpu" else None
    return torch.linalg.lstsq(a, b.unsqueeze(-1), driver=driver).solution.squeeze(-1)


def fit_task_weights(
    features: Tensor, reward: Tensor, task_index: Tensor, *, l2: float = 0.0
) -> Tensor:
    """Eq. 9 per task: one ``w`` for each task index in ``[0, K)``.

    Args:
        features: ``[N, D]``.
        reward: ``[N]`` or ``[N, 1]``.
        task_index: ``[N]`` integers; every index in ``[0, max]`` must appear.

    Keyword Args:
        l2: ridge coefficient.

    Returns:
        ``[K, D]`` task weights.

    Examples:
        >>> phi = torch.randn(40, 3, dtype=torch.float64)
        >>> w = torch.tensor([[1.0, 0.0, 2.0], [0.0, -1.0, 1.0]], dtype=torch.float64)
        >>> task = torch.arange(40) % 2
        >>> torch.allclose(fit_task_weights(phi, (phi * w[task]).sum(-1), task), w)
        True
    """
    task_index = task_index.reshape(-1)
    reward = reward.reshape(-1)
    out = []
    for i in range(int(task_index.max()) + 1):
        mask = task_index == i
        if not mask.any():
            raise ValueError(f"task {i} has no transitions to fit its weights on.")
        out.append(solve_task_weights(features[mask], reward[mask], l2=l2))
    return torch.stack(out)


def reward_metrics(prediction: Tensor, target: Tensor) -> dict[str, float]:
    """Reward MSE and coefficient of determination R^2 = 1 - SSE / SST (pooled over all samples).

    Examples:
        >>> r = torch.tensor([0.0, 1.0, 2.0, 3.0])
        >>> reward_metrics(r, r)
        {'mse': 0.0, 'r2': 1.0}
        >>> reward_metrics(torch.full((4,), 1.5), r)  # predicting the mean: R^2 = 0
        {'mse': 1.25, 'r2': 0.0}
    """
    if prediction.shape != target.shape:
        raise ValueError(
            f"prediction {tuple(prediction.shape)} and target {tuple(target.shape)} differ in shape."
        )
    prediction, target = prediction.detach().double(), target.detach().double()
    sse = (prediction - target).pow(2).sum()
    sst = (target - target.mean()).pow(2).sum()
    r2 = 1.0 - sse / sst if sst > 0 else torch.tensor(float("nan"))
    return {"mse": (sse / target.numel()).item(), "r2": r2.item()}


def _resolution(dtype: torch.dtype) -> float:
    """The relative precision of features stored as ``dtype`` (integers are exact: float64's)."""
    return torch.finfo(dtype if dtype.is_floating_point else torch.float64).eps


def _check_inputs(
    features: Tensor, rewards: Tensor, p: float, l2: float, *, warn_ill_conditioned: bool = True
) -> Tensor:
    if features.ndim != 2:
        raise ValueError(f"features must be [N, D], got shape {tuple(features.shape)}.")
    if features.shape[0] == 0:
        raise ValueError("cannot infer task weights from an empty batch (N = 0 transitions).")
    if rewards.shape not in ((features.shape[0],), (features.shape[0], 1)):
        raise ValueError(
            f"rewards must be [N] or [N, 1] with N = {features.shape[0]} (the rows of features), "
            f"got shape {tuple(rewards.shape)}."
        )
    if not (torch.isfinite(features).all() and torch.isfinite(rewards).all()):
        raise ValueError("features and rewards must be finite: found NaN or inf.")
    if not 1.0 <= p <= 2.0:
        raise ValueError(f"p must lie in [1, 2] (2: least squares, 1: robust), got {p}.")
    if l2 < 0:
        raise ValueError(f"l2 must be >= 0, got {l2}.")
    if l2 == 0:
        # Without ridge, w is unidentifiable along the null space of phi: refuse to guess. A
        # direction whose singular value is below the features' own resolution (their dtype's
        # eps, relative) is noise, not signal: it counts as null, as in numpy's matrix_rank.
        singular = torch.linalg.svdvals(features.double())
        tol = singular.max() * max(features.shape) * _resolution(features.dtype)
        rank = int((singular > tol).sum())
        if rank < features.shape[1]:
            raise ValueError(
                f"features are rank deficient (rank {rank} < D = {features.shape[1]} from "
                f"N = {features.shape[0]} transitions): w is not identifiable; collect more "
                "varied transitions or pass l2 > 0."
            )
        cond = float(singular.max() / singular.min())
        if warn_ill_conditioned and cond > _resolution(features.dtype) ** -0.5:
            warnings.warn(
                f"features are nearly rank deficient (condition number {cond:.3g} from "
                f"N = {features.shape[0]} transitions): the reward's noise enters w amplified up "
                "to that factor; collect more varied transitions or pass l2 > 0.",
                UserWarning,
                stacklevel=3,
            )
    return rewards.reshape(-1)


def _irls(phi: Tensor, r: Tensor, *, p: float, l2: float, max_iter: int, tol: float) -> Tensor:
    # IRLS: |e|^p <= (p/2) |e0|^(p-2) e^2 + const, so each weighted ridge solve decreases
    # sum |e|^p + l2 ||w||^2. Residuals are floored at eps so that points the fit passes
    # through exactly do not get infinite weight.
    w = solve_task_weights(phi, r, l2=l2)
    eps = 1e-8 * max(float(r.abs().max()), 1.0)
    for _ in range(max_iter):
        residual = (phi @ w - r).abs().clamp_min(eps)
        sqrt_weight = (0.5 * p * residual.pow(p - 2.0)).sqrt()
        new = solve_task_weights(phi * sqrt_weight[:, None], r * sqrt_weight, l2=l2)
        done = (new - w).norm() <= tol * max(float(w.norm()), 1.0)
        w = new
        if done:
            break
    return w


def infer_task_weights(
    features: Tensor,
    rewards: Tensor,
    *,
    p: float = 2.0,
    l2: float = 0.0,
    max_iter: int = 100,
    tol: float = 1e-8,
) -> tuple[Tensor, float]:
    """Eq. 9: the task weights ``w`` that best explain ``rewards`` as ``features . w``.

    Args:
        features: ``[N, D]`` features ``phi(s, a, s')`` of ``N`` transitions of the new task.
        rewards: ``[N]`` or ``[N, 1]`` rewards of those transitions.

    Keyword Args:
        p: the exponent of eq. 9, in ``[1, 2]``. ``2``: least squares in closed form
            (equal to :func:`torch.linalg.lstsq` when ``l2 = 0``); ``1``: least absolute
            deviations by IRLS, robust to outlying rewards; in between: IRLS as well.
        l2: ridge coefficient on ``||w||^2`` (for every ``p``); ``l2 > 0`` also makes a
            rank-deficient batch solvable.
        max_iter: IRLS iterations at most (``p < 2``).
        tol: IRLS stops when ``w`` moves by less than ``tol`` relative to its norm.

    Returns:
        ``(w, r2)``: ``w`` of shape ``[D]`` in the features' dtype (the default float dtype
        for integer features), and the fit's coefficient
        of determination ``R^2 = 1 - SSE / SST`` on the given transitions (NaN when the
        rewards are all equal).

    Raises:
        ValueError: on an empty batch, mismatched shapes, NaN / inf inputs, ``p`` outside
            ``[1, 2]``, ``l2 < 0``, or features of rank below ``D`` when ``l2 = 0`` (a singular
            value below the features' dtype resolution counts as zero).

    Warns:
        UserWarning: when ``l2 = 0`` and the features' condition number exceeds
            ``eps ** -0.5`` of their dtype: ``w`` is then identifiable but noise-sensitive.

    Examples:
        >>> g = torch.Generator().manual_seed(0)
        >>> phi = torch.randn(100, 3, generator=g, dtype=torch.float64)
        >>> w_true = torch.tensor([1.0, -2.0, 0.5], dtype=torch.float64)
        >>> rewards = phi @ w_true
        >>> w, r2 = infer_task_weights(phi, rewards)
        >>> torch.allclose(w, w_true), round(r2, 6)
        (True, 1.0)

        With a tenth of the rewards corrupted, ``p = 1`` still finds ``w``; ``p = 2`` does not:

        >>> corrupted = rewards.clone()
        >>> corrupted[::10] += 50.0
        >>> bool((infer_task_weights(phi, corrupted, p=1)[0] - w_true).norm() < 1e-4)
        True
        >>> bool((infer_task_weights(phi, corrupted, p=2)[0] - w_true).norm() > 1.0)
        True
        >>> infer_task_weights(phi[:2], rewards[:2])
        Traceback (most recent call last):
        ...
        ValueError: features are rank deficient (rank 2 < D = 3 from N = 2 transitions): w is not identifiable; collect more varied transitions or pass l2 > 0.
    """
    r = _check_inputs(features, rewards, p, l2)
    phi, r = features.double(), r.double()
    if p == 2.0:
        w = solve_task_weights(phi, r, l2=l2)
    else:
        w = _irls(phi, r, p=p, l2=l2, max_iter=max_iter, tol=tol)
    r2 = reward_metrics(phi @ w, r)["r2"]
    dtype = features.dtype if features.dtype.is_floating_point else torch.get_default_dtype()
    return w.to(dtype), r2


@torch.no_grad()
def infer_goal(
    features: Tensor,
    rewards: Tensor,
    task_weights: Callable[[Tensor], Tensor],
    candidates: Tensor,
) -> tuple[Tensor, float]:
    """The candidate goal whose ``w(g)`` best explains ``rewards`` as ``features . w(g)``.

    Eq. 9 restricted to the task weights a goal can have: where :func:`infer_task_weights`
    fits any ``w``, this picks ``argmin_g sum_i (phi_i . w(g) - r_i)^2`` over ``candidates``,
    so that a goal-conditioned actor or ``psi(s, a, g)`` can be given the new task itself
    (learned ``w(g)`` cannot be inverted in closed form).

    Args:
        features: ``[N, D]`` features of ``N`` transitions of the new task.
        rewards: ``[N]`` or ``[N, 1]`` rewards of those transitions.
        task_weights: ``goals [K, G] -> w [K, D]`` (e.g. a ``TaskWeightNet``'s module).
        candidates: ``[K, G]`` goals to choose from.

    Returns:
        ``(goal, r2)``: the best candidate ``[G]`` and the fit's R^2 on the transitions.

    Examples:
        >>> from acsf_torchrl.modules import ReacherL2TaskWeights
        >>> w_of = ReacherL2TaskWeights().module
        >>> g = torch.Generator().manual_seed(0)
        >>> mu = 0.2 * torch.rand(50, 2, generator=g) - 0.1
        >>> phi = torch.cat([torch.ones(50, 1), mu, (mu * mu).sum(-1, keepdim=True)], -1)
        >>> rewards = -((mu - torch.tensor([0.05, -0.03])) ** 2).sum(-1)
        >>> grid = torch.stack(torch.meshgrid(*[torch.linspace(-0.1, 0.1, 41)] * 2, indexing="ij"), -1)
        >>> goal, r2 = infer_goal(phi, rewards, w_of, grid.reshape(-1, 2))
        >>> goal, round(r2, 4)
        (tensor([ 0.0500, -0.0300]), 1.0)
    """
    r = _check_inputs(features, rewards, 2.0, 0.0, warn_ill_conditioned=False)
    if candidates.ndim != 2 or candidates.shape[0] == 0:
        raise ValueError(
            f"candidates must be a non-empty [K, G] batch of goals, got shape {tuple(candidates.shape)}."
        )
    w = task_weights(candidates).double()
    if w.shape != (candidates.shape[0], features.shape[-1]):
        raise ValueError(
            f"task_weights gave shape {tuple(w.shape)} for {candidates.shape[0]} candidates: "
            f"expected [K, D] = [{candidates.shape[0]}, {features.shape[-1]}]."
        )
    phi, r = features.double(), r.double()
    sse = ((phi @ w.T - r[:, None]) ** 2).sum(0)
    best = int(sse.argmin())
    return candidates[best], reward_metrics(phi @ w[best], r)["r2"]
