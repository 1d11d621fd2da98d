"""Meta-World's scripted policies as a TorchRL policy for :func:`make_metaworld` envs."""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
import torch
from metaworld.policies import (
    SawyerDoorCloseV3Policy,
    SawyerReachV3Policy,
    SawyerReachWallV3Policy,
)
from metaworld.policies.policy import Policy
from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey
from torch import nn

from acsf_torchrl import keys
from acsf_torchrl.envs.metaworld import METAWORLD_GOAL_DIM, _check_tasks

__all__ = ["METAWORLD_EXPERT_POLICIES", "MetaWorldExpert"]

#: The scripted policy Meta-World ships for each task in :data:`METAWORLD_TASKS`.
METAWORLD_EXPERT_POLICIES: dict[str, type[Policy]] = {
    "reach-v3": SawyerReachV3Policy,
    "door-close-v3": SawyerDoorCloseV3Policy,
    "reach-wall-v3": SawyerReachWallV3Policy,
}


class _ScriptedPolicies(nn.Module):
    """``(observation, goal) -> action`` by the scripted policy of the task in the goal's one-hot."""

    def __init__(self, tasks: tuple[str, ...]) -> None:
        super().__init__()
        self.tasks = tasks
        self.policies = [METAWORLD_EXPERT_POLICIES[name]() for name in tasks]

    def forward(self, observation: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        n = len(self.tasks)
        if goal.shape[-1] != n + METAWORLD_GOAL_DIM:
            raise ValueError(
                f"goal has {goal.shape[-1]} entries, expected a {n}-task one-hot plus "
                f"{METAWORLD_GOAL_DIM} goal coordinates ({n + METAWORLD_GOAL_DIM})."
            )
        batch = observation.shape[:-1]
        # Meta-World's policies parse the full observation: put the goal xyz back at the end.
        full = torch.cat([observation, goal[..., n:]], dim=-1)
        full = full.reshape(-1, full.shape[-1])
        task = goal[..., :n].argmax(dim=-1).reshape(-1)
        full_np = full.detach().cpu().to(torch.float64).numpy()
        actions = np.empty((full_np.shape[0], 4), dtype=np.float32)
        with warnings.catch_warnings():  # "Constant(s) may be too high": they clip, as the env does
            warnings.simplefilter("ignore", UserWarning)
            for i, (obs, t) in enumerate(zip(full_np, task.tolist(), strict=True)):
                actions[i] = self.policies[t].get_action(obs.copy())
        action = torch.as_tensor(actions, device=observation.device).clamp(-1.0, 1.0)
        return action.to(observation.dtype).reshape(*batch, 4)


class MetaWorldExpert(TensorDictModule):
    """Meta-World's scripted experts (``metaworld.policies``) as a TorchRL policy.

    Reads ``"observation"`` (the 36-dim observation of :func:`make_metaworld`,
    goal removed) and ``"goal"`` (task one-hot over ``tasks`` then goal xyz), picks
    each row's task by the one-hot's argmax, rebuilds Meta-World's full 39-dim
    observation as ``cat([observation, goal_xyz])`` (exactly the observation the
    env split) and writes Meta-World's scripted action, clipped to ``[-1, 1]``, to
    ``"action"``. Works on batch sizes ``[]`` and ``[*B]``. The policies are
    numpy code: the module has no parameters and runs row by row on the CPU.

    Args:
        tasks: the env's task names, in the env's order (they define the one-hot).

    Keyword Args:
        observation_key: the observation's tensordict key.
        goal_key: the goal's tensordict key.
        action_key: where the action is written.

    Examples:
        >>> from acsf_torchrl.envs.metaworld import make_metaworld
        >>> env = make_metaworld(("reach-v3",), seed=0, max_episode_steps=100)
        >>> rollout = env.rollout(100, MetaWorldExpert(("reach-v3",)))
        >>> bool(rollout["next", "success"][-1])
        True
    """

    def __init__(
        self,
        tasks: Sequence[str] = ("reach-v3", "door-close-v3"),
        *,
        observation_key: NestedKey = keys.OBSERVATION,
        goal_key: NestedKey = keys.GOAL,
        action_key: NestedKey = keys.ACTION,
    ) -> None:
        super().__init__(
            _ScriptedPolicies(_check_tasks(tasks)),
            in_keys=[observation_key, goal_key],
            out_keys=[action_key],
        )
