"""Tests for acsf_torchrl.modules.FeatureStandardizer: phi . w = r stays exact."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs

from acsf_torchrl import keys
from acsf_torchrl.envs import FeatureTransform, make_multigoal_reacher
from acsf_torchrl.modules import (
    FeatureNet,
    FeatureStandardizer,
    ReacherL2Features,
    ReacherL2TaskWeights,
    TaskWeightNet,
)


def _reward(phi, w, td: TensorDict) -> torch.Tensor:
    td = w(phi(td.clone()))
    return (td.get(keys.FEATURES) * td.get(keys.TASK_WEIGHTS)).sum(-1)


class TestEq8:
    @pytest.fixture(scope="class")
    def rollout(self) -> TensorDict:
        env = make_multigoal_reacher("train", seed=3, max_episode_steps=50)
        torch.manual_seed(0)
        return env.rollout(300, break_when_any_done=False)

    def test_calibrated_on_the_env_drops_the_constant_and_keeps_the_reward_exact(
        self, rollout: TensorDict
    ) -> None:
        env = make_multigoal_reacher("train", seed=0, max_episode_steps=50)
        scaler = FeatureStandardizer.calibrate(env, ReacherL2Features(), frames=500, seed=1)
        assert scaler.kept.tolist() == [False, True, True, True]
        phi = scaler.features(ReacherL2Features())
        w = scaler.task_weights(ReacherL2TaskWeights())
        raw_w = ReacherL2TaskWeights()(rollout.clone()).get(keys.TASK_WEIGHTS)
        got = _reward(phi, w, rollout) + scaler.reward_offset(raw_w)
        # the env's own reward, -||finger - goal||^2
        want = rollout.get(keys.NEXT_REWARD).squeeze(-1)
        torch.testing.assert_close(got, want, atol=1e-5, rtol=0.0)
        # the kept features are standardised on fresh data too (roughly: another policy sample)
        features = phi(rollout.clone()).get(keys.FEATURES)
        assert features.shape[-1] == 3
        assert features.mean(0).abs().max() < 0.5 and (features.std(0) - 1).abs().max() < 0.5

    def test_value_offset_is_the_constant_successor(self) -> None:
        scaler = FeatureStandardizer(torch.tensor([1.0, 0.0]), torch.tensor([0.0, 2.0]))
        w = torch.tensor([[-0.5, 3.0]])
        torch.testing.assert_close(scaler.value_offset(w, 0.99), torch.tensor([-50.0]))
        torch.testing.assert_close(scaler.standardize_weights(w), torch.tensor([[6.0]]))

    def test_transform_specs_follow_the_kept_dimension(self) -> None:
        env = make_multigoal_reacher("train", seed=0, max_episode_steps=20)
        scaler = FeatureStandardizer.calibrate(env, ReacherL2Features(), frames=100)
        env = TransformedEnv(env, FeatureTransform(scaler.features(ReacherL2Features())))
        check_env_specs(env)
        assert env.rollout(5).get(keys.FEATURES).shape == (5, 3)


class TestLearnedFeatures:
    def test_reward_exact_and_statistics_standard(self) -> None:
        torch.manual_seed(0)
        phi, w = FeatureNet(3, 2, 5, num_cells=(16,)), TaskWeightNet(2, 5, num_cells=(8,))
        td = TensorDict(
            {
                keys.OBSERVATION: torch.randn(512, 3),
                keys.ACTION: torch.rand(512, 2) * 2 - 1,
                keys.GOAL: torch.randn(512, 2),
                keys.NEXT_OBSERVATION: torch.randn(512, 3),
            },
            [512],
        )
        with torch.no_grad():
            raw = phi(td.clone()).get(keys.FEATURES)
            scaler = FeatureStandardizer.from_features(raw)
            assert scaler.feature_dim == 5
            got = _reward(scaler.features(phi), scaler.task_weights(w), td)
            got = got + scaler.reward_offset(w(td.clone()).get(keys.TASK_WEIGHTS))
            torch.testing.assert_close(got, _reward(phi, w, td), atol=1e-5, rtol=1e-5)
            features = scaler.features(phi)(td.clone()).get(keys.FEATURES)
        torch.testing.assert_close(features.mean(0), torch.zeros(5), atol=1e-5, rtol=0.0)
        torch.testing.assert_close(features.std(0), torch.ones(5), atol=1e-4, rtol=0.0)


class TestCalibration:
    def test_global_rng_unchanged_and_repeatable(self) -> None:
        env = make_multigoal_reacher("train", seed=0, max_episode_steps=20)
        torch.manual_seed(5)
        state = torch.get_rng_state()
        a = FeatureStandardizer.calibrate(env, ReacherL2Features(), frames=60, seed=2)
        assert torch.equal(torch.get_rng_state(), state)
        b = FeatureStandardizer.calibrate(env, ReacherL2Features(), frames=60, seed=2)
        torch.testing.assert_close(a.loc, b.loc, rtol=0.0, atol=0.0)
        c = FeatureStandardizer.calibrate(env, ReacherL2Features(), frames=60, seed=3)
        assert not torch.equal(a.loc, c.loc)

    def test_state_dict_round_trip(self) -> None:
        a = FeatureStandardizer(torch.tensor([1.0, 0.5, -1.0]), torch.tensor([0.0, 2.0, 3.0]))
        b = FeatureStandardizer.from_state_dict(a.state_dict())
        assert b.feature_dim == 2
        torch.testing.assert_close(
            b.standardize_features(torch.ones(3)), torch.tensor([0.25, 2 / 3])
        )


class TestBadInputs:
    @pytest.mark.parametrize(
        ("loc", "scale", "match"),
        [
            (torch.zeros(3), torch.ones(2), r"\(3,\) and \(2,\)"),
            (torch.zeros(2), torch.tensor([1.0, float("nan")]), "finite"),
            (torch.zeros(2), torch.tensor([1.0, -1.0]), "scale >= 0"),
            (torch.ones(2), torch.zeros(2), "every feature is constant"),
        ],
    )
    def test_bad_statistics(self, loc: torch.Tensor, scale: torch.Tensor, match: str) -> None:
        with pytest.raises(ValueError, match=match):
            FeatureStandardizer(loc, scale)

    def test_too_few_samples(self) -> None:
        with pytest.raises(ValueError, match="at least 2"):
            FeatureStandardizer.from_features(torch.ones(1, 3))
        env = make_multigoal_reacher("train", seed=0, max_episode_steps=20)
        with pytest.raises(ValueError, match="frames must be >= 2 to calibrate, got 1"):
            FeatureStandardizer.calibrate(env, ReacherL2Features(), frames=1)


def test_drop_constant_only_keeps_the_other_features_raw():
    features = torch.cat([torch.ones(50, 1), torch.randn(50, 2) * 3 + 1], -1)
    scaler = FeatureStandardizer.from_features(features, standardize=False)
    assert scaler.kept.tolist() == [False, True, True]
    torch.testing.assert_close(scaler.standardize_features(features), features[:, 1:])
    w = torch.tensor([[2.0, -1.0, 0.5]])
    torch.testing.assert_close(scaler.standardize_weights(w), w[:, 1:])
    torch.testing.assert_close(scaler.reward_offset(w), torch.tensor([2.0]))


def test_rescaled_keeps_the_dropped_features_dropped_and_the_reward_exact():
    finger = torch.rand(64, 2) * 0.4 - 0.2
    td = TensorDict({"next": {"observation": torch.cat([torch.zeros(64, 6), finger], -1)}}, [64])
    td["goal"] = torch.full((64, 2), 0.1)
    scaler = FeatureStandardizer.from_features(ReacherL2Features()(td.clone())["next", "features"])
    rescaled = scaler.rescaled(3.0)
    assert torch.equal(rescaled.kept, scaler.kept) and torch.equal(rescaled.loc, scaler.loc)
    w = ReacherL2TaskWeights()(td.clone())["task_weights"]
    assert torch.allclose(rescaled.standardize_weights(w), scaler.standardize_weights(w) / 3.0)
    phi, w_net = (
        rescaled.features(ReacherL2Features()),
        rescaled.task_weights(ReacherL2TaskWeights()),
    )
    reward = _reward(phi, w_net, td) + rescaled.reward_offset(w)
    assert torch.allclose(reward, -((finger - 0.1) ** 2).sum(-1), atol=1e-6)


@pytest.mark.parametrize("factor", [0.0, -1.0, float("inf"), float("nan")])
def test_rescaled_refuses_a_factor_that_is_not_positive_and_finite(factor):
    with pytest.raises(ValueError, match=f"factor must be a finite number > 0, got {factor}"):
        FeatureStandardizer.identity(3).rescaled(factor)
