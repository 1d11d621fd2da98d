"""Inferring a new task's weights ``w`` from a few rewarded transitions (paper eq. 9).

The equation lives in :mod:`acsf_torchrl.task_inference`, its one home; this module
re-exports the two functions transfer uses, so that imports from here keep working.

Examples:
    >>> import acsf_torchrl.task_inference
    >>> infer_task_weights is acsf_torchrl.task_inference.infer_task_weights
    True
"""

from __future__ import annotations

from acsf_torchrl.task_inference import infer_goal, infer_task_weights

__all__ = ["infer_goal", "infer_task_weights"]
