"""TensorDictModules: phi, w, psi, the actor builder, hand-crafted reacher phi / w."""

from __future__ import annotations

from acsf_torchrl.modules.reacher_features import (
    REACHER_L2_DIM,
    ReacherL2Features,
    ReacherL2TaskWeights,
)

__all__ = [
    "REACHER_L2_DIM",
    "ReacherL2Features",
    "ReacherL2TaskWeights",
]
