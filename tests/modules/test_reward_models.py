from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

import acsf_torchrl.objectives
from acsf_torchrl import keys
from acsf_torchrl.modules import FeatureNet, ReacherL2Features, ReacherL2TaskWeights, TaskWeightNet
from acsf_torchrl.modules.reward_models import JointRewardMLP, LinearReward, MultiHeadReward

OBS, ACT = 8, 2


def batch(n: int = 6) -> TensorDict:
    g = torch.Generator().manual_seed(0)
    return TensorDict(
        {
            keys.OBSERVATION: torch.rand(n, OBS, generator=g),
            keys.ACTION: torch.rand(n, ACT, generator=g),
            keys.NEXT_OBSERVATION: torch.rand(n, OBS, generator=g),
            keys.GOAL: torch.rand(n, 2, generator=g),
            keys.TASK_INDEX: torch.arange(n) % 2,
        },
        [n],
    )


class TestPublishedWhereUsersImportThem:
    @pytest.mark.parametrize("name", ["JointRewardMLP", "LinearReward", "MultiHeadReward"])
    def test_objectives_reexports_the_modules_class(self, name):
        import acsf_torchrl.modules.reward_models as home

        assert getattr(acsf_torchrl.objectives, name) is getattr(home, name)
        assert getattr(home, name).__module__ == "acsf_torchrl.modules.reward_models"


class TestLinearReward:
    def test_is_the_dot_product_of_phi_and_w(self):
        td = batch()
        out = LinearReward(ReacherL2Features(), ReacherL2TaskWeights())(td.clone())
        expected = (out[keys.FEATURES] * out[keys.TASK_WEIGHTS]).sum(-1, keepdim=True)
        torch.testing.assert_close(out[keys.PREDICTED_REWARD], expected)
        assert out[keys.PREDICTED_REWARD].shape == (6, 1)

    def test_mismatched_feature_dims_raise(self):
        model = LinearReward(
            FeatureNet(OBS, ACT, 4, num_cells=(8,)), TaskWeightNet(2, 3, num_cells=(8,))
        )
        with pytest.raises(ValueError, match="same shape"):
            model(batch())


class TestMultiHeadReward:
    def test_each_transition_uses_its_tasks_head(self):
        model = MultiHeadReward(ReacherL2Features(), num_tasks=2)
        out = model(batch())
        torch.testing.assert_close(out[keys.TASK_WEIGHTS], model.heads[batch()[keys.TASK_INDEX]])

    def test_fit_heads_freezes_phi_and_the_heads(self):
        model = MultiHeadReward(FeatureNet(OBS, ACT, 3, num_cells=(8,)), num_tasks=2)
        data = batch(40)
        data[keys.NEXT_REWARD] = torch.randn(40, 1)
        heads = model.fit_heads(data)
        assert heads.shape == (2, 3)
        assert not any(p.requires_grad for p in model.parameters())

    def test_needs_a_task(self):
        with pytest.raises(ValueError, match="num_tasks must be >= 1"):
            MultiHeadReward(ReacherL2Features(), num_tasks=0)


class TestJointRewardMLP:
    def test_goal_dim_zero_leaves_the_goal_out(self):
        with_goal = JointRewardMLP(OBS, ACT, 2, num_cells=(8,))
        without = JointRewardMLP(OBS, ACT, 0, num_cells=(8,))
        assert keys.GOAL in with_goal.in_keys and keys.GOAL not in without.in_keys
        assert without(batch())[keys.PREDICTED_REWARD].shape == (6, 1)
