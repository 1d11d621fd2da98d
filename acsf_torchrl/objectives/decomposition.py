"""Learning ``phi`` and ``w`` from rewards: the eq. 11 loss.

:class:`DecompositionLoss` is eq. 11, ``mean |r_hat - r|^p`` plus optional penalties, for any
reward model of :mod:`acsf_torchrl.modules.reward_models`. The eq. 9 least squares it is paired
with (:func:`solve_task_weights`, :func:`fit_task_weights`) and the reward metrics of every
results table (:func:`reward_metrics`) live in :mod:`acsf_torchrl.task_inference`, the one home
of eq. 9; they are re-exported here, where they were first published.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torchrl.objectives import LossModule

from acsf_torchrl import keys
from acsf_torchrl.task_inference import fit_task_weights, reward_metrics, solve_task_weights

__all__ = ["DecompositionLoss", "fit_task_weights", "reward_metrics", "solve_task_weights"]


class DecompositionLoss(LossModule):
    """Eq. 11: ``mean |r_hat(s, a, s', g) - r|^p`` for a reward model, plus optional penalties.

    With :class:`~acsf_torchrl.modules.LinearReward` (``r_hat = phi . w(g)``) this is
    the paper's joint decomposition: ``phi`` and ``w`` get gradients together. With a
    hand-crafted ``phi`` or ``w`` only the other learns (Figure 2's sanity checks);
    with :class:`~acsf_torchrl.modules.MultiHeadReward` it is stage 1 of
    Barreto et al. 2020; with :class:`~acsf_torchrl.modules.JointRewardMLP` it is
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
        >>> from acsf_torchrl.modules import LinearReward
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

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys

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
