"""Actor-Critic Successor Features as TorchRL components.

Subpackages: :mod:`acsf_torchrl.envs` (environments, transforms, experts),
:mod:`acsf_torchrl.modules` (phi, w, psi, actor, feature scale, reward models),
:mod:`acsf_torchrl.objectives` (the SF-SAC loss, its update schedule, the reward-decomposition
loss), :mod:`acsf_torchrl.transfer` (GPI, zero-shot evaluation), :mod:`acsf_torchrl.data`
(offline datasets for learning phi / w), :mod:`acsf_torchrl.checkpoint` (checkpoint io).
Modules: :mod:`acsf_torchrl.task_inference` (eq. 9: task weights from rewards),
:mod:`acsf_torchrl.keys` (the tensordict key names). ``docs/layout.md`` draws who owns what.

The most used names are re-exported here. Importing the package does not import dm_control
or Meta-World: the names that need them (the env factories and experts) import their simulator
on first access.

Examples:
    >>> import acsf_torchrl
    >>> acsf_torchrl.SFSACLoss.__name__, acsf_torchrl.keys.FEATURES
    ('SFSACLoss', ('next', 'features'))
"""

from __future__ import annotations

from acsf_torchrl import keys
from acsf_torchrl._lazy import lazy_attributes
from acsf_torchrl.envs import FeatureRewardTransform, FeatureTransform, GoalTransform
from acsf_torchrl.modules import (
    FeatureNet,
    FeatureStandardizer,
    FixedTaskWeights,
    ReacherL2Features,
    ReacherL2TaskWeights,
    SuccessorFeatureNet,
    TaskWeightNet,
    make_actor,
    sampling_policy,
)
from acsf_torchrl.objectives import SFSACLoss, UpdateSchedule
from acsf_torchrl.transfer import GPIPolicy, infer_task_weights

__version__ = "0.1.0"

# The simulator-backed names resolve on first access, so that ``import acsf_torchrl`` does not
# import dm_control or Meta-World (see :mod:`acsf_torchrl.envs`).
_LAZY_ENVS = ("MetaWorldExpert", "ReacherExpert", "make_metaworld", "make_multigoal_reacher")
__getattr__, __dir__ = lazy_attributes(__name__, dict.fromkeys(_LAZY_ENVS, "acsf_torchrl.envs"))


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
    "sampling_policy",
]
