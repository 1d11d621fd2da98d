"""Split the goal out of an observation that carries it (Meta-World style).

Meta-World's goal-observable tasks end their 39-dim observation with the goal
position. ACSF wants the dynamics state and the task apart: ``phi`` sees the
state only, ``w`` sees the goal only. :class:`GoalTransform` moves the goal slice
of ``"observation"`` to ``"goal"``, optionally after a task one-hot.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Bounded, Composite, TensorSpec, Unbounded
from torchrl.envs.transforms import Transform

from acsf_torchrl import keys

__all__ = ["GoalTransform"]


class GoalTransform(Transform):
    """Moves the goal slice of the observation to its own key, after an optional task one-hot.

    On every reset and step (root and ``"next"``) it reads ``observation_key``,
    writes ``goal_key = cat([one_hot, observation[..., goal_slice]])`` and keeps
    only the remaining entries in ``observation_key``. The one-hot is either a
    fixed vector (``task_one_hot``), or read from ``task_key``: as a vector when
    ``num_tasks`` is ``None``, as an integer task index of shape ``[..., 1]``
    (one-hot encoded here) when ``num_tasks`` is given. ``task_key`` is left in place.

    Specs follow: the observation spec loses the goal entries (bounds are sliced
    when it is :class:`~torchrl.data.Bounded`), the goal spec is ``Bounded`` (one-hot
    in ``[0, 1]``, goal bounds from the observation's) or ``Unbounded`` when the
    observation is. Called directly (``forward``, e.g. on a replay-buffer sample of
    an untransformed env) it splits the root and, if present, ``"next"``.

    Keyword Args:
        observation_key: the observation that holds the goal; overwritten without it.
        goal_key: where the goal vector goes.
        goal_slice: position of the goal in the observation's last dim (default: last 3).
        task_one_hot: a fixed task vector put before the goal.
        task_key: a key holding the task one-hot (or index, with ``num_tasks``).
        num_tasks: number of tasks when ``task_key`` holds an integer index.

    Raises:
        ValueError: both ``task_one_hot`` and ``task_key`` given, ``num_tasks``
            without ``task_key``, or a slice that leaves no goal or no observation.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> t = GoalTransform(task_one_hot=torch.tensor([0.0, 1.0]))
        >>> td = TensorDict({"observation": torch.arange(6.0)})
        >>> td = t(td)
        >>> td["observation"], td["goal"]
        (tensor([0., 1., 2.]), tensor([0., 1., 3., 4., 5.]))

        With the task index read from the tensordict, on an env:

        >>> from torchrl.envs import TransformedEnv
        >>> from torchrl.envs.utils import check_env_specs
        >>> from torchrl.testing.mocking_classes import ContinuousActionVecMockEnv
        >>> t = GoalTransform(goal_slice=slice(0, 2), task_key="task_id", num_tasks=3)
        >>> t(TensorDict({"observation": torch.arange(4.0), "task_id": torch.tensor([2])}))["goal"]
        tensor([0., 0., 1., 0., 1.])
        >>> env = TransformedEnv(ContinuousActionVecMockEnv(), GoalTransform())
        >>> env.observation_spec["observation"].shape, env.observation_spec["goal"].shape
        (torch.Size([4]), torch.Size([3]))
        >>> check_env_specs(env)  # doctest: +ELLIPSIS
        ...
    """

    def __init__(
        self,
        *,
        observation_key: NestedKey = keys.OBSERVATION,
        goal_key: NestedKey = keys.GOAL,
        goal_slice: slice = slice(-3, None),
        task_one_hot: torch.Tensor | Sequence[float] | None = None,
        task_key: NestedKey | None = None,
        num_tasks: int | None = None,
    ) -> None:
        if task_one_hot is not None and task_key is not None:
            raise ValueError("give either task_one_hot or task_key, not both.")
        if num_tasks is not None and (task_key is None or num_tasks < 1):
            raise ValueError(f"num_tasks={num_tasks} needs a task_key and must be >= 1.")
        in_keys = [observation_key] if task_key is None else [observation_key, task_key]
        super().__init__(in_keys=in_keys, out_keys=[observation_key, goal_key])
        self.observation_key = observation_key
        self.goal_key = goal_key
        self.goal_slice = goal_slice
        self.task_key = task_key
        self.num_tasks = num_tasks
        if task_one_hot is not None:
            task_one_hot = torch.as_tensor(task_one_hot, dtype=torch.get_default_dtype())
            if task_one_hot.ndim != 1:
                raise ValueError(
                    f"task_one_hot must be 1-D, got shape {tuple(task_one_hot.shape)}."
                )
            self.register_buffer("task_one_hot", task_one_hot)
        else:
            self.task_one_hot = None

    def _split_indices(self, obs_dim: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Goal indices and kept (observation) indices in a last dim of size ``obs_dim``."""
        index = torch.arange(obs_dim)
        goal = index[self.goal_slice]
        keep = torch.ones(obs_dim, dtype=torch.bool)
        keep[goal] = False
        if goal.numel() == 0 or not keep.any():
            raise ValueError(
                f"goal_slice={self.goal_slice} on an observation of size {obs_dim} must leave "
                "a non-empty goal and a non-empty observation."
            )
        return goal, index[keep]

    def _one_hot_dim(self, task_spec: TensorSpec | None) -> int:
        if self.task_one_hot is not None:
            return self.task_one_hot.numel()
        if self.task_key is None:
            return 0
        if self.num_tasks is not None:
            return self.num_tasks
        if task_spec is None:
            raise KeyError(f"{type(self).__name__}: task_key {self.task_key!r} has no spec.")
        return task_spec.shape[-1]

    def _task_vector(self, tensordict: TensorDictBase, like: torch.Tensor) -> torch.Tensor | None:
        """The one-hot part of the goal, shaped ``[*batch, n]`` with ``like``'s dtype."""
        if self.task_one_hot is not None:
            vec = self.task_one_hot.to(device=like.device, dtype=like.dtype)
            return vec.expand(*like.shape[:-1], vec.numel())
        if self.task_key is None:
            return None
        task = tensordict.get(self.task_key)
        if self.num_tasks is not None:
            task = torch.nn.functional.one_hot(task.long().squeeze(-1), self.num_tasks)
        return task.to(device=like.device, dtype=like.dtype)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        obs = next_tensordict.get(self.observation_key, None)
        if obs is None:
            if self.missing_tolerance:
                return next_tensordict
            raise KeyError(f"{self}: {self.observation_key!r} not found in {next_tensordict}.")
        goal_idx, keep_idx = self._split_indices(obs.shape[-1])
        goal = obs[..., goal_idx.to(obs.device)]
        task = self._task_vector(next_tensordict, goal)
        if task is not None:
            goal = torch.cat([task, goal], dim=-1)
        next_tensordict.set(self.goal_key, goal)
        next_tensordict.set(self.observation_key, obs[..., keep_idx.to(obs.device)])
        return next_tensordict

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        return self._call(tensordict_reset)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        self._call(tensordict)
        next_td = tensordict.get("next", None)
        if isinstance(next_td, TensorDictBase):
            tensordict.set("next", self._call(next_td))
        return tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        obs_spec = observation_spec[self.observation_key]
        goal_idx, keep_idx = self._split_indices(obs_spec.shape[-1])
        task_spec = None
        if self.task_key is not None and self.num_tasks is None:
            task_spec = observation_spec.get(self.task_key, None)
        n_task = self._one_hot_dim(task_spec)
        batch = obs_spec.shape[:-1]
        common = {"device": obs_spec.device, "dtype": obs_spec.dtype}
        if isinstance(obs_spec, Bounded):
            low, high = obs_spec.space.low, obs_spec.space.high
            one_low = torch.zeros(*batch, n_task, device=low.device, dtype=low.dtype)
            new_obs = Bounded(low=low[..., keep_idx], high=high[..., keep_idx], **common)
            new_goal = Bounded(
                low=torch.cat([one_low, low[..., goal_idx]], -1),
                high=torch.cat([one_low + 1, high[..., goal_idx]], -1),
                **common,
            )
        else:
            new_obs = Unbounded(shape=(*batch, keep_idx.numel()), **common)
            new_goal = Unbounded(shape=(*batch, n_task + goal_idx.numel()), **common)
        observation_spec[self.observation_key] = new_obs
        observation_spec[self.goal_key] = new_goal
        return observation_spec
