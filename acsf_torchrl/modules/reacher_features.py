"""Hand-crafted reacher features and task weights (paper eq. 8).

The paper's eq. 7 has a sign typo: it writes
``-||mu - g||^2 = ||mu||^2 + 2 g.mu - ||g||^2``; the correct expansion is
``-||mu - g||^2 = -||mu||^2 + 2 g.mu - ||g||^2``, which is what eq. 8's
``phi = (1, mu, ||mu||^2)`` and ``w = (-||g||^2, 2g, -1)`` actually encode
(the ``-1`` on the last weight carries the minus sign eq. 7 dropped).
"""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey
from torch import nn

from acsf_torchrl import keys

__all__ = ["REACHER_L2_DIM", "ReacherL2Features", "ReacherL2TaskWeights"]

#: Dimension of eq. 8's features: (1, mu_x, mu_y, ||mu||^2).
REACHER_L2_DIM = 4


class _L2Phi(nn.Module):
    def forward(self, next_observation: torch.Tensor) -> torch.Tensor:
        mu = next_observation[..., -2:]  # finger xy after the step
        one = torch.ones_like(mu[..., :1])
        return torch.cat([one, mu, (mu * mu).sum(-1, keepdim=True)], dim=-1)


class _L2W(nn.Module):
    def forward(self, goal: torch.Tensor) -> torch.Tensor:
        sq = (goal * goal).sum(-1, keepdim=True)
        return torch.cat([-sq, 2.0 * goal, -torch.ones_like(sq)], dim=-1)


class ReacherL2Features(TensorDictModule):
    """``phi(s, a, s') = (1, mu, ||mu||^2)`` with ``mu`` the finger xy after the step (eq. 8).

    Reads the last two entries of the next observation (the multi-goal reacher
    puts the finger xy there) and writes ``("next", "features")``.

    Keyword Args:
        next_observation_key: where the next observation is read.
        out_key: where the features are written.

    Examples:
        >>> from tensordict import TensorDict
        >>> phi, w = ReacherL2Features(), ReacherL2TaskWeights()
        >>> finger, goal = torch.tensor([0.1, 0.0]), torch.tensor([0.0, 0.1])
        >>> td = TensorDict({"goal": goal, "next": {"observation": torch.cat([torch.zeros(6), finger])}})
        >>> td = w(phi(td))
        >>> td["next", "features"]
        tensor([1.0000, 0.1000, 0.0000, 0.0100])
        >>> reward = (td["next", "features"] * td["task_weights"]).sum()
        >>> torch.allclose(reward, -((finger - goal) ** 2).sum())
        True
    """

    def __init__(
        self,
        *,
        next_observation_key: NestedKey = keys.NEXT_OBSERVATION,
        out_key: NestedKey = keys.FEATURES,
    ) -> None:
        super().__init__(_L2Phi(), in_keys=[next_observation_key], out_keys=[out_key])
        self.feature_dim = REACHER_L2_DIM


class ReacherL2TaskWeights(TensorDictModule):
    """``w(g) = (-||g||^2, 2g, -1)`` (eq. 8), so that ``phi . w = -||mu - g||^2``.

    See :class:`ReacherL2Features` for an example; the module docstring explains
    the sign typo in the paper's eq. 7.

    Keyword Args:
        goal_key: where the goal xy is read.
        out_key: where the task weights are written.

    Examples:
        >>> from tensordict import TensorDict
        >>> ReacherL2TaskWeights()(TensorDict(goal=torch.tensor([0.1, 0.2])))["task_weights"]
        tensor([-0.0500,  0.2000,  0.4000, -1.0000])
    """

    def __init__(
        self, *, goal_key: NestedKey = keys.GOAL, out_key: NestedKey = keys.TASK_WEIGHTS
    ) -> None:
        super().__init__(_L2W(), in_keys=[goal_key], out_keys=[out_key])
        self.feature_dim = REACHER_L2_DIM
