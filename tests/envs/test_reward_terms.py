"""Tests for acsf_torchrl.envs.RewardTermsTransform: named reward terms as phi."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.envs import Compose, TransformedEnv
from torchrl.envs.utils import check_env_specs

from acsf_torchrl.envs import FeatureRewardTransform, RewardTermsTransform, make_multigoal_reacher
from acsf_torchrl.modules import FixedTaskWeights

TERMS = ["reward_forward", "reward_ctrl"]


def half_cheetah(*transforms):
    pytest.importorskip("gymnasium")
    from torchrl.envs import GymEnv
    from torchrl.envs.gym_like import default_info_dict_reader

    base = GymEnv("HalfCheetah-v5")
    base.set_info_dict_reader(default_info_dict_reader(TERMS))
    env = TransformedEnv(base, Compose(RewardTermsTransform(TERMS), *transforms))
    env.set_seed(0)
    return env


class TestRewardTermsTransform:
    def test_info_terms_become_float32_features_with_honest_specs(self):
        env = half_cheetah()
        check_env_specs(env, seed=0)  # the info reader alone fails it: float64 info, float32 spec
        td = env.rollout(5)
        phi = td["next", "features"]
        assert phi.shape == (5, 2) and phi.dtype == torch.float32
        for i, term in enumerate(TERMS):
            assert td["next", term].dtype == torch.float32
            torch.testing.assert_close(phi[:, i], td["next", term])
        torch.testing.assert_close(phi.sum(-1, keepdim=True), td["next", "reward"])
        assert torch.equal(td["features"][0], torch.zeros(2))  # reset: no transition yet

    def test_config_weights_make_another_task(self):
        # w = (-1, 1): run backwards, same control cost
        env = half_cheetah(FeatureRewardTransform(task_weights=FixedTaskWeights([-1.0, 1.0])))
        check_env_specs(env, seed=0)
        td = env.rollout(5)
        backwards = -td["next", "reward_forward"] + td["next", "reward_ctrl"]
        torch.testing.assert_close(td["next", "reward"].squeeze(-1), backwards)

    def test_any_key_and_offline_on_replay_samples(self):
        env = TransformedEnv(make_multigoal_reacher(seed=0), RewardTermsTransform(["reward"]))
        check_env_specs(env)
        data = env.rollout(6)
        torch.testing.assert_close(data["next", "features"], data["next", "reward"])
        rb = ReplayBuffer(storage=LazyTensorStorage(10), batch_size=4)
        rb.append_transform(RewardTermsTransform(["reward"], out_key=("next", "phi")))
        rb.extend(data)
        sample = rb.sample()
        torch.testing.assert_close(sample["next", "phi"], sample["next", "reward"])

    def test_errors(self):
        with pytest.raises(ValueError, match="at least one term"):
            RewardTermsTransform([])
        with pytest.raises(ValueError, match="under 'next'"):
            RewardTermsTransform(["reward"], out_key="features")
        t = RewardTermsTransform(["reward_forward"])
        step = TensorDict(next={"reward": torch.zeros(3, 1)}, batch_size=[3])
        with pytest.raises(KeyError, match=r"'reward_forward'.*set_info_dict_reader"):
            t(step)
        step = TensorDict(next={"reward_forward": torch.zeros(3, 2)}, batch_size=[3])
        with pytest.raises(ValueError, match=r"\(3, 2\).*\(3,\) or \(3, 1\)"):
            t(step)
        step = TensorDict(next={"reward_forward": torch.zeros(3, dtype=torch.long)}, batch_size=[3])
        with pytest.raises(TypeError, match="int64"):
            t(step)
