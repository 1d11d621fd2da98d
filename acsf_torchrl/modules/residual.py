"""The reward's residual as one more feature: ``phi . w`` equals the reward exactly on the training tasks.

A learned ``phi . w(g)`` (eq. 11) fits the reward where its pretraining data went; an actor that
maximises ``Q = psi . w`` goes where the fit is poor and exploits it (the learning benchmark's
Meta-World reach runs, ``docs/results/reward_fit.md``). Appending ``e = r - phi . w(g)`` as
feature ``D + 1`` with weight 1 makes ``phi' . w' = r`` exact on every collected transition:
psi's last component learns the discounted sum of the model's error, so the actor optimises
the true return, while psi's first ``D`` components keep the decomposition a new task's ``w``
(weight 0 on the residual) is evaluated with.

The residual reads the reward and the goal: unlike ``phi`` it is not a function of the
dynamics alone, so it is only right for the goal the transition was collected with (no goal
relabelling) and for the ``phi`` it was computed with (no online regression of ``phi``).
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from acsf_torchrl import keys

__all__ = ["ResidualFeatures", "ResidualTaskWeights"]


class ResidualFeatures(TensorDictModuleBase):
    """``phi'(s, a, s', g) = (phi(s, a, s'), r - phi(s, a, s') . w(g))``, ``D + 1`` features.

    Args:
        phi: writes ``[*B, D]`` features to ``("next", "features")``.
        task_weights: writes ``[*B, D]`` weights ``w(g)`` to ``"task_weights"``.

    Examples:
        >>> from tensordict import TensorDict
        >>> from acsf_torchrl.modules import ReacherL2Features, ReacherL2TaskWeights
        >>> phi = ResidualFeatures(ReacherL2Features(), ReacherL2TaskWeights())
        >>> td = TensorDict({"goal": torch.tensor([[0.1, 0.0]]),
        ...                  ("next", "observation"): torch.tensor([[0.0] * 6 + [0.0, 0.1]]),
        ...                  ("next", "reward"): torch.tensor([[-0.05]])}, [1])
        >>> phi(td)["next", "features"][0, -1]  # -0.05 - (-||(0, .1) - (.1, 0)||^2)
        tensor(-0.0300)
        >>> phi.feature_dim, ResidualTaskWeights(ReacherL2TaskWeights())(td)["task_weights"][0, -1]
        (5, tensor(1.))
    """

    def __init__(self, phi: TensorDictModuleBase, task_weights: TensorDictModuleBase) -> None:
        super().__init__()
        self.phi, self.task_weights = phi, task_weights
        self.in_keys = list(dict.fromkeys([*phi.in_keys, *task_weights.in_keys, keys.NEXT_REWARD]))
        self.out_keys = [phi.out_keys[0]]
        self.feature_dim = int(phi.feature_dim) + 1

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        out_key = self.out_keys[0]
        features = self.phi(tensordict.copy()).get(out_key)
        weights = self.task_weights(tensordict.copy()).get(self.task_weights.out_keys[0])
        if features.shape != weights.shape:
            raise ValueError(
                f"phi {tuple(features.shape)} and w {tuple(weights.shape)} must have the same "
                "shape [*B, D]."
            )
        residual = tensordict.get(keys.NEXT_REWARD) - (features * weights).sum(-1, keepdim=True)
        return tensordict.set(out_key, torch.cat([features, residual.to(features.dtype)], -1))


class ResidualTaskWeights(TensorDictModuleBase):
    """``w'(g) = (w(g), 1)``: the weights :class:`ResidualFeatures` pairs with.

    Args:
        task_weights: writes ``[*B, D]`` weights to its first out key.
    """

    def __init__(self, task_weights: TensorDictModuleBase) -> None:
        super().__init__()
        self.task_weights = task_weights
        self.in_keys = list(task_weights.in_keys)
        self.out_keys = [task_weights.out_keys[0]]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        key = self.out_keys[0]
        weights = self.task_weights(tensordict).get(key)
        return tensordict.set(key, torch.cat([weights, torch.ones_like(weights[..., :1])], -1))
