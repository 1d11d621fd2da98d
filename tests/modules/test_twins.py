"""``stacked_forward``: the twin critics in one batched pass give vmap's numbers and gradients."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import MLP, ValueOperator
from torchrl.objectives.utils import _vmap_func

from acsf_torchrl.modules import ReacherL2Features, SuccessorFeatureNet, stacked_forward
from acsf_torchrl.modules.psi_baseline import SuccessorBaseline, state_features


def inputs(batch=(5, 3)) -> TensorDict:
    return TensorDict(
        {
            "observation": torch.randn(*batch, 4),
            "action": torch.randn(*batch, 2),
            "goal": torch.randn(*batch, 2),
        },
        list(batch),
    )


def stacked(make, n=2) -> tuple[TensorDictModule, TensorDict]:
    nets = [make() for _ in range(n)]
    return nets[0], TensorDict.from_modules(*nets, as_module=True)


NETWORKS = {
    "psi": lambda: SuccessorFeatureNet(4, 2, 2, 3, num_cells=(16, 16), entropy_component=True),
    "psi_layer_norm": lambda: SuccessorFeatureNet(4, 2, 2, 3, num_cells=(16,), layer_norm=True),
    "psi_goal_offset": lambda: SuccessorFeatureNet(
        4, 2, 2, 3, num_cells=(16,), layer_norm=True, goal_offset=(2, 4)
    ),
    # the standardising buffers are perturbed per critic below: each set's own are read
    "psi_standardized": lambda: SuccessorFeatureNet(
        4, 2, 2, 3, num_cells=(16,), goal_offset=(2, 4), standardize_inputs=True
    ),
    # psi on its baseline (eq. 8's features of the observation's last two entries): the
    # baseline's buffers are perturbed per critic too
    "psi_baseline": lambda: SuccessorFeatureNet(
        4,
        2,
        2,
        4,
        num_cells=(16,),
        entropy_component=True,
        standardize_inputs=True,
        baseline=SuccessorBaseline(
            state_features(ReacherL2Features()), 4, gamma=0.9, extra=1, reads="observation"
        ),
    ),
    "psi_goal_baseline": lambda: SuccessorFeatureNet(
        4,
        2,
        2,
        4,
        num_cells=(16,),
        entropy_component=True,
        baseline=SuccessorBaseline(state_features(ReacherL2Features()), 4, gamma=0.9, extra=1),
    ),
    "tanh_mlp": lambda: TensorDictModule(
        MLP(in_features=8, out_features=1, num_cells=[16, 16]),  # MLP's default Tanh
        in_keys=["observation", "action", "goal"],
        out_keys=["state_action_value"],
    ),
    "value_operator": lambda: ValueOperator(
        MLP(in_features=6, out_features=1, num_cells=[16]), in_keys=["observation", "action"]
    ),
    "one_key_sequential": lambda: TensorDictModule(
        nn.Sequential(nn.Linear(4, 16), nn.SiLU(), nn.Linear(16, 2, bias=False)),
        in_keys=["observation"],
        out_keys=["y"],
    ),
}


class TestStackedForward:
    @pytest.mark.parametrize("name", sorted(NETWORKS))
    def test_outputs_and_gradients_match_vmap(self, name):
        torch.manual_seed(0)
        net, params = stacked(NETWORKS[name], n=3)
        with torch.no_grad():  # distinct affine LayerNorm parameters per critic
            params.apply_(lambda p: p.add_(0.1 * torch.randn_like(p)))
        td = inputs()
        td["observation"].requires_grad_(True)
        batched = stacked_forward(net)
        assert batched is not None
        key = net.out_keys[0]
        reference = _vmap_func(net, (None, 0), randomness="error")
        got, want = batched(td, params)[key], reference(td, params)[key]
        assert got.shape == want.shape == (3, 5, 3, want.shape[-1])
        torch.testing.assert_close(got, want)
        trained = [p for p in params.values(True, True) if p.requires_grad]  # not the buffers
        grads = [
            torch.autograd.grad(out.square().sum(), [td["observation"], *trained])
            for out in (got, want)
        ]
        for g_batched, g_vmap in zip(*grads, strict=True):
            torch.testing.assert_close(g_batched, g_vmap)

    def test_detached_params_give_no_parameter_gradient(self):
        net, params = stacked(NETWORKS["psi"])
        out = stacked_forward(net)(inputs(), params.detach())["successor_features"]
        assert not out.requires_grad

    @pytest.mark.parametrize(
        "network",
        [
            TensorDictModule(  # dropout draws per call: not the same numbers as vmap
                nn.Sequential(nn.Linear(4, 8), nn.Dropout(0.1), nn.Linear(8, 1)),
                in_keys=["observation"],
                out_keys=["y"],
            ),
            TensorDictModule(  # a plain Sequential cannot take two inputs
                nn.Sequential(nn.Linear(6, 1)), in_keys=["observation", "action"], out_keys=["y"]
            ),
            TensorDictModule(
                MLP(in_features=4, out_features=(2, 3), num_cells=[8]),  # reshapes its output
                in_keys=["observation"],
                out_keys=["y"],
            ),
            TensorDictModule(
                nn.Linear(4, 1), in_keys=["observation"], out_keys=["y"]
            ),  # not a Sequential
        ],
        ids=["dropout", "two_inputs_sequential", "reshaped_output", "bare_linear"],
    )
    def test_other_networks_are_left_to_vmap(self, network):
        assert stacked_forward(network) is None
