"""Losses: the SF-SAC loss and its update schedule."""

from __future__ import annotations

from acsf_torchrl.objectives.schedule import UpdateSchedule
from acsf_torchrl.objectives.sfsac import SFSACLoss

__all__ = [
    "SFSACLoss",
    "UpdateSchedule",
]
