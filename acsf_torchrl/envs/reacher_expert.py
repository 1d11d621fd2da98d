"""Scripted expert for the multi-goal reacher: inverse kinematics + PD control."""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey
from torch import nn

from acsf_torchrl import keys
from acsf_torchrl.envs.reacher import REACHER_ARM_LENGTHS

__all__ = ["ReacherExpert"]

_WRIST_LIMIT = 2.79  # 160 deg, reacher.xml


def _wrap(angle: torch.Tensor) -> torch.Tensor:
    return torch.atan2(torch.sin(angle), torch.cos(angle))


class _IKPD(nn.Module):
    def __init__(self, kp: float, kd: float) -> None:
        super().__init__()
        self.kp, self.kd = kp, kd

    def forward(self, observation: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        l1, l2 = REACHER_ARM_LENGTHS
        q = torch.atan2(observation[..., 2:4], observation[..., 0:2])  # (shoulder, wrist)
        qdot = observation[..., 4:6]
        x, y = goal[..., 0], goal[..., 1]
        cos_q2 = ((x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2)).clamp(-1.0, 1.0)
        # Two elbow solutions; take the one whose wrist angle is closest to the current one.
        q2 = torch.acos(cos_q2).clamp(max=_WRIST_LIMIT)
        q2 = torch.where((q2 - q[..., 1]).abs() <= (-q2 - q[..., 1]).abs(), q2, -q2)
        q1 = torch.atan2(y, x) - torch.atan2(l2 * torch.sin(q2), l1 + l2 * torch.cos(q2))
        # The shoulder turns freely (wrap the error); the wrist is limited (don't).
        error = torch.stack([_wrap(q1 - q[..., 0]), q2 - q[..., 1]], dim=-1)
        return (self.kp * error - self.kd * qdot).clamp(-1.0, 1.0)


class ReacherExpert(TensorDictModule):
    """Inverse-kinematics + PD expert for :class:`~acsf_torchrl.envs.MultiGoalReacherEnv`.

    Solves the two-link inverse kinematics for the goal in ``"goal"``, picks the
    elbow solution nearer the current wrist angle, and drives the joints there
    with a PD law on the observed angles and velocities. Works on any batch size.

    Keyword Args:
        kp: proportional gain (action units per radian).
        kd: derivative gain (action units per rad/s).
        observation_key: the observation's tensordict key.
        goal_key: the goal's tensordict key.
        action_key: where the action is written.

    Examples:
        >>> from acsf_torchrl.envs import make_multigoal_reacher, reacher_episode_success
        >>> env = make_multigoal_reacher("test", seed=0)
        >>> rollout = env.rollout(100, ReacherExpert())
        >>> bool(reacher_episode_success(rollout["next", "success"]))
        True
    """

    def __init__(
        self,
        *,
        kp: float = 3.0,
        kd: float = 0.1,
        observation_key: NestedKey = keys.OBSERVATION,
        goal_key: NestedKey = keys.GOAL,
        action_key: NestedKey = keys.ACTION,
    ) -> None:
        super().__init__(_IKPD(kp, kd), in_keys=[observation_key, goal_key], out_keys=[action_key])
