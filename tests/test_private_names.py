"""Every private (underscore) name of TorchRL, torch or Meta-World that the package relies on.

None of them has a public equivalent; each test here fails loudly, naming the dependency,
when an upstream release renames or changes it. Without it a rename would break far from the
cause (an import error deep in the loss) or not at all: setting an attribute Meta-World no
longer reads, or overriding a hook TorchRL no longer calls, is silently a no-op.
"""

from __future__ import annotations

import inspect

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.envs import EnvBase, Transform
from torchrl.objectives import LossModule, SACLoss

from acsf_torchrl.modules import SuccessorFeatureNet, make_actor
from acsf_torchrl.objectives import SFSACLoss


class TestTorchRLObjectivesUtils:
    def test_vmap_func_runs_one_module_over_stacked_params(self):
        """``SFSACLoss`` runs its twin critics with it (``objectives/sfsac.py``), as SACLoss does."""
        from torchrl.objectives.utils import _vmap_func

        assert {"pseudo_vmap", "func"} <= set(inspect.signature(_vmap_func).parameters)
        twins = [TensorDictModule(nn.Linear(3, 2), in_keys=["x"], out_keys=["y"]) for _ in "ab"]
        params = torch.stack([TensorDict.from_module(twin) for twin in twins]).detach()
        td = TensorDict({"x": torch.randn(5, 3)}, [5])
        with torch.no_grad():
            expected = torch.stack([twin(td.clone())["y"] for twin in twins])
        module = TensorDictModule(nn.Linear(3, 2), in_keys=["x"], out_keys=["y"])
        for pseudo_vmap in (False, True):
            out = _vmap_func(module, (None, 0), randomness="error", pseudo_vmap=pseudo_vmap)(
                td, params
            )
            torch.testing.assert_close(out["y"], expected)

    def test_gamma_error_is_sacloss_own_message(self):
        """``objectives/_sac_args.py`` raises SACLoss's constructor error for ``gamma=``."""
        from torchrl.objectives.utils import _GAMMA_LMBDA_DEPREC_ERROR

        actor = make_actor(3, 2, action_dim=1, num_cells=(8,))
        psi = SuccessorFeatureNet(3, 1, 2, 1, num_cells=(8,))
        qvalue = TensorDictModule(psi.module, in_keys=psi.in_keys, out_keys=["state_action_value"])
        with pytest.raises(TypeError) as sac_error:
            SACLoss(actor, qvalue_network=qvalue, gamma=0.9)
        with pytest.raises(TypeError) as sf_error:
            SFSACLoss(actor, psi, gamma=0.9)
        assert str(sac_error.value) == _GAMMA_LMBDA_DEPREC_ERROR == str(sf_error.value)

    def test_cache_values_keeps_a_property_until_loss_module_erases_it(self):
        """``SFSACLoss._cached_detached_psi_params`` uses it, as SACLoss its detached Q params."""
        from torchrl.objectives.utils import _cache_values

        calls = []

        class Loss(LossModule):
            @property
            @_cache_values
            def _cached_thing(self):
                calls.append(1)
                return torch.zeros(1)

        loss = Loss()
        first = loss._cached_thing
        assert loss._cached_thing is first and len(calls) == 1
        loss.double()  # LossModule._apply erases every "_cache*" entry
        assert loss._cached_thing is not first and len(calls) == 2


class TestTorchRLLossModuleHelpers:
    """The protected ``LossModule`` helpers ``SFSACLoss`` calls, as SACLoss does."""

    @pytest.mark.parametrize(
        ("name", "parameters"),
        [
            ("_prepare_value_estimator_kwargs", {"value_type"}),
            ("_maybe_get_priority_weight", {"tensordict"}),
            ("_reduce_loss", {"loss", "tensordict", "weights"}),
            ("_forward_value_estimator_keys", set()),  # overridden: the hook set_keys calls
        ],
    )
    def test_exists_with_the_parameters_we_pass(self, name, parameters):
        method = getattr(LossModule, name, None)
        assert method is not None, f"torchrl's LossModule has no {name} any more"
        assert parameters <= set(inspect.signature(method).parameters), name

    def test_set_keys_reads_the_accepted_keys_dataclass(self):
        loss = SFSACLoss(
            make_actor(3, 2, action_dim=1, num_cells=(8,)),
            SuccessorFeatureNet(3, 1, 2, 4, num_cells=(8,)),
        )
        loss.set_keys(features="phi")
        assert loss.tensor_keys.features == "phi"
        with pytest.raises(ValueError):
            loss.set_keys(no_such_key="x")

    def test_reduce_loss_weighs_and_reduces(self):
        loss = SFSACLoss(
            make_actor(3, 2, action_dim=1, num_cells=(8,)),
            SuccessorFeatureNet(3, 1, 2, 4, num_cells=(8,)),
        )
        values, weights = torch.tensor([1.0, 3.0]), torch.tensor([1.0, 0.0])
        # the weighted mean: sum(w * l) / sum(w)
        assert loss._reduce_loss(values, weights=weights).item() == pytest.approx(1.0)
        assert loss._reduce_loss(values).item() == pytest.approx(2.0)


class TestTorchRLSubclassHooks:
    def test_env_hooks(self):
        """``MultiGoalReacherEnv`` and ``MetaWorldMultiTaskEnv`` implement these."""
        assert {"_step", "_reset", "_set_seed"} <= EnvBase.__abstractmethods__

    def test_transform_hooks(self):
        """The transforms of ``acsf_torchrl.envs`` override these; the default ``_step`` calls ``_call``."""
        for name in ("_call", "_step", "_reset"):
            assert callable(getattr(Transform, name, None)), name
        assert "self._call(" in inspect.getsource(Transform._step)


class TestSACLossTwinHook:
    def test_sacloss_runs_every_critic_call_through_vmap_qnetworkN0(self):
        """``BatchedSACLoss`` (``objectives/batched_sac.py``) overrides ``_make_vmap`` and
        replaces ``_vmap_qnetworkN0``: SACLoss must build it there and call it for the target,
        the Q loss and the actor loss."""
        calls = []

        class Spy(SACLoss):
            def _make_vmap(self):
                super()._make_vmap()
                inner = self._vmap_qnetworkN0
                self._vmap_qnetworkN0 = lambda *args: calls.append(1) or inner(*args)

        actor = make_actor(3, 0, action_dim=1, num_cells=(8,))
        psi = SuccessorFeatureNet(3, 1, 0, 1, num_cells=(8,))
        qvalue = TensorDictModule(psi.module, in_keys=psi.in_keys, out_keys=["state_action_value"])
        td = TensorDict(
            {
                "observation": torch.randn(4, 3),
                "action": torch.zeros(4, 1),
                ("next", "observation"): torch.randn(4, 3),
                ("next", "reward"): torch.randn(4, 1),
                ("next", "done"): torch.zeros(4, 1, dtype=torch.bool),
                ("next", "terminated"): torch.zeros(4, 1, dtype=torch.bool),
            },
            [4],
        )
        Spy(actor, qvalue_network=qvalue)(td)
        assert len(calls) == 3


class TestTorch:
    def test_assert_async_raises_on_false(self):
        """``objectives/_checks.py`` uses it for the NaN check inside a compiled graph."""
        torch._assert_async(torch.tensor(True), "fine")
        with pytest.raises(RuntimeError, match="holds NaN"):
            torch._assert_async(torch.tensor(False), "holds NaN")


class TestMetaWorld:
    @pytest.mark.parametrize(
        "attribute", ["_partially_observable", "_freeze_rand_vec", "_set_task_called"]
    )
    def test_env_still_reads_the_attributes_we_set(self, attribute):
        """``envs/metaworld.py`` sets these on each raw env: Meta-World has no public switch."""
        from metaworld.sawyer_xyz_env import SawyerXYZEnv

        assert f"self.{attribute}" in inspect.getsource(SawyerXYZEnv), attribute
