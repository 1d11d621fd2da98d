from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from acsf_torchrl import keys
from acsf_torchrl.modules import (
    FeatureNet,
    JointRewardMLP,
    LinearReward,
    MultiHeadReward,
    ReacherL2Features,
    ReacherL2TaskWeights,
    TaskWeightNet,
)
from acsf_torchrl.objectives import DecompositionLoss, load_decomposition, save_decomposition
from acsf_torchrl.task_inference import reward_metrics

OBS, ACT, GOAL_DIM = 8, 2, 2


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)  # network inits must not depend on test order


def synthetic(n: int, *, num_tasks: int | None = None, seed: int = 0) -> TensorDict:
    """Reacher-like transitions whose reward is exactly linear: eq. 8's phi . w(g).

    With ``num_tasks`` the goals come from that many fixed goals (with ``task_index``);
    otherwise every transition has its own goal.
    """
    g = torch.Generator().manual_seed(seed)
    obs, next_obs = torch.rand(n, OBS, generator=g) - 0.5, torch.rand(n, OBS, generator=g) - 0.5
    if num_tasks is None:
        task, goal = torch.zeros(n, dtype=torch.long), torch.rand(n, 2, generator=g) - 0.5
    else:
        task = torch.arange(n) % num_tasks
        goal = (torch.rand(num_tasks, 2, generator=torch.Generator().manual_seed(99)) - 0.5)[task]
    td = TensorDict(
        {
            keys.OBSERVATION: obs,
            keys.ACTION: torch.rand(n, ACT, generator=g) * 2 - 1,
            keys.NEXT_OBSERVATION: next_obs,
            keys.GOAL: goal,
            keys.TASK_INDEX: task,
        },
        [n],
    )
    reward = LinearReward(ReacherL2Features(), ReacherL2TaskWeights())(td.clone())
    td[keys.NEXT_REWARD] = reward[keys.PREDICTED_REWARD]
    return td


def train(model, data: TensorDict, *, steps: int, lr: float = 3e-3) -> None:
    torch.manual_seed(0)
    loss = DecompositionLoss(model)
    optim = torch.optim.Adam(loss.parameters(), lr=lr)
    for _ in range(steps):
        out = loss(data)
        optim.zero_grad()
        out["loss_reward"].backward()
        optim.step()


def r2(model, data: TensorDict) -> float:
    with torch.no_grad():
        prediction = model(data.clone())[keys.PREDICTED_REWARD]
    return reward_metrics(prediction, data[keys.NEXT_REWARD])["r2"]


def small_phi() -> FeatureNet:
    return FeatureNet(OBS, ACT, 4, num_cells=(64, 64))


class TestDecompositionLoss:
    def test_p_norm_and_regularisers(self):
        data = synthetic(32)
        model = LinearReward(small_phi(), TaskWeightNet(GOAL_DIM, 4, num_cells=(16,)))
        out = DecompositionLoss(model, p=1.0, feature_reg=0.1, weight_reg=0.2)(data)
        td = model(data.clone())
        residual = td[keys.PREDICTED_REWARD] - data[keys.NEXT_REWARD]
        torch.testing.assert_close(out["loss_reward"], residual.abs().mean())
        torch.testing.assert_close(out["loss_feature_reg"], 0.1 * td[keys.FEATURES].pow(2).sum(-1).mean())  # fmt: skip
        torch.testing.assert_close(out["loss_weight_reg"], 0.2 * td[keys.TASK_WEIGHTS].pow(2).sum(-1).mean())  # fmt: skip
        assert not out["r2"].requires_grad and out["loss_reward"].requires_grad

    def test_input_unchanged(self):
        data = synthetic(8)
        before = data.clone()
        DecompositionLoss(LinearReward(small_phi(), ReacherL2TaskWeights()))(data)
        assert set(data.keys(True)) == set(before.keys(True)) and (data == before).all()

    @pytest.mark.parametrize("fixed", ["phi", "w"])
    def test_gradients_reach_only_the_learned_module(self, fixed):
        phi = ReacherL2Features() if fixed == "phi" else small_phi()
        w = ReacherL2TaskWeights() if fixed == "w" else TaskWeightNet(GOAL_DIM, 4)
        DecompositionLoss(LinearReward(phi, w))(synthetic(16))["loss_reward"].backward()
        learned = w if fixed == "phi" else phi
        assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in learned.parameters())

    def test_errors_and_keys(self):
        model = LinearReward(small_phi(), ReacherL2TaskWeights())
        with pytest.raises(ValueError, match="p must be >= 1"):
            DecompositionLoss(model, p=0.5)
        loss = DecompositionLoss(model)
        data = synthetic(4)
        data["next", "reward"] = data["next", "reward"].squeeze(-1)
        with pytest.raises(ValueError, match="same shape"):
            loss(data)
        loss.set_keys(reward=("next", "r"))
        assert loss.tensor_keys.reward == ("next", "r") and ("next", "r") in loss.in_keys
        with pytest.raises(ValueError):
            loss.set_keys(not_a_key="x")


class TestRecoverKnownDecomposition:
    """Every method fits rewards that are exactly ``phi . w(g)`` (R^2 ~ 1 on held-out samples)."""

    def test_joint(self):
        model = LinearReward(small_phi(), TaskWeightNet(GOAL_DIM, 4, num_cells=(64,)))
        train(model, synthetic(1024), steps=1000, lr=5e-3)
        assert r2(model, synthetic(512, seed=1)) > 0.95

    def test_fixed_phi_regressed_w(self):
        model = LinearReward(ReacherL2Features(), TaskWeightNet(GOAL_DIM, 4, num_cells=(32,)))
        train(model, synthetic(512), steps=300)
        assert r2(model, synthetic(512, seed=1)) > 0.99

    def test_fixed_w_regressed_phi(self):
        model = LinearReward(small_phi(), ReacherL2TaskWeights())
        train(model, synthetic(1024), steps=400)
        assert r2(model, synthetic(512, seed=1)) > 0.97

    def test_stagewise(self):
        data, held = synthetic(1024, num_tasks=4), synthetic(512, num_tasks=4, seed=1)
        model = MultiHeadReward(small_phi(), num_tasks=4)
        train(model, data, steps=500)  # stage 1: phi and heads
        model.reset_heads()
        assert r2(model, held) < 0.5  # fresh heads know nothing
        model.fit_heads(data)  # stage 2: frozen phi, eq. 9 per task
        assert not any(p.requires_grad for p in model.phi.parameters())
        assert r2(model, held) > 0.97

    def test_stagewise_head_gradients_are_per_task(self):
        model = MultiHeadReward(small_phi(), num_tasks=3)
        data = synthetic(9, num_tasks=3)
        DecompositionLoss(model)(data[data[keys.TASK_INDEX] == 1])["loss_reward"].backward()
        assert model.heads.grad[[0, 2]].abs().sum() == 0 and model.heads.grad[1].abs().sum() > 0

    def test_joint_head_mlps(self):
        data, held = synthetic(1024, num_tasks=4), synthetic(512, num_tasks=4, seed=1)
        with_goal = JointRewardMLP(OBS, ACT, GOAL_DIM, num_cells=(64, 64))
        without_goal = JointRewardMLP(OBS, ACT, 0, num_cells=(64, 64))
        train(with_goal, data, steps=500)
        train(without_goal, data, steps=500)
        assert r2(with_goal, held) > 0.95
        assert r2(without_goal, held) < r2(with_goal, held) - 0.1  # it cannot tell tasks apart


class TestFeatureCheckpoint:
    def test_round_trip(self, tmp_path):
        phi_spec = {"class": "FeatureNet", "args": [OBS, ACT, 4], "kwargs": {"num_cells": (16,)}}
        w_spec = {"class": "TaskWeightNet", "args": [GOAL_DIM, 4], "kwargs": {"num_cells": (8,)}}
        phi, w = FeatureNet(OBS, ACT, 4, num_cells=(16,)), TaskWeightNet(GOAL_DIM, 4, num_cells=(8,))  # fmt: skip
        path = save_decomposition(tmp_path / "c.pt", method="joint", phi_spec=phi_spec, phi=phi, task_weights_spec=w_spec, task_weights=w)  # fmt: skip
        phi2, w2, ckpt = load_decomposition(path, feature_dim=4)
        data = synthetic(5)
        before, after = LinearReward(phi, w)(data.clone()), LinearReward(phi2, w2)(data.clone())
        torch.testing.assert_close(before[keys.PREDICTED_REWARD], after[keys.PREDICTED_REWARD])
        # the RL recipes' way: rebuild from the plain entries
        phi3 = FeatureNet(*ckpt["phi_args"], **ckpt["phi_kwargs"])
        phi3.load_state_dict(ckpt["phi"])
        assert ckpt["feature_dim"] == 4 and ckpt["method"] == "joint"

    def test_mismatched_feature_dim_is_a_clear_error(self, tmp_path):
        spec = {"class": "ReacherL2Features", "args": [], "kwargs": {}}
        path = save_decomposition(tmp_path / "c.pt", method="fixed_phi", phi_spec=spec, phi=ReacherL2Features())  # fmt: skip
        with pytest.raises(
            ValueError, match="has feature_dim=4 but the config expects feature_dim=8"
        ):
            load_decomposition(path, feature_dim=8)

    def test_written_without_a_sha256_is_read_with_a_warning(self, tmp_path):
        # files from before the digest (damage is the robustness catalogue's case)
        spec = {"class": "ReacherL2Features", "args": [], "kwargs": {}}
        path = save_decomposition(tmp_path / "c.pt", method="fixed_phi", phi_spec=spec, phi=ReacherL2Features())  # fmt: skip
        checkpoint = torch.load(path, weights_only=True)
        del checkpoint["sha256"]
        torch.save(checkpoint, path)
        with pytest.warns(UserWarning, match="has no sha256 entry .*read unverified"):
            phi, _, _ = load_decomposition(path, feature_dim=4)
        assert isinstance(phi, ReacherL2Features)

    def test_not_a_decomposition(self, tmp_path):
        torch.save({"feature_dim": 4}, tmp_path / "other.pt")
        with pytest.raises(ValueError, match="not a phi / w checkpoint"):
            load_decomposition(tmp_path / "other.pt", feature_dim=4)
