"""Losses: the SF-SAC loss and its update schedule."""

from __future__ import annotations

from acsf_torchrl.objectives.decomposition import (
    DecompositionLoss,
    fit_task_weights,
    reward_metrics,
    solve_task_weights,
)
from acsf_torchrl.objectives.feature_checkpoint import load_decomposition, save_decomposition
from acsf_torchrl.objectives.reward_models import JointRewardMLP, LinearReward, MultiHeadReward
from acsf_torchrl.objectives.schedule import UpdateSchedule
from acsf_torchrl.objectives.sfsac import SFSACLoss

__all__ = [
    "DecompositionLoss",
    "JointRewardMLP",
    "LinearReward",
    "MultiHeadReward",
    "SFSACLoss",
    "UpdateSchedule",
    "fit_task_weights",
    "load_decomposition",
    "reward_metrics",
    "save_decomposition",
    "solve_task_weights",
]
