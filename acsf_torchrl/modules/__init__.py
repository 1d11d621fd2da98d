"""TensorDictModules: phi, w, psi (its baseline and head), the actor builder, hand-crafted reacher phi / w, feature scale, reward models."""

from __future__ import annotations

from acsf_torchrl.modules.actor import (
    GaussianHead,
    SamplingPolicy,
    actor_rsample_log_prob,
    make_actor,
    sampling_policy,
)
from acsf_torchrl.modules.feature_scaling import FeatureStandardizer
from acsf_torchrl.modules.fixed_task_weights import FixedTaskWeights
from acsf_torchrl.modules.input_mlp import InputMLP, calibrate_inputs
from acsf_torchrl.modules.networks import FeatureNet, SuccessorFeatureNet, TaskWeightNet
from acsf_torchrl.modules.psi_baseline import BaselinedMLP, SuccessorBaseline, state_features
from acsf_torchrl.modules.psi_head import PSI_HEADS, GoalCentredHead, QAlignedHead
from acsf_torchrl.modules.reacher_features import (
    REACHER_L2_DIM,
    ReacherL2Features,
    ReacherL2TaskWeights,
)
from acsf_torchrl.modules.residual import ResidualFeatures, ResidualTaskWeights
from acsf_torchrl.modules.reward_models import JointRewardMLP, LinearReward, MultiHeadReward
from acsf_torchrl.modules.tanh_normal import LazyTanhNormal
from acsf_torchrl.modules.twins import stacked_forward

__all__ = [
    "PSI_HEADS",
    "REACHER_L2_DIM",
    "BaselinedMLP",
    "FeatureNet",
    "FeatureStandardizer",
    "FixedTaskWeights",
    "GaussianHead",
    "GoalCentredHead",
    "InputMLP",
    "JointRewardMLP",
    "LazyTanhNormal",
    "LinearReward",
    "MultiHeadReward",
    "QAlignedHead",
    "ReacherL2Features",
    "ReacherL2TaskWeights",
    "ResidualFeatures",
    "ResidualTaskWeights",
    "SamplingPolicy",
    "SuccessorBaseline",
    "SuccessorFeatureNet",
    "TaskWeightNet",
    "actor_rsample_log_prob",
    "calibrate_inputs",
    "make_actor",
    "sampling_policy",
    "stacked_forward",
    "state_features",
]
