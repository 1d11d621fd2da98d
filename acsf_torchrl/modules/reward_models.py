"""Reward models compared in the paper's Figure 5 (and Figure 2's sanity variants).

They are modules, not losses; :mod:`acsf_torchrl.objectives` re-exports them, where they
were first published.

Every model writes a predicted reward to ``("next", "predicted_reward")``, so one
loss (:class:`~acsf_torchrl.objectives.DecompositionLoss`) trains them all:

- :class:`LinearReward` ``phi(s, a, s') . w(g)``: the ACSF joint decomposition
  (eq. 11, both learned), or a hand-crafted ``phi`` / ``w`` with the other learned (Figure 2).
- :class:`MultiHeadReward`: the stage-wise baseline of Barreto et al. 2020 (section 3.2.2).
- :class:`JointRewardMLP`: one network on ``(s, a, s', g)`` (or ``(s, a, s')``) predicting ``r``.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase
from tensordict.utils import NestedKey
from torch import Tensor, nn
from torchrl.modules import MLP

from acsf_torchrl import keys
from acsf_torchrl.task_inference import fit_task_weights

__all__ = ["JointRewardMLP", "LinearReward", "MultiHeadReward"]


def _dot(features: Tensor, weights: Tensor) -> Tensor:
    if features.shape != weights.shape:
        raise ValueError(
            f"features {tuple(features.shape)} and task weights {tuple(weights.shape)} "
            "must have the same shape [*B, D]."
        )
    return (features * weights).sum(-1, keepdim=True)


class LinearReward(TensorDictModuleBase):
    """``r_hat = phi(s, a, s') . w(g)`` (eq. 2): ``phi`` sees dynamics only, ``w`` the task only.

    Either module may be hand-crafted (no parameters) and the other learned: the
    sanity variants of the paper's Figure 2.

    Args:
        phi: writes ``[*B, D]`` features (e.g. :class:`~acsf_torchrl.modules.FeatureNet`).
        task_weights: writes ``[*B, D]`` weights (e.g. :class:`~acsf_torchrl.modules.TaskWeightNet`).

    Keyword Args:
        out_key: where the predicted reward ``[*B, 1]`` is written.

    Examples:
        >>> from tensordict import TensorDict
        >>> from acsf_torchrl.modules import ReacherL2Features, ReacherL2TaskWeights
        >>> model = LinearReward(ReacherL2Features(), ReacherL2TaskWeights())
        >>> td = TensorDict({"goal": torch.tensor([[0.1, 0.0]]),
        ...                  ("next", "observation"): torch.tensor([[0.0] * 6 + [0.0, 0.1]])}, [1])
        >>> model(td)["next", "predicted_reward"]  # -||(0, .1) - (.1, 0)||^2
        tensor([[-0.0200]])
        >>> model.feature_dim, model.out_keys[-1]
        (4, ('next', 'predicted_reward'))
    """

    def __init__(
        self,
        phi: TensorDictModuleBase,
        task_weights: TensorDictModuleBase,
        *,
        out_key: NestedKey = keys.PREDICTED_REWARD,
    ) -> None:
        super().__init__()
        self.phi, self.task_weights = phi, task_weights
        self.in_keys = list(dict.fromkeys([*phi.in_keys, *task_weights.in_keys]))
        self.out_keys = [phi.out_keys[0], task_weights.out_keys[0], out_key]
        self.feature_dim = int(phi.feature_dim)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        self.phi(tensordict)
        self.task_weights(tensordict)
        features_key, weights_key, out_key = self.out_keys
        reward = _dot(tensordict.get(features_key), tensordict.get(weights_key))
        return tensordict.set(out_key, reward)


class MultiHeadReward(TensorDictModuleBase):
    """Barreto et al. (2020)'s reward network: a ``phi`` trunk and one linear head per task.

    ``r_hat_i = phi(s, a, s') . W[i]`` where ``i = "task_index"``: a transition of
    task ``i`` trains only head ``i`` (and the shared ``phi``). The stage-wise
    procedure of section 3.2.2 is: stage 1, train ``phi`` and the heads with
    :class:`~acsf_torchrl.objectives.DecompositionLoss`; stage 2, discard the heads,
    freeze ``phi`` and fit fresh heads by eq. 9 (:meth:`fit_heads`).

    What it cannot do: the network has no goal input. A task seen in training has
    its head; an **unseen goal has none**, and nothing in the model maps a goal to
    a head, so zero-shot it can only borrow another task's head (e.g. the nearest
    training goal's). With a few rewarded transitions of the new task, eq. 9 fits
    a head for it (few-shot), as long as ``phi`` spans the new reward.

    Args:
        phi: writes ``[*B, D]`` features.
        num_tasks: number of heads.

    Keyword Args:
        task_index_key: which head each transition uses (``[*B]`` integer).
        weights_key: where the selected head is written (as ``w``).
        out_key: where the predicted reward ``[*B, 1]`` is written.

    Examples:
        >>> from tensordict import TensorDict
        >>> from acsf_torchrl.modules import ReacherL2Features
        >>> model = MultiHeadReward(ReacherL2Features(), num_tasks=2)
        >>> next_obs = torch.cat([torch.zeros(20, 6), torch.rand(20, 2)], -1)
        >>> data = TensorDict({("next", "observation"): next_obs,
        ...                    "task_index": torch.arange(20) % 2}, [20])
        >>> true_heads = torch.tensor([[0.0, 1.0, 0.0, -1.0], [1.0, 0.0, 2.0, 0.0]])
        >>> data["next", "reward"] = (model.phi(data)["next", "features"]
        ...                           * true_heads[data["task_index"]]).sum(-1, keepdim=True)
        >>> torch.allclose(model.fit_heads(data), true_heads, atol=1e-4)
        True
    """

    def __init__(
        self,
        phi: TensorDictModuleBase,
        num_tasks: int,
        *,
        task_index_key: NestedKey = keys.TASK_INDEX,
        weights_key: NestedKey = keys.TASK_WEIGHTS,
        out_key: NestedKey = keys.PREDICTED_REWARD,
    ) -> None:
        super().__init__()
        if num_tasks < 1:
            raise ValueError(f"num_tasks must be >= 1, got {num_tasks}.")
        self.phi = phi
        self.feature_dim = int(phi.feature_dim)
        self.heads = nn.Parameter(torch.empty(num_tasks, self.feature_dim))
        self.reset_heads()
        self.task_index_key = task_index_key
        self.in_keys = list(dict.fromkeys([*phi.in_keys, task_index_key]))
        self.out_keys = [phi.out_keys[0], weights_key, out_key]

    @property
    def num_tasks(self) -> int:
        return self.heads.shape[0]

    def reset_heads(self, num_tasks: int | None = None) -> None:
        """Fresh, randomly initialised heads (``num_tasks`` of them; default: as many as now)."""
        n = self.num_tasks if num_tasks is None else num_tasks
        with torch.no_grad():
            heads = torch.randn(n, self.feature_dim, device=self.heads.device)
            self.heads = nn.Parameter(heads / self.feature_dim**0.5)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        self.phi(tensordict)
        features_key, weights_key, out_key = self.out_keys
        weights = self.heads[tensordict.get(self.task_index_key).reshape(tensordict.batch_size)]
        tensordict.set(weights_key, weights)
        return tensordict.set(out_key, _dot(tensordict.get(features_key), weights))

    def fit_heads(
        self, data: TensorDictBase, *, l2: float = 0.0, reward_key: NestedKey = keys.NEXT_REWARD
    ) -> Tensor:
        """Stage 2: freezes ``phi`` and replaces the heads by eq. 9's solution per task.

        Args:
            data: transitions with ``"task_index"`` in ``[0, K)`` and rewards; every task needs
                at least one transition.

        Keyword Args:
            l2: ridge coefficient of eq. 9's optional regularisation.
            reward_key: where the reward is read.

        Returns:
            The new heads, ``[K, D]`` (also stored in ``self.heads``).
        """
        self.phi.requires_grad_(False)
        with torch.no_grad():
            features = self.phi(data.select(*self.phi.in_keys).copy()).get(self.out_keys[0])
        task = data.get(self.task_index_key)
        heads = fit_task_weights(features, data.get(reward_key), task, l2=l2)
        self.heads = nn.Parameter(heads, requires_grad=False)
        return self.heads.data


class JointRewardMLP(TensorDictModule):
    """Figure 5's joint baselines: one MLP predicting ``r`` from ``(s, a, s', g)`` or ``(s, a, s')``.

    There is no ``phi`` / ``w`` split, so its output cannot drive successor features;
    it is a reference for how well the reward can be regressed at all. Without the
    goal (``goal_dim=0``) it cannot tell tasks apart and predicts their average.

    Args:
        observation_dim: size of the observation.
        action_dim: size of the action.
        goal_dim: size of the goal; 0 leaves the goal out of the input.

    Keyword Args:
        out_key: where the predicted reward ``[*B, 1]`` is written.
        num_cells: hidden layer sizes.
        activation: activation class between layers.

    Examples:
        >>> JointRewardMLP(8, 2, 2, num_cells=(16,)).in_keys
        ['observation', 'action', ('next', 'observation'), 'goal']
        >>> JointRewardMLP(8, 2, 0, num_cells=(16,)).in_keys
        ['observation', 'action', ('next', 'observation')]
    """

    def __init__(
        self,
        observation_dim: int,
        action_dim: int,
        goal_dim: int,
        *,
        out_key: NestedKey = keys.PREDICTED_REWARD,
        num_cells: Sequence[int] = (256, 256),
        activation: type[nn.Module] = nn.ReLU,
    ) -> None:
        in_keys: list[NestedKey] = [keys.OBSERVATION, keys.ACTION, keys.NEXT_OBSERVATION]
        in_keys += [keys.GOAL] if goal_dim > 0 else []
        mlp = MLP(
            in_features=2 * observation_dim + action_dim + goal_dim,
            out_features=1,
            num_cells=list(num_cells),
            activation_class=activation,
        )
        super().__init__(mlp, in_keys=in_keys, out_keys=[out_key])
