"""Tests for acsf_torchrl.modules.networks: phi, w and psi, and the goal-offset input."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torch import nn
from torchrl.modules import MLP

from acsf_torchrl import keys
from acsf_torchrl.modules import (
    FeatureNet,
    InputMLP,
    SuccessorFeatureNet,
    TaskWeightNet,
    calibrate_inputs,
    make_actor,
)

OBS, ACT, GOAL, D, B = 3, 2, 2, 4, 5


def _batch() -> TensorDict:
    torch.manual_seed(0)
    return TensorDict(
        {
            keys.OBSERVATION: torch.randn(B, OBS),
            keys.ACTION: torch.randn(B, ACT),
            keys.GOAL: torch.randn(B, GOAL),
            keys.NEXT_OBSERVATION: torch.randn(B, OBS),
        },
        batch_size=[B],
    )


def _linears(module: nn.Module) -> list[nn.Linear]:
    return [m for m in module.modules() if isinstance(m, nn.Linear)]


class TestFeatureNet:
    def test_keys_and_shape(self) -> None:
        phi = FeatureNet(OBS, ACT, D, num_cells=(8,))
        assert phi.in_keys == [keys.OBSERVATION, keys.ACTION, keys.NEXT_OBSERVATION]
        assert phi.out_keys == [keys.FEATURES]
        assert phi(_batch()).get(keys.FEATURES).shape == (B, D)

    def test_depends_on_next_observation_not_goal(self) -> None:
        phi = FeatureNet(OBS, ACT, D, num_cells=(8,))
        td = _batch()
        out = phi(td.clone()).get(keys.FEATURES)
        td_goal = td.clone().set(keys.GOAL, torch.randn(B, GOAL))
        torch.testing.assert_close(phi(td_goal).get(keys.FEATURES), out)
        td_next = td.clone().set(keys.NEXT_OBSERVATION, torch.randn(B, OBS))
        assert not torch.allclose(phi(td_next).get(keys.FEATURES), out)

    def test_key_overrides(self) -> None:
        phi = FeatureNet(
            OBS,
            ACT,
            D,
            num_cells=(8,),
            observation_key="s",
            action_key="a",
            next_observation_key=("next", "s"),
            out_key="phi",
        )
        td = TensorDict(
            {
                "s": torch.randn(B, OBS),
                "a": torch.randn(B, ACT),
                ("next", "s"): torch.randn(B, OBS),
            },
            batch_size=[B],
        )
        assert phi(td)["phi"].shape == (B, D)


class TestTaskWeightNet:
    def test_defaults_hidden_64_and_weight_norm_on_every_linear(self) -> None:
        w = TaskWeightNet(GOAL, D)
        linears = _linears(w)
        assert [layer.out_features for layer in linears] == [64, 64, D]
        assert all(hasattr(layer, "parametrizations") for layer in linears)
        assert all(set(layer.parametrizations) == {"weight"} for layer in linears)
        assert w.in_keys == [keys.GOAL] and w.out_keys == [keys.TASK_WEIGHTS]
        assert w(_batch()).get(keys.TASK_WEIGHTS).shape == (B, D)

    def test_weight_norm_decouples_magnitude(self) -> None:
        w = TaskWeightNet(GOAL, D, num_cells=(8,))
        first = _linears(w)[0]
        with torch.no_grad():  # scaling the direction leaves the weight unchanged
            before = first.weight.clone()
            first.parametrizations.weight.original1.mul_(3.0)
        torch.testing.assert_close(first.weight, before)

    def test_weight_norm_can_be_disabled(self) -> None:
        w = TaskWeightNet(GOAL, D, num_cells=(8,), weight_norm=False)
        assert not any(hasattr(layer, "parametrizations") for layer in _linears(w))

    def test_depends_on_goal_only(self) -> None:
        w = TaskWeightNet(GOAL, D, num_cells=(8,))
        td = _batch()
        out = w(td.clone()).get(keys.TASK_WEIGHTS)
        td_obs = td.clone().set(keys.OBSERVATION, torch.randn(B, OBS))
        torch.testing.assert_close(w(td_obs).get(keys.TASK_WEIGHTS), out)


class TestSuccessorFeatureNet:
    def test_default_hidden_1024(self) -> None:
        psi = SuccessorFeatureNet(OBS, ACT, GOAL, D)
        assert [layer.out_features for layer in _linears(psi)] == [1024, 1024, D]
        assert psi.in_keys == [keys.OBSERVATION, keys.ACTION, keys.GOAL]
        assert psi.out_keys == [keys.SUCCESSOR_FEATURES]

    @pytest.mark.parametrize(("entropy_component", "width"), [(False, D), (True, D + 1)])
    def test_entropy_component_adds_one_output(self, entropy_component: bool, width: int) -> None:
        psi = SuccessorFeatureNet(
            OBS, ACT, GOAL, D, num_cells=(8, 8), entropy_component=entropy_component
        )
        assert psi(_batch()).get(keys.SUCCESSOR_FEATURES).shape == (B, width)
        assert psi.feature_dim == D

    def test_depends_on_goal(self) -> None:
        psi = SuccessorFeatureNet(OBS, ACT, GOAL, D, num_cells=(8,))
        td = _batch()
        out = psi(td.clone()).get(keys.SUCCESSOR_FEATURES)
        td_goal = td.clone().set(keys.GOAL, torch.randn(B, GOAL))
        assert not torch.allclose(psi(td_goal).get(keys.SUCCESSOR_FEATURES), out)

    def test_goal_free(self) -> None:
        psi = SuccessorFeatureNet(OBS, ACT, 0, D, num_cells=(8,))
        assert psi.in_keys == [keys.OBSERVATION, keys.ACTION]
        out = psi(_batch().exclude(keys.GOAL)).get(keys.SUCCESSOR_FEATURES)
        assert out.shape == (B, D)
        with pytest.raises(ValueError, match="goal_dim must be >= 0"):
            SuccessorFeatureNet(OBS, ACT, -1, D)


class TestGoalOffset:
    """``goal_offset``: psi and the actor also read ``goal - observation[start:stop]``."""

    def test_psi_reads_the_goal_relative_to_the_observation_slice(self) -> None:
        psi = SuccessorFeatureNet(OBS, ACT, GOAL, D, num_cells=(8,), goal_offset=(1, 3))
        assert isinstance(psi.module, InputMLP)
        assert _linears(psi)[0].in_features == OBS + ACT + 2 * GOAL
        td = _batch()
        obs, act, goal = td[keys.OBSERVATION], td[keys.ACTION], td[keys.GOAL]
        plain = MLP(
            in_features=OBS + ACT + 2 * GOAL,
            out_features=D,
            num_cells=[8],
            activation_class=nn.ReLU,
        )
        plain.load_state_dict(psi.module.state_dict())
        expected = plain(obs, act, goal, goal - obs[:, 1:3])
        torch.testing.assert_close(psi(td)[keys.SUCCESSOR_FEATURES], expected)
        # the offset is recomputed from the goal at every call: a relabelled goal gets its own
        td[keys.GOAL] = goal + 1.0
        relabelled = plain(obs, act, goal + 1.0, goal + 1.0 - obs[:, 1:3])
        torch.testing.assert_close(psi(td)[keys.SUCCESSOR_FEATURES], relabelled)

    def test_the_actor_reads_it_too(self) -> None:
        actor = make_actor(OBS, GOAL, action_dim=2, num_cells=(8,), goal_offset=(1, 3))
        mlp = actor.module[0].module.mlp
        assert isinstance(mlp, InputMLP) and _linears(mlp)[0].in_features == OBS + 2 * GOAL
        plain = MLP(
            in_features=OBS + 2 * GOAL, out_features=4, num_cells=[8], activation_class=nn.ReLU
        )
        plain.load_state_dict(mlp.state_dict())
        td = _batch()
        obs, goal = td[keys.OBSERVATION], td[keys.GOAL]
        torch.testing.assert_close(mlp(obs, goal), plain(obs, goal, goal - obs[:, 1:3]))

    @pytest.mark.parametrize(
        ("goal_dim", "offset", "message"),
        [
            (GOAL, (0, 3), r"goal_offset \(0, 3\) slices 3 .* goal_dim=2"),
            (0, (1, 3), r"goal_offset \(1, 3\) slices 2 .* goal_dim=0"),
            (GOAL, (3, 1), r"0 <= start < stop, got \(3, 1\)"),
        ],
    )
    def test_a_slice_that_does_not_match_the_goal_is_refused(self, goal_dim, offset, message):
        with pytest.raises(ValueError, match=message):
            SuccessorFeatureNet(OBS, ACT, goal_dim, D, num_cells=(8,), goal_offset=offset)
        if goal_dim:
            with pytest.raises(ValueError, match=message):
                make_actor(OBS, goal_dim, action_dim=2, num_cells=(8,), goal_offset=offset)

    def test_a_goal_of_another_size_at_call_time_is_named(self) -> None:
        mlp = InputMLP(goal_offset=(0, 2), in_features=OBS + 3 + 2, out_features=1)
        with pytest.raises(ValueError, match=r"goal of size 3 against observation\[\.\.\., 0:2\]"):
            mlp(torch.randn(B, OBS), torch.randn(B, 3))


class TestStandardizedInputs:
    """``standardize_inputs``: fixed per-entry statistics, set from a batch, kept in the state."""

    def test_calibrated_inputs_have_zero_mean_and_unit_std_on_the_batch(self) -> None:
        psi = SuccessorFeatureNet(OBS, ACT, GOAL, D, num_cells=(8,), standardize_inputs=True)
        td = _batch()
        td[keys.OBSERVATION] = 0.1 * td[keys.OBSERVATION] + 3.0
        before = psi(td.clone())[keys.SUCCESSOR_FEATURES]
        assert calibrate_inputs(psi, td) == 1
        mlp = psi.module
        x = mlp.prepare([td[k] for k in psi.in_keys])
        torch.testing.assert_close(x.mean(0), torch.zeros(OBS + ACT + GOAL), atol=1e-5, rtol=0)
        torch.testing.assert_close(x.std(0), torch.ones(OBS + ACT + GOAL))
        assert not torch.allclose(psi(td.clone())[keys.SUCCESSOR_FEATURES], before)
        # the statistics are buffers: a state dict carries them to a fresh network
        fresh = SuccessorFeatureNet(OBS, ACT, GOAL, D, num_cells=(8,), standardize_inputs=True)
        fresh.load_state_dict(psi.state_dict())
        torch.testing.assert_close(
            fresh(td.clone())[keys.SUCCESSOR_FEATURES], psi(td)[keys.SUCCESSOR_FEATURES]
        )

    def test_the_actor_head_is_calibrated_with_the_offset_included(self) -> None:
        actor = make_actor(
            OBS, GOAL, action_dim=2, num_cells=(8,), goal_offset=(1, 3), standardize_inputs=True
        )
        td = _batch()
        assert calibrate_inputs(actor, td) == 1
        mlp = actor.module[0].module.mlp
        offset = td[keys.GOAL] - td[keys.OBSERVATION][:, 1:3]
        torch.testing.assert_close(mlp.input_loc[-GOAL:], offset.mean(0))
        torch.testing.assert_close(mlp.input_scale[-GOAL:], offset.std(0))

    def test_a_constant_entry_keeps_scale_one_and_bad_input_is_named(self) -> None:
        mlp = InputMLP(standardize=True, in_features=3, out_features=1, num_cells=[4])
        x = torch.randn(10, 3)
        x[:, 1] = 5.0
        mlp.set_input_stats(x)
        assert mlp.input_scale[1] == 1.0 and mlp.input_loc[1] == 5.0
        with pytest.raises(ValueError, match=r"\[N >= 2, 3\] inputs, got \(10, 4\)"):
            mlp.set_input_stats(torch.randn(10, 4))
        with pytest.raises(ValueError, match="standardize=True"):
            InputMLP(in_features=3, out_features=1).set_input_stats(x)
        # a network with nothing to standardise is left alone
        assert (
            calibrate_inputs(SuccessorFeatureNet(OBS, ACT, GOAL, D, num_cells=(8,)), _batch()) == 0
        )
