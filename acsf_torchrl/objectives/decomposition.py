"""Learning ``phi`` and ``w`` from rewards: eq. 9 least squares, the eq. 11 loss, reward metrics.

- :func:`solve_task_weights` solves eq. 9 for one task (``p = 2``, optional ridge):
  given features ``phi`` of rewarded transitions, the ``w`` that best explains ``r``.
- :func:`fit_task_weights` does it for every task of a dataset (stage 2 of Barreto et
  al. 2020, or few-shot inference of a new task's ``w``).
- :class:`DecompositionLoss` is eq. 11, ``mean |r_hat - r|^p`` plus optional penalties,
  for any reward model of :mod:`acsf_torchrl.objectives.reward_models`.
- :func:`reward_metrics` gives the reward MSE and R^2 used in every results table.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torch import Tensor
from torchrl.objectives import LossModule

from acsf_torchrl import keys

__all__ = ["DecompositionLoss", "fit_task_weights", "reward_metrics", "solve_task_weights"]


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


class DecompositionLoss(LossModule):
    """Eq. 11: ``mean |r_hat(s, a, s', g) - r|^p`` for a reward model, plus optional penalties.

    With :class:`~acsf_torchrl.objectives.LinearReward` (``r_hat = phi . w(g)``) this is
    the paper's joint decomposition: ``phi`` and ``w`` get gradients together. With a
    hand-crafted ``phi`` or ``w`` only the other learns (Figure 2's sanity checks);
    with :class:`~acsf_torchrl.objectives.MultiHeadReward` it is stage 1 of
    Barreto et al. 2020; with :class:`~acsf_torchrl.objectives.JointRewardMLP` it is
    plain reward regression (Figure 5's baselines).

    ``phi . w`` is invariant to ``phi -> c phi, w -> w / c``; the optional penalties
    ``feature_reg * mean ||phi||^2`` and ``weight_reg * mean ||w||^2`` pin that scale
    (they apply when the model writes features / task weights).

    Args:
        reward_model: a TensorDictModule writing the predicted reward (``[*B, 1]``).

    Keyword Args:
        p: the exponent of eq. 11, ``p >= 1`` (2: squared error, 1: absolute error).
        feature_reg: coefficient of ``mean ||phi||^2``.
        weight_reg: coefficient of ``mean ||w||^2``.

    Examples:
        >>> from acsf_torchrl.modules import FeatureNet, TaskWeightNet
        >>> from acsf_torchrl.objectives import LinearReward
        >>> model = LinearReward(FeatureNet(3, 1, 4, num_cells=(16,)), TaskWeightNet(2, 4, num_cells=(16,)))
        >>> loss = DecompositionLoss(model, p=2.0, weight_reg=1e-3)
        >>> batch = TensorDict({"observation": torch.randn(8, 3), "action": torch.randn(8, 1),
        ...                     "goal": torch.randn(8, 2), ("next", "observation"): torch.randn(8, 3),
        ...                     ("next", "reward"): torch.randn(8, 1)}, [8])
        >>> out = loss(batch)
        >>> sorted(out.keys())
        ['loss_reward', 'loss_weight_reg', 'mse', 'r2']
        >>> sum(v for k, v in out.items() if k.startswith("loss_")).backward()
        >>> "predicted_reward" in batch["next"].keys()  # the input is left unchanged
        False
    """

    @dataclass
    class _AcceptedKeys:
        """Tensordict keys the loss reads (change them with ``set_keys``).

        Attributes:
            reward: the true reward, ``[*B, 1]``.
            predicted_reward: the reward model's output, ``[*B, 1]``.
            features: ``phi``, read for ``feature_reg``.
            task_weights: ``w``, read for ``weight_reg``.
        """

        reward: NestedKey = keys.NEXT_REWARD
        predicted_reward: NestedKey = keys.PREDICTED_REWARD
        features: NestedKey = keys.FEATURES
        task_weights: NestedKey = keys.TASK_WEIGHTS

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys

    def __init__(
        self,
        reward_model: TensorDictModuleBase,
        *,
        p: float = 2.0,
        feature_reg: float = 0.0,
        weight_reg: float = 0.0,
    ) -> None:
        super().__init__()
        if p < 1:
            raise ValueError(f"p must be >= 1 (eq. 11), got {p}.")
        if feature_reg < 0 or weight_reg < 0:
            raise ValueError(
                f"feature_reg and weight_reg must be >= 0, got {feature_reg} and {weight_reg}."
            )
        self.reward_model = reward_model
        self.p, self.feature_reg, self.weight_reg = float(p), feature_reg, weight_reg

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass  # no value estimator: this is supervised regression

    @property
    def in_keys(self) -> list[NestedKey]:
        return [*self.reward_model.in_keys, self.tensor_keys.reward]

    @property
    def out_keys(self) -> list[str]:
        out = ["loss_reward"]
        out += ["loss_feature_reg"] if self.feature_reg > 0 else []
        out += ["loss_weight_reg"] if self.weight_reg > 0 else []
        return [*out, "mse", "r2"]

    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        k = self.tensor_keys
        td = self.reward_model(tensordict.select(*self.reward_model.in_keys, strict=False).copy())
        prediction, reward = td.get(k.predicted_reward), tensordict.get(k.reward)
        if prediction.shape != reward.shape:
            raise ValueError(
                f"predicted reward {tuple(prediction.shape)} and reward {tuple(reward.shape)} "
                "must have the same shape."
            )
        out = {"loss_reward": (prediction - reward).abs().pow(self.p).mean()}
        if self.feature_reg > 0:
            out["loss_feature_reg"] = self.feature_reg * td.get(k.features).pow(2).sum(-1).mean()
        if self.weight_reg > 0:
            out["loss_weight_reg"] = self.weight_reg * td.get(k.task_weights).pow(2).sum(-1).mean()
        metrics = reward_metrics(prediction, reward)
        out.update({name: torch.tensor(value) for name, value in metrics.items()})
        return TensorDict(out, batch_size=[])
