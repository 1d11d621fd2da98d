"""Sizes of a tiny agent, shared by the tests of the agent factory and of run checkpoints."""

from __future__ import annotations

import pytest


@pytest.fixture
def agent_sizes() -> dict:
    """``make_agent_and_loss``'s sizes of a tiny agent (its defaults for the rest)."""
    return dict(observation_dim=8, goal_dim=2, feature_dim=4, num_cells=[16, 16])
