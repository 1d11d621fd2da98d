"""Losses: SF-SAC, SAC with batched twin critics, the update schedule, eq. 11's decomposition.

Also re-exported here, where they were first published: the reward models (now in
:mod:`acsf_torchrl.modules`), the eq. 9 functions (in :mod:`acsf_torchrl.task_inference`)
and the phi / w checkpoint functions (in :mod:`acsf_torchrl.checkpoint`).
"""

from __future__ import annotations

from acsf_torchrl.checkpoint.features import load_decomposition, save_decomposition
from acsf_torchrl.modules.reward_models import JointRewardMLP, LinearReward, MultiHeadReward
from acsf_torchrl.objectives.batched_sac import BatchedSACLoss
from acsf_torchrl.objectives.decomposition import (
    DecompositionLoss,
    fit_task_weights,
    reward_metrics,
    solve_task_weights,
)
from acsf_torchrl.objectives.schedule import UpdateSchedule
from acsf_torchrl.objectives.sfsac import SFSACLoss

__all__ = [
    "BatchedSACLoss",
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
