"""LazyTanhNormal is TorchRL's TanhNormal on the (-1, 1) box, number for number, and TorchRL's
SACLoss learns the same from a make_actor actor that uses it."""

from __future__ import annotations

import copy

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.data import Bounded
from torchrl.modules import MLP, TanhNormal
from torchrl.objectives import SACLoss

from acsf_torchrl import keys
from acsf_torchrl.modules import LazyTanhNormal, make_actor


def _params(loc_scale: float) -> tuple[torch.Tensor, torch.Tensor]:
    torch.manual_seed(0)
    loc = (torch.randn(16, 2) * loc_scale).requires_grad_()
    scale = (torch.rand(16, 2) + 0.05).requires_grad_()
    return loc, scale


def _draw(cls, loc_scale: float, sample_shape=()):
    loc, scale = _params(loc_scale)
    torch.manual_seed(3)
    action, log_prob = cls(loc, scale).rsample_and_log_prob(sample_shape)
    (action.pow(3).sum() + 0.3 * log_prob.sum()).backward()
    return action, log_prob, loc.grad, scale.grad, torch.rand(())  # the RNG after the draw


class TestLazyTanhNormal:
    @pytest.mark.parametrize("loc_scale", [1.0, 40.0], ids=["moderate", "saturating"])
    @pytest.mark.parametrize("sample_shape", [(), (3,)], ids=["one", "sample_shape"])
    def test_draw_log_prob_gradients_and_rng_are_tanh_normals(self, loc_scale, sample_shape):
        ours = _draw(LazyTanhNormal, loc_scale, sample_shape)
        ref = _draw(TanhNormal, loc_scale, sample_shape)
        if loc_scale > 1:  # the case is what it says: some actions at the safe tanh's clamp
            assert bool((ours[0].abs() >= 1 - torch.finfo(ours[0].dtype).resolution).any())
        assert all(torch.equal(a, b) for a, b in zip(ours, ref, strict=True))

    def test_everything_else_builds_the_tanh_normal(self):
        loc, scale = _params(1.0)
        lazy, ref = LazyTanhNormal(loc, scale), TanhNormal(loc, scale)
        assert isinstance(lazy, TanhNormal)
        torch.manual_seed(1)
        lazy.rsample_and_log_prob()  # the lazy draw builds nothing
        assert "_lazy_args" in lazy.__dict__
        assert lazy.batch_shape == ref.batch_shape and lazy.event_shape == ref.event_shape
        assert "_lazy_args" not in lazy.__dict__  # built on first use of anything else
        assert torch.equal(lazy.deterministic_sample, ref.deterministic_sample)
        action = torch.rand(16, 2) * 1.8 - 0.9
        assert torch.equal(lazy.log_prob(action), ref.log_prob(action))
        torch.manual_seed(2)
        sample = lazy.sample((4,))
        torch.manual_seed(2)
        assert torch.equal(sample, ref.sample((4,)))
        torch.manual_seed(5)  # built: the draw is TanhNormal's own, still the same numbers
        drawn = lazy.rsample_and_log_prob()
        torch.manual_seed(5)
        assert all(
            torch.equal(a, b) for a, b in zip(drawn, ref.rsample_and_log_prob(), strict=True)
        )

    def test_an_unknown_attribute_raises(self):
        lazy = LazyTanhNormal(*_params(1.0))
        with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
            _ = lazy.nonexistent
        assert not hasattr(lazy, "another")

    @pytest.mark.parametrize("low, high", [(-2.0, 1.0), (-1.0, torch.tensor([1.0, 0.5]))])
    def test_other_bounds_are_refused(self, low, high):
        with pytest.raises(ValueError, match=r"on the \(-1, 1\) box, got low=.*use torchrl"):
            LazyTanhNormal(*_params(1.0), low=low, high=high)

    def test_make_actor_uses_it_on_the_unit_box_only(self):
        unit = make_actor(3, 2, action_dim=2, num_cells=(8,))
        spec = Bounded(low=torch.tensor([-2.0, 0.0]), high=torch.tensor([3.0, 0.5]), shape=(2,))
        bounded = make_actor(3, 2, action_spec=spec, num_cells=(8,))
        assert unit.module[-1].distribution_class is LazyTanhNormal
        assert bounded.module[-1].distribution_class is TanhNormal


def _sac_losses_and_grads(actor) -> tuple[dict, list[torch.Tensor]]:
    torch.manual_seed(0)
    mlp = MLP(in_features=3 + 2 + 2, out_features=1, num_cells=[16], activation_class=torch.nn.ReLU)
    q = TensorDictModule(mlp, [keys.OBSERVATION, keys.GOAL, keys.ACTION], ["state_action_value"])
    loss = SACLoss(actor, q)
    torch.manual_seed(1)
    td = TensorDict(
        {
            keys.OBSERVATION: torch.randn(32, 3),
            keys.GOAL: torch.randn(32, 2),
            keys.ACTION: torch.rand(32, 2) * 2 - 1,
            ("next", keys.OBSERVATION): torch.randn(32, 3),
            ("next", keys.GOAL): torch.randn(32, 2),
            ("next", "reward"): torch.randn(32, 1),
            ("next", "done"): torch.zeros(32, 1, dtype=torch.bool),
            ("next", "terminated"): torch.zeros(32, 1, dtype=torch.bool),
        },
        [32],
    )
    torch.manual_seed(2)
    out = loss(td)
    sum(v for k, v in out.items() if k.startswith("loss_")).backward()
    return dict(out.items()), [p.grad for p in loss.parameters() if p.grad is not None]


def test_torchrls_sac_loss_learns_the_same_with_it(monkeypatch):
    torch.manual_seed(0)
    lazy_actor = make_actor(3, 2, action_dim=2, num_cells=(16,))
    plain_actor = copy.deepcopy(lazy_actor)
    plain_actor.module[-1].distribution_class = TanhNormal
    built, build = [], LazyTanhNormal._build
    monkeypatch.setattr(LazyTanhNormal, "_build", lambda self: built.append(1) or build(self))
    ours, ours_grads = _sac_losses_and_grads(lazy_actor)
    assert not built  # the actor loss and the target draw lazily: no TanhNormal built
    ref, ref_grads = _sac_losses_and_grads(plain_actor)
    assert ours.keys() == ref.keys() and all(torch.equal(ours[k], ref[k]) for k in ref)
    assert len(ours_grads) == len(ref_grads) > 0
    assert all(torch.equal(a, b) for a, b in zip(ours_grads, ref_grads, strict=True))
