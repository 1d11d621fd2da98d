"""Transfer to new tasks: GPI over a policy library, zero-shot evaluation.

The task-weight inference it needs (eq. 9) lives in :mod:`acsf_torchrl.task_inference` and is
re-exported here.
"""

from __future__ import annotations

from acsf_torchrl.transfer.gpi import GPIPolicy, TwinSuccessorFeatures
from acsf_torchrl.transfer.task_inference import infer_goal, infer_task_weights
from acsf_torchrl.transfer.zero_shot import (
    FixedTaskWeights,
    collect_transitions,
    evaluate_episodes,
    zero_shot_transfer,
)

__all__ = [
    "FixedTaskWeights",
    "GPIPolicy",
    "TwinSuccessorFeatures",
    "collect_transitions",
    "evaluate_episodes",
    "infer_goal",
    "infer_task_weights",
    "zero_shot_transfer",
]
