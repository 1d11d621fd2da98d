"""Transforms that attach ``phi(s, a, s')``, replace the reward by ``phi . w(goal)``, relabel goals."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torchrl.data import Composite, TensorSpec, Unbounded
from torchrl.envs import Transform

from acsf_torchrl import keys

__all__ = ["FeatureRewardTransform", "FeatureTransform", "GoalRelabel"]


def _strip_next(key: NestedKey) -> NestedKey:
    if isinstance(key, tuple) and len(key) > 1 and key[0] == "next":
        return key[1:] if len(key) > 2 else key[1]
    raise ValueError(f"expected a key under 'next' (e.g. ('next', 'features')), got {key!r}.")


def _feature_dim(module: TensorDictModuleBase, feature_dim: int | None) -> int:
    dim = feature_dim if feature_dim is not None else getattr(module, "feature_dim", None)
    if dim is None:
        raise ValueError(
            f"cannot tell the feature dimension of {type(module).__name__}: pass feature_dim= "
            "or give the module a `feature_dim` attribute."
        )
    return int(dim)


class FeatureTransform(Transform):
    """Attaches ``("next", "features") = phi(s, a, s')`` at every step.

    ``phi`` needs the step's ``s`` and ``a`` (root) and ``s'`` (``"next"``), so the
    work happens in :meth:`_step`, which sees both. At reset the features entry is
    zeros (no transition has happened yet), which keeps the observation spec honest.
    Offline, calling the transform on a batch of transitions (a replay-buffer
    sample) recomputes the features, e.g. with a newly trained ``phi``.

    The env runs ``phi`` without gradients; offline calls keep the caller's grad mode.
    phi's output must be ``[*batch, D]`` float32, as the spec says; anything else raises.

    Args:
        phi: a TensorDictModule reading transition keys (e.g. ``"observation"``,
            ``"action"``, ``("next", "observation")``) and writing ``out_key``.

    Keyword Args:
        out_key: where ``phi`` writes; must be under ``"next"``.
        feature_dim: ``D``; read from ``phi.feature_dim`` when not given.

    Examples:
        >>> from torchrl.envs import TransformedEnv
        >>> from torchrl.envs.utils import check_env_specs
        >>> from acsf_torchrl.envs import make_multigoal_reacher
        >>> from acsf_torchrl.modules import ReacherL2Features
        >>> env = TransformedEnv(make_multigoal_reacher(seed=0), FeatureTransform(ReacherL2Features()))
        >>> check_env_specs(env)
        >>> td = env.rollout(4)
        >>> td["next", "features"].shape
        torch.Size([4, 4])
        >>> td["next", "features"][:, 0]  # the constant feature of eq. 8
        tensor([1., 1., 1., 1.])
    """

    def __init__(
        self,
        phi: TensorDictModuleBase,
        *,
        out_key: NestedKey = keys.FEATURES,
        feature_dim: int | None = None,
    ) -> None:
        self._leaf_key = _strip_next(out_key)
        # TorchRL's out_keys are relative to the step's data; phi writes the full key.
        super().__init__(in_keys=list(phi.in_keys), out_keys=[self._leaf_key])
        self.out_key = out_key
        self.phi = phi
        self.feature_dim = _feature_dim(phi, feature_dim)

    def _phi(self, transition: TensorDictBase) -> torch.Tensor:
        features = self.phi(transition).get(self.out_key)
        expected = (*transition.batch_size, self.feature_dim)
        if tuple(features.shape) != expected:
            raise ValueError(
                f"phi wrote {self.out_key} with shape {tuple(features.shape)}: expected "
                f"{expected}, the batch {tuple(transition.batch_size)} and a last dimension of "
                f"{self.feature_dim}."
            )
        if features.dtype != torch.float32:  # the spec's dtype: a float64 phi breaks it
            raise TypeError(
                f"phi wrote {self.out_key} with dtype {features.dtype}: expected torch.float32, "
                "the features' spec (cast inside phi)."
            )
        return features

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        transition = tensordict.exclude("next")
        transition.set("next", next_tensordict.copy())
        with torch.no_grad():
            features = self._phi(transition)
        next_tensordict.set(self._leaf_key, features)
        return next_tensordict

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        zeros = torch.zeros(
            (*tensordict_reset.batch_size, self.feature_dim), device=tensordict_reset.device
        )
        tensordict_reset.set(self._leaf_key, zeros)
        return tensordict_reset

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict  # _step does the work: it needs the root tensordict too.

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict.set(self.out_key, self._phi(tensordict.copy()))
        return tensordict

    def transform_observation_spec(self, observation_spec: TensorSpec) -> TensorSpec:
        if not isinstance(observation_spec, Composite):
            raise TypeError(f"expected a Composite observation spec, got {type(observation_spec)}.")
        observation_spec[self._leaf_key] = Unbounded(
            shape=(*observation_spec.shape, self.feature_dim),
            dtype=torch.float32,
            device=observation_spec.device,
        )
        return observation_spec


class FeatureRewardTransform(Transform):
    """Replaces the reward by ``phi . w(goal)`` (the paper's sanity checks, Figure 2).

    Modelled on TorchRL's ``LineariseRewards``, with per-step weights: they come
    from a task-weight module applied to the step's ``"goal"`` (or any key it
    reads), or from a ``"task_weights"`` entry already in the step's data.
    Put it after a :class:`FeatureTransform`.

    Keyword Args:
        task_weights: a TensorDictModule writing ``task_weights_key`` (e.g.
            :class:`~acsf_torchrl.modules.ReacherL2TaskWeights`); ``None`` reads
            ``task_weights_key`` from the data instead.
        features_key: the features, relative to ``"next"``.
        task_weights_key: where the weights are written / read.
        reward_key: the reward to replace.

    Examples:
        >>> from torchrl.envs import Compose, TransformedEnv
        >>> from acsf_torchrl.envs import make_multigoal_reacher
        >>> from acsf_torchrl.modules import ReacherL2Features, ReacherL2TaskWeights
        >>> base = make_multigoal_reacher(seed=0)
        >>> env = TransformedEnv(base, Compose(
        ...     FeatureTransform(ReacherL2Features()),
        ...     FeatureRewardTransform(task_weights=ReacherL2TaskWeights()),
        ... ))
        >>> td = env.rollout(5)
        >>> finger, goal = td["next", "observation"][:, -2:], td["next", "goal"]
        >>> torch.allclose(td["next", "reward"].squeeze(-1), -((finger - goal) ** 2).sum(-1), atol=1e-6)
        True
    """

    def __init__(
        self,
        *,
        task_weights: TensorDictModuleBase | None = None,
        features_key: NestedKey = keys.FEATURES_LEAF,
        task_weights_key: NestedKey = keys.TASK_WEIGHTS,
        reward_key: NestedKey = keys.REWARD,
    ) -> None:
        in_keys = [features_key] + (
            list(task_weights.in_keys) if task_weights else [task_weights_key]
        )
        super().__init__(in_keys=in_keys, out_keys=[reward_key])
        self.task_weights = task_weights
        self.features_key = features_key
        self.task_weights_key = task_weights_key

    def _reward(self, step: TensorDictBase) -> torch.Tensor:
        features = step.get(self.features_key)
        if self.task_weights is not None:
            step = self.task_weights(step.copy())
        weights = step.get(self.task_weights_key, None)
        if weights is None:
            raise KeyError(
                f"no task weights under {self.task_weights_key!r}: pass task_weights= (a module "
                "mapping the goal to weights) or put the weights in the data."
            )
        if features.shape != weights.shape:
            raise ValueError(
                f"features {self.features_key!r} have shape {tuple(features.shape)} but task weights "
                f"{self.task_weights_key!r} have shape {tuple(weights.shape)}: they must match."
            )
        return (features * weights).sum(-1, keepdim=True)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        with torch.no_grad():
            next_tensordict.set(self.out_keys[0], self._reward(next_tensordict))
        return next_tensordict

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Offline: rewrites ``("next", reward_key)`` of a batch of transitions."""
        tensordict.get("next").set(self.out_keys[0], self._reward(tensordict.get("next")))
        return tensordict

    def transform_reward_spec(self, reward_spec: TensorSpec) -> TensorSpec:
        key = self.out_keys[0]
        if isinstance(reward_spec, Composite):
            spec = reward_spec[key]
            reward_spec[key] = Unbounded(shape=spec.shape, dtype=spec.dtype, device=spec.device)
            return reward_spec
        return Unbounded(
            shape=reward_spec.shape, dtype=reward_spec.dtype, device=reward_spec.device
        )


class GoalRelabel(Transform):
    """Replay-buffer transform: gives a fraction of each sampled batch another task's goal.

    Successor features make this exact: ``phi(s, a, s')`` does not depend on the goal and the
    SF target ``phi + gamma * psi(s', a' ~ pi(.|s', g'), g')`` holds for any goal ``g'``, so
    one transition trains psi and the actor for every task (the loss recomputes ``w(g')``).
    It is *not* right for a loss that reads the stored reward of the original goal (SAC):
    relabel with TorchRL's ``HERReplayBuffer`` and a reward function there.

    Args:
        goals: ``[K, goal_dim]`` goals to draw the new ones from (e.g. the train goals).

    Keyword Args:
        fraction: the expected fraction of each batch relabelled, in ``[0, 1]``.
        goal_key: the goal, replaced at the root and under ``"next"`` (where present).

    Examples:
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> goals = torch.tensor([[1.0, 1.0]])
        >>> rb = TensorDictReplayBuffer(
        ...     storage=LazyTensorStorage(8), batch_size=4, transform=GoalRelabel(goals, fraction=1.0)
        ... )
        >>> _ = rb.extend(TensorDict(goal=torch.zeros(8, 2), next={"goal": torch.zeros(8, 2)}, batch_size=[8]))
        >>> batch = rb.sample()
        >>> batch["goal"].tolist() == batch["next", "goal"].tolist() == [[1.0, 1.0]] * 4
        True
    """

    def __init__(
        self, goals: torch.Tensor, *, fraction: float = 0.5, goal_key: NestedKey = keys.GOAL
    ) -> None:
        goals = torch.as_tensor(goals, dtype=torch.float32)
        if goals.ndim != 2 or goals.shape[0] == 0:
            raise ValueError(
                f"goals must be a non-empty [K, goal_dim] tensor, got {tuple(goals.shape)}."
            )
        if not 0.0 <= fraction <= 1.0:
            raise ValueError(f"fraction must be in [0, 1], got {fraction}.")
        super().__init__(in_keys=[goal_key], out_keys=[goal_key])
        self.register_buffer("goals", goals)
        self.fraction, self.goal_key = float(fraction), goal_key

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        goal = tensordict.get(self.goal_key)
        if goal.shape[-1] != self.goals.shape[-1]:
            raise ValueError(
                f"{self.goal_key!r} has shape {tuple(goal.shape)} but the relabelling goals are "
                f"{tuple(self.goals.shape)}: the last dimensions must match."
            )
        lead = goal.shape[:-1]
        index = torch.randint(self.goals.shape[0], lead, device=goal.device)
        relabel = (torch.rand(lead, device=goal.device) < self.fraction).unsqueeze(-1)
        new = torch.where(relabel, self.goals.to(goal.device)[index], goal)
        tensordict.set(self.goal_key, new)
        if tensordict.get(("next", self.goal_key), None) is not None:
            tensordict.set(("next", self.goal_key), new)
        return tensordict

    _call = forward
