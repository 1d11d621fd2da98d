"""``FastSoftUpdate`` moves the same targets by the same amounts as TorchRL's ``SoftUpdate``."""

from __future__ import annotations

import pytest
import torch
from tensordict.nn import TensorDictModule
from torchrl.modules import MLP
from torchrl.objectives import SACLoss, SoftUpdate

from acsf_torchrl.modules import make_actor
from acsf_torchrl.training.soft_update import FastSoftUpdate


def _loss() -> SACLoss:
    torch.manual_seed(0)
    q = TensorDictModule(
        MLP(in_features=4, out_features=1, num_cells=[8]),
        ["observation", "action"],
        ["state_action_value"],
    )
    return SACLoss(make_actor(3, 0, action_dim=1, num_cells=(8,)), q)


def _perturb(loss: SACLoss) -> None:
    with torch.no_grad():
        loss.qvalue_network_params.apply_(lambda p: p.add_(torch.randn_like(p)))


def test_steps_match_torchrl_bit_for_bit():
    fast_loss, plain_loss = _loss(), _loss()
    fast, plain = FastSoftUpdate(fast_loss, tau=0.3), SoftUpdate(plain_loss, tau=0.3)
    for _ in range(3):
        torch.manual_seed(1)
        _perturb(fast_loss)
        torch.manual_seed(1)
        _perturb(plain_loss)
        fast.step()
        plain.step()
        a = fast_loss.target_qvalue_network_params
        b = plain_loss.target_qvalue_network_params
        assert all(
            (x == y).all() for x, y in zip(a.values(True, True), b.values(True, True), strict=True)
        )


def test_follows_a_loss_whose_tensors_were_replaced():
    loss = _loss()
    updater = FastSoftUpdate(loss, tau=0.5)
    loss.double()  # new tensors behind the same TensorDictParams
    _perturb(loss)
    before = loss.target_qvalue_network_params.clone()
    updater.step()
    after = loss.target_qvalue_network_params
    source = loss.qvalue_network_params
    for t0, t1, s in zip(
        before.values(True, True),
        after.values(True, True),
        source.values(True, True),
        strict=True,
    ):
        assert t1.dtype == torch.float64
        torch.testing.assert_close(t1, t0.lerp(s.detach(), 0.5))


def test_refuses_to_step_before_init():
    updater = FastSoftUpdate(_loss(), tau=0.1)
    updater.initialized = False
    with pytest.raises(RuntimeError, match="initialized"):
        updater.step()
