"""Environments, transforms and scripted experts.

The transforms import eagerly; the environments and experts import lazily, on first access,
because they need dm_control (the reacher) or Meta-World, which are heavy to import and
optional for a user who brings their own TorchRL env. Every name listed in ``__all__``
stays importable from here as before.

Examples:
    >>> import sys
    >>> from acsf_torchrl.envs import FeatureTransform  # no simulator is imported for this
    >>> from acsf_torchrl.envs import REACHER_TRAIN_GOALS  # this one imports dm_control
    >>> REACHER_TRAIN_GOALS.shape, "dm_control" in sys.modules
    (torch.Size([8, 2]), True)
"""

from __future__ import annotations

import os

# Headless by default: nothing here renders, and CI has no display.
os.environ.setdefault("MUJOCO_GL", "disable")

from acsf_torchrl._lazy import lazy_attributes
from acsf_torchrl.envs.episode_rng import EpisodeRNGTransform
from acsf_torchrl.envs.goal_transform import GoalTransform
from acsf_torchrl.envs.reward_terms import RewardTermsTransform
from acsf_torchrl.envs.task_weights import TaskWeightsTransform
from acsf_torchrl.envs.transforms import FeatureRewardTransform, FeatureTransform, GoalRelabel

# name -> the submodule that defines it, imported on first access (PEP 562).
_LAZY = {
    **dict.fromkeys(
        [
            "METAWORLD_GOAL_DIM",
            "METAWORLD_OBS_DIM",
            "METAWORLD_TASKS",
            "MetaWorldMultiTaskEnv",
            "make_metaworld",
        ],
        "metaworld",
    ),
    **dict.fromkeys(["METAWORLD_EXPERT_POLICIES", "MetaWorldExpert"], "metaworld_experts"),
    **dict.fromkeys(
        [
            "REACHER_MAX_GOAL_RADIUS",
            "REACHER_MIN_GOAL_RADIUS",
            "REACHER_SUCCESS_RADIUS",
            "REACHER_TEST_GOALS",
            "REACHER_TRAIN_GOALS",
            "MultiGoalReacherEnv",
            "make_multigoal_reacher",
            "reacher_annulus_goals",
            "reacher_episode_success",
            "reacher_final_distance",
            "reacher_goal_reward",
            "reacher_rollout_success",
        ],
        "reacher",
    ),
    "ReacherExpert": "reacher_expert",
}


__getattr__, __dir__ = lazy_attributes(__name__, {n: f"{__name__}.{m}" for n, m in _LAZY.items()})


__all__ = [
    "METAWORLD_EXPERT_POLICIES",
    "METAWORLD_GOAL_DIM",
    "METAWORLD_OBS_DIM",
    "METAWORLD_TASKS",
    "REACHER_MAX_GOAL_RADIUS",
    "REACHER_MIN_GOAL_RADIUS",
    "REACHER_SUCCESS_RADIUS",
    "REACHER_TEST_GOALS",
    "REACHER_TRAIN_GOALS",
    "EpisodeRNGTransform",
    "FeatureRewardTransform",
    "FeatureTransform",
    "GoalRelabel",
    "GoalTransform",
    "MetaWorldExpert",
    "MetaWorldMultiTaskEnv",
    "MultiGoalReacherEnv",
    "ReacherExpert",
    "RewardTermsTransform",
    "TaskWeightsTransform",
    "make_metaworld",
    "make_multigoal_reacher",
    "reacher_annulus_goals",
    "reacher_episode_success",
    "reacher_final_distance",
    "reacher_goal_reward",
    "reacher_rollout_success",
]
