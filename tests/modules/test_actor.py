"""Tests for acsf_torchrl.modules.actor."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.data import Bounded
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import ProbabilisticActor, TanhNormal
from torchrl.objectives.sac import compute_rsample_log_prob

from acsf_torchrl import keys
from acsf_torchrl.modules import SamplingPolicy, actor_rsample_log_prob, make_actor, sampling_policy

OBS, GOAL, B = 3, 2, 64


def _batch() -> TensorDict:
    torch.manual_seed(0)
    return TensorDict(
        {keys.OBSERVATION: torch.randn(B, OBS), keys.GOAL: torch.randn(B, GOAL)}, batch_size=[B]
    )


def _tanh_loc_actor() -> ProbabilisticActor:
    """make_actor's head under a TanhNormal with tanh_loc: not the actor the fast paths know."""
    actor = make_actor(OBS, GOAL, action_dim=2, num_cells=(8,))
    return ProbabilisticActor(
        actor.module[0],
        in_keys=["loc", "scale"],
        out_keys=[keys.ACTION],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": -1.0, "high": 1.0, "tanh_loc": True},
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


class TestSamplingPolicy:
    @pytest.mark.parametrize(
        "low, high",
        [(-1.0, 1.0), (torch.tensor([-2.0, 0.0]), torch.tensor([3.0, 0.5]))],
        ids=["unit", "asymmetric"],
    )
    @pytest.mark.parametrize("goal_offset", [None, (1, 3)], ids=["goal", "goal_offset"])
    def test_random_actions_are_the_actors_bit_for_bit(self, low, high, goal_offset) -> None:
        spec = Bounded(low=low, high=high, shape=(2,))
        actor = make_actor(OBS, GOAL, action_spec=spec, goal_offset=goal_offset)
        policy = sampling_policy(actor)
        assert isinstance(policy, SamplingPolicy)
        with set_exploration_type(ExplorationType.RANDOM):
            torch.manual_seed(3)
            expected = actor(_batch())[keys.ACTION]
            torch.manual_seed(3)
            out = policy(_batch())
        assert torch.equal(out[keys.ACTION], expected)
        # only the action is written: loc, scale and the log-probability stay out of the batch
        assert set(out.keys()) == {keys.OBSERVATION, keys.GOAL, keys.ACTION}
        low, high = torch.as_tensor(low), torch.as_tensor(high)
        assert bool(((out[keys.ACTION] > low) & (out[keys.ACTION] < high)).all())

    def test_other_exploration_types_run_the_actor(self) -> None:
        actor = make_actor(OBS, GOAL, action_dim=2, num_cells=(8,))
        policy = sampling_policy(actor)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            expected = actor(_batch())
            out = policy(_batch())
        assert torch.equal(out[keys.ACTION], expected[keys.ACTION])
        assert keys.SAMPLE_LOG_PROB in out.keys()  # the actor's own output, whole
        # no exploration type set: the actor's default, as the actor itself
        assert torch.equal(policy(_batch())[keys.ACTION], actor(_batch())[keys.ACTION])

    def test_shares_the_actors_parameters(self) -> None:
        actor = make_actor(OBS, GOAL, action_dim=2, num_cells=(8,))
        policy = sampling_policy(actor)
        assert {id(p) for p in policy.parameters()} == {id(p) for p in actor.parameters()}
        assert list(policy.spec.keys()) == [keys.ACTION]

    def test_any_other_actor_is_returned_as_it_is(self) -> None:
        other = _tanh_loc_actor()
        assert sampling_policy(other) is other
        mlp = torch.nn.Linear(OBS, 2)
        plain = TensorDictModule(mlp, in_keys=[keys.OBSERVATION], out_keys=[keys.ACTION])
        assert sampling_policy(plain) is plain


def _reference_rsample(actor, td) -> tuple[torch.Tensor, torch.Tensor]:
    """TorchRL's own TanhNormal at the actor's head (make_actor's LazyTanhNormal skips it)."""
    head, prob = actor.module[0], actor.module[-1]
    params = head(td.select(*actor.in_keys))
    dist = TanhNormal(params["loc"], params["scale"], **prob.distribution_kwargs)
    return compute_rsample_log_prob(dist)


def _draw_with_grads(draw, actor, td) -> tuple[torch.Tensor, torch.Tensor, list[torch.Tensor]]:
    torch.manual_seed(7)
    action, log_prob = draw(actor, td)
    # a loss of both outputs, with a saturating term: grads through tanh and the log-det alike
    (action.pow(3).sum() + 0.3 * log_prob.sum()).backward()
    grads = [p.grad.clone() for p in actor.parameters()]
    actor.zero_grad(set_to_none=True)
    return action, log_prob, grads


class TestRsampleAndLogProb:
    @pytest.mark.parametrize("goal_offset", [None, (1, 3)], ids=["goal", "goal_offset"])
    @pytest.mark.parametrize("loc_scale", [1.0, 40.0], ids=["moderate", "saturating"])
    def test_torchrls_numbers_gradients_and_draws(self, goal_offset, loc_scale) -> None:
        actor = make_actor(OBS, GOAL, action_dim=2, num_cells=(8,), goal_offset=goal_offset)
        with torch.no_grad():  # a saturating head: tanh clamped to 1 - resolution
            actor.module[0].module.mlp[-1].weight.mul_(loc_scale)
        td = _batch()
        ours = _draw_with_grads(actor_rsample_log_prob, actor, td)
        ref = _draw_with_grads(_reference_rsample, actor, td)
        if loc_scale > 1:  # the case is what it says: some actions at the safe tanh's clamp
            assert bool((ours[0].abs() >= 1 - torch.finfo(ours[0].dtype).resolution).any())
        assert torch.equal(ours[0], ref[0])
        assert torch.equal(ours[1], ref[1])
        assert all(torch.equal(a, b) for a, b in zip(ours[2], ref[2], strict=True))
        # the same RNG draws: what comes next is the same number
        torch.manual_seed(7)
        actor_rsample_log_prob(actor, td)
        after_ours = torch.rand(())
        torch.manual_seed(7)
        _reference_rsample(actor, td)
        assert torch.equal(after_ours, torch.rand(()))
        assert set(td.keys()) == {keys.OBSERVATION, keys.GOAL}  # nothing written

    def test_bounded_and_other_actors_go_through_torchrl(self) -> None:
        spec = Bounded(low=torch.tensor([-2.0, 0.0]), high=torch.tensor([3.0, 0.5]), shape=(2,))
        bounded = make_actor(OBS, GOAL, action_spec=spec, num_cells=(8,))
        for actor in (bounded, _tanh_loc_actor()):
            ours = _draw_with_grads(actor_rsample_log_prob, actor, _batch())
            ref = _draw_with_grads(_reference_rsample, actor, _batch())
            assert torch.equal(ours[0], ref[0]) and torch.equal(ours[1], ref[1])
        action = _draw_with_grads(actor_rsample_log_prob, bounded, _batch())[0]
        assert bool(((action > spec.space.low) & (action < spec.space.high)).all())
