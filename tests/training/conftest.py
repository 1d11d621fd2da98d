"""Sizes of a tiny agent, shared by the tests of the agent factory and of run checkpoints."""

from __future__ import annotations

import pytest
import torch


@pytest.fixture
def agent_sizes() -> dict:
    """``make_agent_and_loss``'s keyword arguments, but the agent and the action spec."""
    return dict(
        observation_dim=8,
        goal_dim=2,
        feature_dim=4,
        task_weights=None,
        train_task_weights=False,
        num_cells=[16, 16],
        twin_rule="feature_mean",
        entropy_in="separate",
        alpha_init=0.05,
        gamma=0.99,
        device=torch.device("cpu"),
    )
