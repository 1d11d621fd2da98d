"""SFSACLoss called with SACLoss's constructor arguments: accepted ones match SACLoss at D = 1."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.objectives import SoftUpdate

from acsf_torchrl import keys
from acsf_torchrl.modules import SuccessorFeatureNet, make_actor
from acsf_torchrl.objectives import SFSACLoss
from tests.objectives import sfsac_cases as cases
from tests.objectives.sfsac_cases import ACT, GOAL, OBS, assert_same_as_sac, leaves, sac_pair

B = 16


def make_batch(*, batch: int = B, seed: int = 0) -> TensorDict:
    """D = 1: phi = reward, w = 1."""
    return cases.make_batch(d=1, batch=batch, seed=seed, reward_features=True)


class TestSFSACLossAsSACLoss:
    @pytest.mark.parametrize(
        "kwargs",
        [
            {},
            {"alpha_init": 5.0, "min_alpha": 0.1, "max_alpha": 2.0},  # clamped from above
            {"alpha_init": 0.01, "min_alpha": 0.1},  # clamped from below
            {"delay_qvalue": False},  # the target is the online psi
            {"skip_done_states": True},
            {"delay_actor": False, "delay_value": True},  # SAC v2's values, no effect
        ],
        ids=["defaults", "max_alpha", "min_alpha", "no_target", "skip_done", "delay_flags"],
    )
    def test_equals_sac_loss_with_the_same_arguments(self, kwargs: dict[str, object]) -> None:
        sac, sf = sac_pair(**kwargs)
        sf.critic_loss_key = "loss_qvalue"  # SACLoss's output name, for the comparison
        batch = make_batch()
        assert batch.get(("next", keys.TERMINATED)).any()
        assert_same_as_sac(sac, sf, batch)
        if "min_alpha" in kwargs or "max_alpha" in kwargs:
            low, high = kwargs.get("min_alpha", 0.0), kwargs.get("max_alpha", float("inf"))
            assert low - 1e-6 <= sf.log_alpha.exp().item() <= high + 1e-6

    def test_without_delay_qvalue_there_are_no_target_parameters(self) -> None:
        _, sf = sac_pair(delay_qvalue=False)
        assert "target_psi_network_params" not in dict(sf.named_children())
        with pytest.raises(RuntimeError, match="target"):
            SoftUpdate(sf, tau=0.1)  # as SACLoss(delay_qvalue=False, delay_actor=False)

    def test_qvalue_names_alias_psi(self) -> None:
        sac, sf = sac_pair()
        assert sf.qvalue_network is sf.psi_network
        assert sf.qvalue_network_params is sf.psi_network_params
        assert sf.target_qvalue_network_params is sf.target_psi_network_params
        # an optimiser built as TorchRL's SAC recipe builds it gets psi's parameters
        critic = list(sf.qvalue_network_params.flatten_keys().values())
        assert {id(p) for p in critic} == {id(p) for p in leaves(sf.psi_network_params)}
        assert len(critic) == len(list(sac.qvalue_network_params.flatten_keys().values()))

    def test_critic_loss_key_renames_the_output_only(self) -> None:
        batch = make_batch()
        outs = {}
        for name in ("loss_psi", "loss_qvalue"):
            _, sf = sac_pair()
            sf.critic_loss_key = name
            torch.manual_seed(1)
            outs[name] = sf(batch.clone())
        assert "loss_qvalue" not in outs["loss_psi"].keys()
        assert "loss_psi" not in outs["loss_qvalue"].keys()
        torch.testing.assert_close(outs["loss_qvalue"]["loss_qvalue"], outs["loss_psi"]["loss_psi"])
        built = SFSACLoss(
            make_actor(OBS, GOAL, action_dim=ACT, num_cells=(8,)),
            SuccessorFeatureNet(OBS, ACT, GOAL, 1, num_cells=(8,)),
            critic_loss_key="loss_qvalue",
        )
        assert built.out_keys[:3] == ["loss_qvalue", "loss_actor", "loss_alpha"]

    def test_use_prioritized_weights_false_ignores_the_weights(self) -> None:
        batch = make_batch()
        weighted = batch.clone()
        weighted.set(keys.PRIORITY_WEIGHT, torch.eye(B)[0])
        results = {}
        for flag in ("auto", False):
            _, sf = sac_pair(use_prioritized_weights=flag)
            for name, td in (("plain", batch), ("weighted", weighted)):
                torch.manual_seed(1)
                results[flag, name] = sf(td.clone())["loss_psi"]
        torch.testing.assert_close(results[False, "weighted"], results[False, "plain"])
        assert not torch.allclose(results["auto", "weighted"], results["auto", "plain"])

    def test_reduction_none_gives_per_sample_losses(self) -> None:
        batch = make_batch()
        _, mean = sac_pair()
        _, none = sac_pair(reduction="none", scalar_output_mode="non_tensor")
        torch.manual_seed(1)
        want = mean(batch.clone())
        torch.manual_seed(1)
        got = none(batch.clone())
        assert got.batch_size == batch.batch_size
        for k in ("loss_psi", "loss_actor", "loss_alpha"):
            assert got[k].shape == (B,)
            torch.testing.assert_close(got[k].mean(), want[k])
        torch.testing.assert_close(torch.as_tensor(got["alpha"]), want["alpha"])
        with pytest.warns(UserWarning, match="scalar_output_mode"):
            _, excluded = sac_pair(reduction="none")
        assert "alpha" not in excluded(batch.clone()).keys()

    def test_separate_losses_keeps_shared_parameters_out_of_the_critic_loss(self) -> None:
        torch.manual_seed(0)
        actor = make_actor(OBS, GOAL, action_dim=ACT, num_cells=(8,))

        class Critic(nn.Module):  # shares the actor's first Linear, over (obs, goal)
            def __init__(self) -> None:
                super().__init__()
                self.shared = actor.module[0].module.mlp[0]
                self.head = nn.Linear(8 + ACT, 1)

            def forward(self, obs: torch.Tensor, goal: torch.Tensor, act: torch.Tensor):
                hidden = self.shared(torch.cat([obs, goal], -1)).relu()
                return self.head(torch.cat([hidden, act], -1))

        critic = TensorDictModule(
            Critic(), in_keys=[keys.OBSERVATION, keys.GOAL, keys.ACTION], out_keys=["psi"]
        )
        reached = {}
        for separate in (False, True):
            loss = SFSACLoss(actor, qvalue_network=critic, separate_losses=separate)
            loss.make_value_estimator(gamma=0.9)
            out = loss(make_batch())
            trainable = [p for p in leaves(loss.psi_network_params) if p.requires_grad]
            reached[separate] = len(trainable)
            grads = torch.autograd.grad(out["loss_psi"], trainable)
            assert all(g.abs().sum() > 0 for g in grads)
        # shared: weight and bias of the actor's Linear are no critic parameters any more
        assert reached[False] - reached[True] == 2


class TestSFSACLossRefusesSACOnlyArguments:
    @pytest.mark.parametrize(
        ("kwargs", "error", "match"),
        [
            ({"value_network": "v"}, ValueError, "value_network.*SAC v1"),
            ({"delay_actor": True}, ValueError, "delay_actor"),
            ({"gamma": 0.99}, TypeError, "make_value_estimator"),
            ({"priority_key": "p"}, RuntimeError, "set_keys"),
            ({"critic_loss_key": "loss_q"}, ValueError, "critic_loss_key"),
            ({"reduction": "max"}, ValueError, "reduction"),
            ({"min_alpha": -1.0}, ValueError, "min_alpha"),
            ({"max_alpha": 0.0}, ValueError, "max_alpha"),
            ({"min_alpha": 2.0, "max_alpha": 1.0}, ValueError, "larger than max_alpha"),
            ({"qvalue_network": "twice"}, TypeError, "both psi_network and qvalue_network"),
        ],
    )
    def test_refused_by_name(self, kwargs: dict, error: type[Exception], match: str) -> None:
        actor = make_actor(OBS, GOAL, action_dim=ACT, num_cells=(8,))
        psi = SuccessorFeatureNet(OBS, ACT, GOAL, 1, num_cells=(8,))
        with pytest.raises(error, match=match):
            SFSACLoss(actor, psi, **kwargs)

    def test_needs_a_critic(self) -> None:
        with pytest.raises(TypeError, match="qvalue_network"):
            SFSACLoss(make_actor(OBS, GOAL, action_dim=ACT, num_cells=(8,)))


class TestSFSACLossCriticList:
    def test_a_list_of_critics_is_stacked_as_given(self) -> None:
        # SACLoss stacks a list of critics without re-initialising them; so does SFSACLoss
        torch.manual_seed(0)
        actor = make_actor(OBS, GOAL, action_dim=ACT, num_cells=(8,))
        critics = [SuccessorFeatureNet(OBS, ACT, GOAL, 2, num_cells=(8,)) for _ in range(2)]
        loss = SFSACLoss(actor, critics, None)  # SACLoss's positional order, value_network None
        for i, critic in enumerate(critics):
            own = TensorDict.from_module(critic)
            stacked = loss.qvalue_network_params[i]
            assert all(torch.equal(stacked.get(k), own.get(k)) for k in own.keys(True, True))
        assert loss.tensor_keys.successor_features == "successor_features"
