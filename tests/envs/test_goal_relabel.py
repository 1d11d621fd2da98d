"""Tests for acsf_torchrl.envs.GoalRelabel: other tasks' goals on replayed transitions."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from acsf_torchrl import keys
from acsf_torchrl.envs import GoalRelabel

GOALS = torch.tensor([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])


def _batch(n: int = 4000, next_goal: bool = True) -> TensorDict:
    td = TensorDict({keys.GOAL: torch.full((n, 2), 5.0), keys.OBSERVATION: torch.randn(n, 3)}, [n])
    if next_goal:
        td.set(("next", keys.GOAL), torch.full((n, 2), 5.0))
    return td


@pytest.mark.parametrize("fraction", [0.0, 0.3, 1.0])
def test_fraction_relabelled_from_the_goal_set(fraction: float) -> None:
    torch.manual_seed(0)
    before = _batch()
    batch = GoalRelabel(GOALS, fraction=fraction)(before.clone())
    goal = batch.get(keys.GOAL)
    relabelled = (goal != 5.0).all(-1)
    assert relabelled.float().mean().item() == pytest.approx(fraction, abs=0.03)
    # every new goal is one of the set, and every goal of the set occurs
    new = goal[relabelled]
    assert (torch.cdist(new, GOALS).min(-1).values == 0).all()
    if fraction:
        assert len({tuple(g) for g in new.tolist()}) == len(GOALS)
    # the task does not change within a transition
    assert torch.equal(batch.get(("next", keys.GOAL)), goal)
    assert torch.equal(batch.get(keys.OBSERVATION), before.get(keys.OBSERVATION))


def test_no_next_goal_is_fine_and_replay_buffer_applies_it_on_sample() -> None:
    torch.manual_seed(0)
    out = GoalRelabel(GOALS, fraction=1.0)(_batch(10, next_goal=False))
    assert ("next", keys.GOAL) not in out.keys(True)
    rb = TensorDictReplayBuffer(
        storage=LazyTensorStorage(100), batch_size=16, transform=GoalRelabel(GOALS, fraction=1.0)
    )
    rb.extend(_batch(100))
    assert (rb.sample().get(keys.GOAL) != 5.0).all()
    assert (rb.storage[:100].get(keys.GOAL) == 5.0).all()  # the stored data stays as collected


@pytest.mark.parametrize(
    ("goals", "fraction", "match"),
    [
        (torch.zeros(0, 2), 0.5, r"non-empty \[K, goal_dim\].*\(0, 2\)"),
        (torch.zeros(3), 0.5, r"\(3,\)"),
        (GOALS, 1.5, r"fraction must be in \[0, 1\], got 1.5"),
    ],
)
def test_bad_arguments(goals: torch.Tensor, fraction: float, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        GoalRelabel(goals, fraction=fraction)


def test_goal_of_another_size_is_named() -> None:
    with pytest.raises(ValueError, match=r"'goal' has shape \(4, 3\).*\(3, 2\)"):
        GoalRelabel(GOALS)(TensorDict({keys.GOAL: torch.zeros(4, 3)}, [4]))
