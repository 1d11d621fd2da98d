"""``feature_scaler``: the run's ``feature_scaling.method`` decides what the standardiser does."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from acsf_torchrl.envs import make_multigoal_reacher
from acsf_torchrl.modules import ReacherL2Features, ReacherL2TaskWeights
from acsf_torchrl.training.agent import TaskSetup
from acsf_torchrl.training.features import AUTO_WEIGHT_L1, feature_scaler, weight_l1_for


def reacher_setup() -> TaskSetup:
    return TaskSetup(
        observation_dim=8,
        goal_dim=2,
        feature_dim=4,
        make_train_env=lambda: make_multigoal_reacher("train", seed=0, max_episode_steps=20),
        evaluate=lambda actor: {},
        phi=ReacherL2Features(),
        task_weights=ReacherL2TaskWeights(),
    )


def scaler(method: str):
    return feature_scaler(method, reacher_setup(), frames=40, seed=0, checkpoint=None)


def test_drop_constant_keeps_the_other_features_raw():
    dropped = scaler("drop_constant")
    assert dropped.kept.tolist() == [False, True, True, True]  # eq. 8's phi_1 = 1
    kept = dropped.kept
    assert torch.equal(dropped.loc[kept], torch.zeros(3))
    assert torch.equal(dropped.scale[kept], torch.ones(3))
    assert dropped.loc[0] == 1.0  # the constant's reward, moved into the offset


def test_standardize_rescales_the_kept_features():
    standard = scaler("standardize")
    assert standard.kept.tolist() == [False, True, True, True]
    assert not torch.allclose(standard.scale[standard.kept], torch.ones(3))
    assert not torch.allclose(standard.loc[standard.kept], torch.zeros(3))


def test_none_and_unknown_methods():
    assert scaler("none") is None
    with pytest.raises(ValueError, match="'whiten'"):
        scaler("whiten")


@pytest.mark.parametrize("trained", ["phi", "w"])
def test_a_run_training_phi_or_w_drops_nothing_and_refuses_to_standardize(trained):
    # Figure 2's variants: phi regressed online (setup.phi None) or w trained by the loss
    setup = reacher_setup()
    if trained == "phi":
        setup.phi = None
    else:
        setup.train_task_weights = True
    kwargs = {"frames": 40, "seed": 0, "checkpoint": None}
    assert feature_scaler("drop_constant", setup, **kwargs) is None  # the default: raw features
    with pytest.raises(ValueError, match=r"set feature_scaling\.method=none"):
        feature_scaler("standardize", setup, **kwargs)


@pytest.mark.parametrize("method", ["none", "drop_constant", "standardize"])
def test_weight_l1_rescales_w_to_that_norm_and_keeps_the_reward(method):
    setup = reacher_setup()
    setup.train_goals = torch.tensor([[0.1, 0.0], [0.0, -0.18], [-0.05, 0.07]])
    kwargs = {"frames": 40, "seed": 0, "checkpoint": None}
    scaled = feature_scaler(method, setup, weight_l1=0.2, **kwargs)
    # the constant feature stays a learned feature only without a method that drops it
    assert scaled.kept.tolist() == [method == "none", True, True, True]
    td = TensorDict({"goal": setup.train_goals}, [3])
    w = ReacherL2TaskWeights()(td)["task_weights"]
    assert scaled.standardize_weights(w).abs().sum(-1).mean().item() == pytest.approx(0.2)
    phi = ReacherL2Features()(TensorDict({"next": {"observation": torch.rand(3, 8)}}, [3]))
    phi = phi["next", "features"]
    r = (phi * w).sum(-1)
    r_scaled = (scaled.standardize_features(phi) * scaled.standardize_weights(w)).sum(-1)
    assert torch.allclose(r_scaled + scaled.reward_offset(w), r, atol=1e-5)
    unscaled = feature_scaler(method, setup, **kwargs)  # the same map but for one factor
    if unscaled is not None:
        ratio = unscaled.scale[unscaled.kept] / scaled.scale[scaled.kept]
        assert torch.allclose(ratio, ratio[0].expand_as(ratio))
        assert torch.equal(unscaled.loc, scaled.loc)


def test_weight_l1_needs_fixed_phi_and_w_and_the_train_goals():
    setup = reacher_setup()
    kwargs = {"frames": 40, "seed": 0, "checkpoint": None, "weight_l1": 0.2}
    with pytest.raises(ValueError, match="train_goals"):
        feature_scaler("none", setup, **kwargs)
    setup.train_goals, setup.train_task_weights = torch.zeros(1, 2), True
    with pytest.raises(ValueError, match=r"method=none with weight_l1=0\.2 needs fixed phi and w"):
        feature_scaler("none", setup, **kwargs)


def test_weight_l1_auto_rescales_only_where_it_was_measured_and_is_exact():
    setup = reacher_setup()
    setup.train_goals = torch.zeros(1, 2)
    plain = {"agent": "acsf", "method": "none", "psi_head": "plain"}
    assert weight_l1_for("auto", setup, **plain) == AUTO_WEIGHT_L1
    assert weight_l1_for(None, setup, **plain) is None
    assert weight_l1_for(0.5, setup, **plain) == 0.5
    for change in ({"agent": "sac"}, {"method": "standardize"}, {"psi_head": "goal_centred"}):
        assert weight_l1_for("auto", setup, **{**plain, **change}) is None, change
    assert weight_l1_for(0.5, setup, **{**plain, "agent": "sac"}) is None  # SAC has no features
    setup.train_task_weights = True  # w regressed: the rescaling would not stay exact
    assert weight_l1_for("auto", setup, **plain) is None
    setup.train_task_weights, setup.train_goals = False, None
    assert weight_l1_for("auto", setup, **plain) is None
