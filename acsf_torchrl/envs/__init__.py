"""Environments, transforms and scripted experts."""

from __future__ import annotations

import os

# Headless by default: nothing here renders, and CI has no display.
os.environ.setdefault("MUJOCO_GL", "disable")

from acsf_torchrl.envs.goal_transform import GoalTransform
from acsf_torchrl.envs.metaworld import (
    METAWORLD_GOAL_DIM,
    METAWORLD_OBS_DIM,
    METAWORLD_TASKS,
    MetaWorldMultiTaskEnv,
    make_metaworld,
)
from acsf_torchrl.envs.metaworld_experts import METAWORLD_EXPERT_POLICIES, MetaWorldExpert
from acsf_torchrl.envs.reacher import (
    REACHER_MAX_GOAL_RADIUS,
    REACHER_MIN_GOAL_RADIUS,
    REACHER_SUCCESS_RADIUS,
    REACHER_TEST_GOALS,
    REACHER_TRAIN_GOALS,
    MultiGoalReacherEnv,
    make_multigoal_reacher,
    reacher_episode_success,
)
from acsf_torchrl.envs.reacher_expert import ReacherExpert
from acsf_torchrl.envs.reward_terms import RewardTermsTransform
from acsf_torchrl.envs.task_weights import TaskWeightsTransform
from acsf_torchrl.envs.transforms import FeatureRewardTransform, FeatureTransform, GoalRelabel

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
    "reacher_episode_success",
]
