"""BoundModule: a loss's network with its parameters bound in once gives what the swap gives."""

from __future__ import annotations

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.objectives import LossModule

from acsf_torchrl.objectives._bound import BoundModule


class _Loss(LossModule):
    def __init__(self, network: TensorDictModule) -> None:
        super().__init__()
        self.convert_to_functional(network, "net")


def _swapped(loss: _Loss, td: TensorDict) -> torch.Tensor:
    with loss.net_params.to_module(loss.net, preserve_module_state=False):
        return loss.net(td.copy())["out"]


def _bound(bound: BoundModule, loss: _Loss, td: TensorDict) -> torch.Tensor:
    with bound(loss.net, loss.net_params) as module:
        return module(td.copy())["out"]


def _setup() -> tuple[_Loss, TensorDict]:
    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(3, 4), torch.nn.Dropout(0.5), torch.nn.Linear(4, 2))
    loss = _Loss(TensorDictModule(net, in_keys=["x"], out_keys=["out"]))
    return loss, TensorDict(x=torch.randn(5, 3), batch_size=[5])


def test_same_outputs_and_gradients_as_the_swap():
    loss, td = _setup()
    loss.net.eval()  # no dropout: the two calls must agree exactly
    bound = BoundModule()
    out = _bound(bound, loss, td)
    torch.testing.assert_close(out, _swapped(loss, td), rtol=0, atol=0)
    out.sum().backward()
    grads = [p.grad.clone() for p in loss.parameters()]
    loss.zero_grad()
    _swapped(loss, td).sum().backward()
    for got, want in zip(grads, (p.grad for p in loss.parameters()), strict=True):
        torch.testing.assert_close(got, want, rtol=0, atol=0)


def test_follows_in_place_updates_loads_and_replaced_tensors():
    loss, td = _setup()
    loss.net.eval()
    bound = BoundModule()
    before = _bound(bound, loss, td)
    with torch.no_grad():  # what an optimiser step does
        for p in loss.parameters():
            p.add_(1.0)
    stepped = _bound(bound, loss, td)
    assert not torch.equal(stepped, before)
    torch.testing.assert_close(stepped, _swapped(loss, td), rtol=0, atol=0)
    state = {k: torch.zeros_like(v) for k, v in loss.state_dict().items()}
    loss.load_state_dict(state)
    assert torch.equal(_bound(bound, loss, td), torch.zeros(5, 2))
    loss.double()  # new tensors: the copy is bound again
    out = _bound(bound, loss, td.double())
    assert out.dtype == torch.float64


def test_follows_the_networks_train_and_eval():
    # the mode of the loss's (meta) network, which the swap runs too: TorchRL keeps it out of
    # the loss's children, so loss.eval() does not reach it
    loss, _ = _setup()
    bound = BoundModule()
    loss.net.eval()
    with bound(loss.net, loss.net_params) as module:
        assert not module.training
    loss.net.train()
    with bound(loss.net, loss.net_params) as module:
        assert module.training
    # the copy is not a submodule of the loss: its parameters are counted once
    assert len(list(loss.parameters())) == 4
