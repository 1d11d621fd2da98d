"""Tests for acsf_torchrl.modules.actor."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import ProbabilisticActor, TanhNormal

from acsf_torchrl import keys
from acsf_torchrl.modules import make_actor

OBS, GOAL, B = 3, 2, 64


def _batch() -> TensorDict:
    torch.manual_seed(0)
    return TensorDict(
        {keys.OBSERVATION: torch.randn(B, OBS), keys.GOAL: torch.randn(B, GOAL)}, batch_size=[B]
    )


class TestMakeActor:
    def test_tanh_normal_over_observation_and_goal(self) -> None:
        actor = make_actor(OBS, GOAL, action_dim=2, num_cells=(8,))
        assert isinstance(actor, ProbabilisticActor)
        assert actor.in_keys == [keys.OBSERVATION, keys.GOAL]
        assert isinstance(actor.get_dist(_batch()), TanhNormal)
        td = actor(_batch())
        assert td[keys.ACTION].shape == (B, 2)
        assert td[keys.SAMPLE_LOG_PROB].shape == (B,)
        assert actor.spec[keys.ACTION].shape == (2,)

    def test_bounds_from_action_spec(self) -> None:
        spec = Bounded(low=torch.tensor([-2.0, 0.0]), high=torch.tensor([2.0, 0.5]), shape=(2,))
        actor = make_actor(OBS, GOAL, action_spec=spec, num_cells=(8,))
        with set_exploration_type(ExplorationType.RANDOM):
            action = actor(_batch())[keys.ACTION]
        assert bool(spec.is_in(action))
        assert action[:, 0].abs().max() > 1.0  # uses the spec's range, not [-1, 1]

    def test_low_high_without_spec(self) -> None:
        actor = make_actor(OBS, GOAL, action_dim=1, low=3.0, high=4.0, num_cells=(8,))
        action = actor(_batch())[keys.ACTION]
        assert bool(((action >= 3.0) & (action <= 4.0)).all())

    def test_reparameterised_sample_carries_gradient(self) -> None:
        actor = make_actor(OBS, GOAL, action_dim=2, num_cells=(8,))
        dist = actor.get_dist(_batch())
        dist.rsample().sum().backward()
        assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in actor.parameters())

    def test_needs_spec_or_dim(self) -> None:
        with pytest.raises(ValueError, match="action_dim"):
            make_actor(OBS, GOAL)

    def test_key_overrides(self) -> None:
        actor = make_actor(
            OBS,
            GOAL,
            action_dim=2,
            num_cells=(8,),
            observation_key="s",
            goal_key="g",
            action_key="a",
        )
        td = TensorDict({"s": torch.randn(B, OBS), "g": torch.randn(B, GOAL)}, batch_size=[B])
        assert actor(td)["a"].shape == (B, 2)


class TestMakeActorGoalFree:
    def test_reads_the_observation_only(self) -> None:
        actor = make_actor(OBS, 0, action_dim=2, num_cells=(8,))
        assert actor.in_keys == [keys.OBSERVATION]
        td = actor(_batch().exclude(keys.GOAL))
        assert td[keys.ACTION].shape == (B, 2)
        with pytest.raises(ValueError, match="goal_dim must be >= 0"):
            make_actor(OBS, -2, action_dim=2)
