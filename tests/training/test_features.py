"""``feature_scaler``: the run's ``feature_scaling.method`` decides what the standardiser does."""

from __future__ import annotations

import pytest
import torch

from acsf_torchrl.envs import make_multigoal_reacher
from acsf_torchrl.modules import ReacherL2Features, ReacherL2TaskWeights
from acsf_torchrl.training.agent import TaskSetup
from acsf_torchrl.training.features import feature_scaler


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
