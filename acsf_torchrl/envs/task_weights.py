"""Task weights ``w`` drawn per episode, so one agent learns ``psi(s, a, w)`` for many tasks."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torch import Tensor
from torchrl.data import Composite, TensorSpec, Unbounded
from torchrl.envs import Transform

from acsf_torchrl import keys

__all__ = ["TaskWeightsTransform"]


class TaskWeightsTransform(Transform):
    """Draws ``w`` on every reset from a set of task weights and carries it through the episode.

    ``w`` is an observation entry (``"task_weights"``, ``[*B, D]``), at the root and under
    ``"next"``, so an actor ``pi(a | s, w)`` and a critic ``psi(s, a, w)`` can read it as they
    would read a goal (``make_actor(obs_dim, D, goal_key="task_weights")``,
    ``SuccessorFeatureNet(obs_dim, act_dim, D, D, goal_key="task_weights")``), and
    :class:`~acsf_torchrl.objectives.SFSACLoss` reads it from the batch. Followed by a
    :class:`~acsf_torchrl.envs.FeatureRewardTransform` (with no ``task_weights`` module: it
    reads this entry) the reward becomes ``phi . w``. Trained this way, psi generalises over
    ``w``: a new task is a new ``w`` fed to the same actor and psi, zero-shot, and
    :class:`~acsf_torchrl.transfer.GPIPolicy` can improve on it over the trained set
    (``goal_key="task_weights"``, the set as its ``goals``). Successor features make replaying
    a transition under another ``w`` exact: :class:`~acsf_torchrl.envs.GoalRelabel` with the
    same set and ``goal_key="task_weights"`` does it.

    With a batched env, a partial reset (a ``"_reset"`` mask) draws new weights only where
    the mask is set.

    Args:
        weights: ``[K, D]`` task weights (a tensor or nested lists, e.g. from a config),
            drawn uniformly; change them with :meth:`set_weights`.

    Keyword Args:
        out_key: where ``w`` is written.
        generator: a ``torch.Generator`` for the draws (default: torch's global one).

    Examples:
        >>> import torch
        >>> from torchrl.envs import Compose, GymEnv, TransformedEnv
        >>> from torchrl.envs.gym_like import default_info_dict_reader
        >>> from torchrl.envs.utils import check_env_specs
        >>> from acsf_torchrl.envs import FeatureRewardTransform, RewardTermsTransform
        >>> terms = ["reward_forward", "reward_ctrl"]
        >>> base = GymEnv("HalfCheetah-v5").set_info_dict_reader(default_info_dict_reader(terms))
        >>> env = TransformedEnv(base, Compose(
        ...     RewardTermsTransform(terms),
        ...     TaskWeightsTransform([[1.0, 1.0], [-1.0, 1.0]]),  # run forwards or backwards
        ...     FeatureRewardTransform(),                          # r = phi . w
        ... ))
        >>> check_env_specs(env, seed=0)
        >>> td = env.rollout(4)
        >>> bool((td["task_weights"] == td["task_weights"][0]).all())  # one w per episode
        True
        >>> r = (td["next", "features"] * td["next", "task_weights"]).sum(-1, keepdim=True)
        >>> torch.allclose(td["next", "reward"], r)
        True
    """

    def __init__(
        self,
        weights: Tensor | Sequence[Sequence[float]],
        *,
        out_key: NestedKey = keys.TASK_WEIGHTS,
        generator: torch.Generator | None = None,
    ) -> None:
        super().__init__(in_keys=[], out_keys=[out_key])
        self.out_key, self.generator = out_key, generator
        self.register_buffer("weights", self._checked(weights))

    @staticmethod
    def _checked(weights: Tensor | Sequence[Sequence[float]]) -> Tensor:
        weights = torch.as_tensor(weights, dtype=torch.float32)
        if weights.ndim != 2 or 0 in weights.shape:
            raise ValueError(
                f"weights must be a non-empty [K, D], got shape {tuple(weights.shape)}."
            )
        if not torch.isfinite(weights).all():
            raise ValueError(f"weights must be finite, got {weights.tolist()}.")
        return weights

    def set_weights(self, weights: Tensor | Sequence[Sequence[float]]) -> None:
        """Draws from ``weights`` from the next reset on (``D`` must not change)."""
        weights = self._checked(weights)
        if weights.shape[-1] != self.weights.shape[-1]:
            raise ValueError(
                f"weights have D = {weights.shape[-1]}, the transform's spec D = "
                f"{self.weights.shape[-1]}."
            )
        self.weights = weights.to(self.weights.device)

    def _draw(self, batch: torch.Size) -> Tensor:
        device = self.weights.device if self.generator is None else self.generator.device
        index = torch.randint(self.weights.shape[0], batch, generator=self.generator, device=device)
        return self.weights[index.to(self.weights.device)]

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        w = self._draw(tensordict_reset.batch_size)
        mask = None if tensordict is None else tensordict.get("_reset", None)
        old = None if tensordict is None else tensordict.get(self.out_key, None)
        if mask is not None and old is not None:  # a partial reset keeps the other envs' w
            mask = mask.reshape(*tensordict_reset.batch_size, 1)
            w = torch.where(mask, w, old.to(w.device))
        device = tensordict_reset.device
        tensordict_reset.set(self.out_key, w if device is None else w.to(device))
        return tensordict_reset

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        next_tensordict.set(self.out_key, tensordict.get(self.out_key))  # w stays for the episode
        return next_tensordict

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict  # _step does the work: it needs the root's w

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        raise NotImplementedError(
            "TaskWeightsTransform draws w in an env; to give replayed transitions other "
            "weights use GoalRelabel(weights, goal_key='task_weights')."
        )

    def transform_observation_spec(self, observation_spec: TensorSpec) -> TensorSpec:
        if not isinstance(observation_spec, Composite):
            raise TypeError(f"expected a Composite observation spec, got {type(observation_spec)}.")
        observation_spec[self.out_key] = Unbounded(
            shape=(*observation_spec.shape, self.weights.shape[-1]),
            dtype=torch.float32,
            device=observation_spec.device,
        )
        return observation_spec
