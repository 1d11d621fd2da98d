"""Actor-Critic Successor Features as TorchRL components.

Subpackages: :mod:`acsf_torchrl.envs` (environments, transforms, experts),
:mod:`acsf_torchrl.modules` (phi, w, psi, actor, feature scale), :mod:`acsf_torchrl.objectives`
(the SF-SAC loss, reward decomposition), :mod:`acsf_torchrl.transfer` (eq. 9, GPI),
:mod:`acsf_torchrl.utils` (checkpoint io);
key names in :mod:`acsf_torchrl.keys`. The most used names are re-exported here.

Examples:
    >>> import acsf_torchrl
    >>> acsf_torchrl.SFSACLoss.__name__, acsf_torchrl.keys.FEATURES
    ('SFSACLoss', ('next', 'features'))
"""

from __future__ import annotations

from acsf_torchrl import keys
from acsf_torchrl.envs import (
    FeatureRewardTransform,
    FeatureTransform,
    GoalTransform,
    MetaWorldExpert,
    ReacherExpert,
    make_metaworld,
    make_multigoal_reacher,
)
from acsf_torchrl.modules import (
    FeatureNet,
    FeatureStandardizer,
    FixedTaskWeights,
    ReacherL2Features,
    ReacherL2TaskWeights,
    SuccessorFeatureNet,
    TaskWeightNet,
    make_actor,
)
from acsf_torchrl.objectives import SFSACLoss, UpdateSchedule
from acsf_torchrl.transfer import GPIPolicy, infer_task_weights

__version__ = "0.1.0"

__all__ = [
    "FeatureNet",
    "FeatureRewardTransform",
    "FeatureStandardizer",
    "FeatureTransform",
    "FixedTaskWeights",
    "GPIPolicy",
    "GoalTransform",
    "MetaWorldExpert",
    "ReacherExpert",
    "ReacherL2Features",
    "ReacherL2TaskWeights",
    "SFSACLoss",
    "SuccessorFeatureNet",
    "TaskWeightNet",
    "UpdateSchedule",
    "infer_task_weights",
    "keys",
    "make_actor",
    "make_metaworld",
    "make_multigoal_reacher",
]
