"""The three ACSF networks as TensorDictModules: phi, w and psi.

Each is a thin :class:`~tensordict.nn.TensorDictModule` around a plain
:class:`torchrl.modules.MLP` (which concatenates its inputs along the last
dimension), so the math stays a plain ``nn.Module`` and the keys are declared
once, with defaults from :mod:`acsf_torchrl.keys`:

- :class:`FeatureNet` ``phi(s, a, s')`` -> ``("next", "features")``, ``[*B, D]``;
- :class:`TaskWeightNet` ``w(g)`` -> ``"task_weights"``, ``[*B, D]``;
- :class:`SuccessorFeatureNet` ``psi(s, a, g)`` -> ``"successor_features"``, ``[*B, D]``
  (``D + 1`` with ``entropy_component=True``, see :class:`~acsf_torchrl.objectives.SFSACLoss`).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey
from torch import nn
from torch.nn.utils.parametrizations import weight_norm as _weight_norm

from acsf_torchrl import keys
from acsf_torchrl.modules.input_mlp import make_mlp
from acsf_torchrl.modules.psi_baseline import BaselinedMLP, SuccessorBaseline
from acsf_torchrl.modules.psi_head import GoalCentredHead, QAlignedHead

__all__ = ["FeatureNet", "SuccessorFeatureNet", "TaskWeightNet"]


class FeatureNet(TensorDictModule):
    """Reward features ``phi(s, a, s')``: an MLP over observation, action and next observation.

    ``phi`` sees the dynamics only, never the goal, so one ``phi`` serves every task and a
    new task changes only ``w``. Together with
    :class:`TaskWeightNet` it decomposes the reward as ``r = phi . w`` (eq. 2, 11).

    Args:
        observation_dim: size of the last dimension of the observation.
        action_dim: size of the last dimension of the action.
        feature_dim: ``D``, the number of features.

    Keyword Args:
        num_cells: hidden layer sizes.
        activation: activation class between layers.
        observation_key: key of ``s``.
        action_key: key of ``a``.
        next_observation_key: key of ``s'``.
        out_key: where ``phi``, ``[*B, D]``, is written.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from acsf_torchrl.modules import FeatureNet
        >>> phi = FeatureNet(3, 2, 4, num_cells=(8,))
        >>> phi.in_keys, phi.out_keys
        (['observation', 'action', ('next', 'observation')], [('next', 'features')])
        >>> td = TensorDict(
        ...     {"observation": torch.randn(5, 3), "action": torch.randn(5, 2),
        ...      ("next", "observation"): torch.randn(5, 3)},
        ...     batch_size=[5],
        ... )
        >>> phi(td)["next", "features"].shape
        torch.Size([5, 4])
    """

    def __init__(
        self,
        observation_dim: int,
        action_dim: int,
        feature_dim: int,
        *,
        num_cells: Sequence[int] = (256, 256),
        activation: type[nn.Module] = nn.ReLU,
        observation_key: NestedKey = keys.OBSERVATION,
        action_key: NestedKey = keys.ACTION,
        next_observation_key: NestedKey = keys.NEXT_OBSERVATION,
        out_key: NestedKey = keys.FEATURES,
    ) -> None:
        module = make_mlp(2 * observation_dim + action_dim, feature_dim, num_cells, activation)
        super().__init__(
            module,
            in_keys=[observation_key, action_key, next_observation_key],
            out_keys=[out_key],
        )
        self.feature_dim = feature_dim


class TaskWeightNet(TensorDictModule):
    """Task weights ``w(g)``: a weight-normalised MLP over the goal.

    ``w`` sees the task only. Every ``Linear`` layer is reparameterised with
    :func:`torch.nn.utils.parametrizations.weight_norm` (paper appendix A.1,
    Salimans & Kingma 2016); hidden size 64 as in Table 1.

    Args:
        goal_dim: size of the last dimension of the goal.
        feature_dim: ``D``, the number of features (and weights).

    Keyword Args:
        num_cells: hidden layer sizes.
        activation: activation class between layers.
        weight_norm: apply weight normalisation to every ``Linear`` layer.
        goal_key: key of ``g``.
        out_key: where ``w``, ``[*B, D]``, is written.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from acsf_torchrl.modules import TaskWeightNet
        >>> w = TaskWeightNet(2, 4)
        >>> w.in_keys, w.out_keys
        (['goal'], ['task_weights'])
        >>> sorted(name for name, _ in w.named_parameters())[:2]
        ['module.0.bias', 'module.0.parametrizations.weight.original0']
        >>> w(TensorDict({"goal": torch.randn(5, 2)}, batch_size=[5]))["task_weights"].shape
        torch.Size([5, 4])
    """

    def __init__(
        self,
        goal_dim: int,
        feature_dim: int,
        *,
        num_cells: Sequence[int] = (64, 64),
        activation: type[nn.Module] = nn.ReLU,
        weight_norm: bool = True,
        goal_key: NestedKey = keys.GOAL,
        out_key: NestedKey = keys.TASK_WEIGHTS,
    ) -> None:
        module = make_mlp(goal_dim, feature_dim, num_cells, activation)
        if weight_norm:
            for layer in module:
                if isinstance(layer, nn.Linear):
                    _weight_norm(layer)
        super().__init__(module, in_keys=[goal_key], out_keys=[out_key])
        self.feature_dim = feature_dim


class SuccessorFeatureNet(TensorDictModule):
    """Successor features ``psi(s, a, g)``: an MLP over observation, action and goal.

    One critic; :class:`~acsf_torchrl.objectives.SFSACLoss` stacks
    ``num_qvalue_nets`` copies of it (twin psi) and runs them with ``vmap``.

    Args:
        observation_dim: size of the last dimension of the observation.
        action_dim: size of the last dimension of the action.
        goal_dim: size of the last dimension of the goal; ``0`` for a goal-free env (psi then
            reads ``(observation, action)`` only, like TorchRL's ``ValueOperator``).
        feature_dim: ``D``, the number of features ``psi`` predicts the discounted sum of.

    Keyword Args:
        num_cells: hidden layer sizes (Table 1: 1024).
        activation: activation class between layers.
        entropy_component: add one output, the entropy successor component used by
            ``SFSACLoss(entropy_in="separate")``; the output is then ``[*B, D + 1]``.
        layer_norm: a ``LayerNorm`` after every hidden ``Linear`` (before its activation), as
            the critics of controllable_agent, GPI-PD and BRO / SimBa: it bounds the hidden
            activations whatever the scale of the inputs and the size of the TD targets.
        goal_offset: ``(start, stop)`` of the observation's entries the goal is for: psi also
            reads ``goal - observation[..., start:stop]``
            (:class:`~acsf_torchrl.modules.input_mlp.InputMLP`).
        standardize_inputs: standardise psi's inputs with fixed statistics (``InputMLP``,
            set by :func:`~acsf_torchrl.modules.input_mlp.calibrate_inputs`).
        baseline: psi is ``baseline(s) + MLP(s, a, g)``, the MLP learning what moving changes
            (:class:`~acsf_torchrl.modules.psi_baseline.SuccessorBaseline`, whose outputs must
            be psi's); the module is then a
            :class:`~acsf_torchrl.modules.psi_baseline.BaselinedMLP`.
        head: the MLP's outputs read in a frame of the goal's
            (:class:`~acsf_torchrl.modules.psi_head.QAlignedHead` or
            :class:`~acsf_torchrl.modules.psi_head.GoalCentredHead`, whose ``D + extra`` must be
            psi's outputs; it needs the goal), also in a ``BaselinedMLP``; None: as they are.
        observation_key: key of ``s``.
        action_key: key of ``a``.
        goal_key: key of ``g``.
        out_key: where ``psi``, ``[*B, D]`` (``[*B, D + 1]`` with ``entropy_component``), is
            written.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from acsf_torchrl.modules import SuccessorFeatureNet
        >>> psi = SuccessorFeatureNet(3, 2, 2, 4, num_cells=(16, 16))
        >>> psi.in_keys, psi.out_keys
        (['observation', 'action', 'goal'], ['successor_features'])
        >>> td = TensorDict(
        ...     {"observation": torch.randn(5, 3), "action": torch.randn(5, 2),
        ...      "goal": torch.randn(5, 2)},
        ...     batch_size=[5],
        ... )
        >>> psi(td)["successor_features"].shape
        torch.Size([5, 4])
        >>> psi_h = SuccessorFeatureNet(3, 2, 2, 4, num_cells=(16,), entropy_component=True)
        >>> psi_h(td)["successor_features"].shape
        torch.Size([5, 5])
        >>> SuccessorFeatureNet(17, 6, 0, 2, num_cells=(16,)).in_keys  # goal-free
        ['observation', 'action']
        >>> SuccessorFeatureNet(3, 2, 2, 4, num_cells=(16,), layer_norm=True).module
        MLP(
          (0): Linear(in_features=7, out_features=16, bias=True)
          (1): LayerNorm((16,), eps=1e-05, elementwise_affine=True, bias=True)
          (2): ReLU()
          (3): Linear(in_features=16, out_features=4, bias=True)
        )
    """

    def __init__(
        self,
        observation_dim: int,
        action_dim: int,
        goal_dim: int,
        feature_dim: int,
        *,
        num_cells: Sequence[int] = (1024, 1024),
        activation: type[nn.Module] = nn.ReLU,
        entropy_component: bool = False,
        layer_norm: bool = False,
        goal_offset: Sequence[int] | None = None,
        standardize_inputs: bool = False,
        baseline: SuccessorBaseline | None = None,
        head: QAlignedHead | GoalCentredHead | None = None,
        observation_key: NestedKey = keys.OBSERVATION,
        action_key: NestedKey = keys.ACTION,
        goal_key: NestedKey = keys.GOAL,
        out_key: NestedKey = keys.SUCCESSOR_FEATURES,
    ) -> None:
        out_features = feature_dim + int(entropy_component)
        if baseline is not None and baseline.reads == "goal" and goal_dim == 0:
            raise ValueError("a baseline that reads the goal needs goal_dim > 0, got goal_dim=0.")
        if baseline is not None and baseline.out_features != out_features:
            raise ValueError(
                f"the baseline has {baseline.out_features} outputs, psi {out_features} "
                f"(feature_dim={feature_dim}, entropy_component={entropy_component}): expected "
                "the same."
            )
        if head is not None and goal_dim == 0:
            raise ValueError(
                f"a {type(head).__name__} reads the goal's task weights: it needs goal_dim > 0."
            )
        if head is not None and (size := head.weights(torch.zeros(goal_dim)).shape[-1]) != (
            feature_dim + int(entropy_component)
        ):
            raise ValueError(
                f"the head's w has {size} entries, psi {feature_dim + int(entropy_component)} "
                f"outputs (feature_dim={feature_dim}, entropy_component={entropy_component}): "
                "expected the same (extra=1 for the entropy component)."
            )
        in_features = observation_dim + action_dim + goal_dim
        if goal_dim < 0:
            raise ValueError(f"goal_dim must be >= 0 (0: goal-free), got {goal_dim}.")
        module = make_mlp(
            in_features,
            out_features,
            num_cells,
            activation,
            layer_norm,
            goal_offset=goal_offset,
            goal_dim=goal_dim,
            standardize=standardize_inputs,
        )
        if baseline is not None or head is not None:
            module = BaselinedMLP(module, baseline, head)
        in_keys = [observation_key, action_key] + ([goal_key] if goal_dim else [])
        super().__init__(module, in_keys=in_keys, out_keys=[out_key])
        self.feature_dim = feature_dim
        self.entropy_component = entropy_component
