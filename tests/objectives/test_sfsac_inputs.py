"""SFSACLoss refuses bad inputs by name, warns on a silent temperature change, and runs
without a goal."""

from __future__ import annotations

import warnings

import pytest
import torch
from torchrl.objectives import SoftUpdate

from acsf_torchrl import keys
from acsf_torchrl.modules import FixedTaskWeights, SuccessorFeatureNet, make_actor
from acsf_torchrl.objectives import SFSACLoss
from tests.objectives.sfsac_cases import (
    ACT,
    GOAL,
    OBS,
    B,
    D,
    leaves,
    make_batch,
    make_loss,
)


class TestSFSACLossBadInputs:
    def test_psi_and_phi_dimension_mismatch(self) -> None:
        loss = make_loss(d=3)
        batch = make_batch(d=D)
        with pytest.raises(ValueError, match=r"successor_features.*\(2, 8, 3\).*D=4"):
            loss(batch)
        assert keys.PRIORITY not in batch.keys()

    def test_separate_entropy_needs_one_more_output(self) -> None:
        torch.manual_seed(0)
        actor = make_actor(OBS, GOAL, action_dim=ACT, num_cells=(8,))
        psi = SuccessorFeatureNet(OBS, ACT, GOAL, D, num_cells=(8,))  # no entropy component
        loss = SFSACLoss(actor, psi, entropy_in="separate")
        loss.updater = SoftUpdate(loss, tau=0.1)
        with pytest.raises(ValueError, match="5 outputs"):
            loss(make_batch())

    @pytest.mark.parametrize("w_net", [False, True])
    def test_task_weights_and_phi_dimension_mismatch(self, w_net: bool) -> None:
        loss = make_loss(w_net=w_net)
        batch = make_batch(with_w=not w_net)
        batch.set(("next", keys.FEATURES_LEAF), torch.randn(B, D + 1))
        with pytest.raises(ValueError, match=r"task_weights.*\(8, 4\).*features.*\(8, 5\)"):
            loss(batch)
        assert keys.PRIORITY not in batch.keys()

    @pytest.mark.parametrize("missing", [keys.GOAL, keys.TASK_WEIGHTS, ("next", keys.TERMINATED)])
    def test_missing_key(self, missing: str | tuple[str, str]) -> None:
        loss = make_loss()
        batch = make_batch().exclude(missing)
        with pytest.raises(KeyError, match=str(missing).replace("(", r"\(").replace(")", r"\)")):
            loss(batch)

    @pytest.mark.parametrize("key", [("next", keys.FEATURES_LEAF), ("next", keys.REWARD)])
    def test_nan_raises_before_anything_changes(self, key: tuple[str, str]) -> None:
        loss = make_loss()
        batch = make_batch()
        batch.get(key)[0, 0] = float("nan")
        params = loss.psi_network_params.clone()
        with pytest.raises(ValueError, match=rf"'{key[1]}'.*NaN"):
            loss(batch)
        assert keys.PRIORITY not in batch.keys()
        assert (loss.psi_network_params == params).all()

    def test_compiled_nan_check_stays_in_graph(self) -> None:
        # a Python `if` on a tensor value would split the compiled graph (the compile target of
        # issue 7): the finite checks must be graph-safe asserts that still fire
        from torch._dynamo.utils import counters

        loss = make_loss()
        batch = make_batch()
        torch._dynamo.reset()
        counters.clear()
        compiled = torch.compile(loss, backend="eager")  # dynamo only: no inductor build
        torch.manual_seed(0)
        want = loss(batch.clone())
        torch.manual_seed(0)
        got = compiled(batch.clone())
        breaks = [r.splitlines()[0] for r in counters["graph_break"]]
        assert not [r for r in breaks if "data-dependent" in r.lower()], breaks
        torch.testing.assert_close(got["loss_psi"], want["loss_psi"])
        batch.get(("next", keys.FEATURES_LEAF))[0, 0] = float("nan")
        with pytest.raises(RuntimeError, match=r"'features'.*NaN"):
            compiled(batch)
        torch._dynamo.reset()

    def test_terminated_shape(self) -> None:
        loss = make_loss()
        batch = make_batch()
        batch.set(("next", keys.TERMINATED), torch.zeros(B, 2, dtype=torch.bool))
        with pytest.raises(ValueError, match="terminated"):
            loss(batch)

    @pytest.mark.parametrize(
        ("kwargs", "match"),
        [
            ({"twin_rule": "max"}, "twin_rule"),
            ({"entropy_in": "reward"}, "entropy_in"),
            ({"train_task_weights": True}, "task_weight_network"),
            ({"psi_loss": "huber"}, "psi_loss"),
            ({"psi_loss": "task_metric", "loss_function": "smooth_l1"}, "quadratic.*'l2'"),
            ({"psi_loss": "q", "task_metric": torch.eye(D)}, "only used by"),
            ({"psi_loss": "task_metric", "task_metric": torch.ones(D, D + 1)}, r"square.*\(4, 5\)"),
            ({"psi_loss": "task_metric", "task_metric": torch.triu(torch.ones(D, D))}, "symmetric"),
            ({"entropy_loss": "apart"}, "entropy_loss"),
            ({"entropy_loss": "own", "entropy_in": "features"}, "needs entropy_in='separate'"),
        ],
    )
    def test_bad_options(self, kwargs: dict[str, object], match: str) -> None:
        with pytest.raises(ValueError, match=match):
            make_loss(**kwargs)

    def test_task_metric_of_the_wrong_size(self) -> None:
        loss = make_loss(psi_loss="task_metric", entropy_in="separate", task_metric=torch.eye(D))
        with pytest.raises(ValueError, match=r"task_metric has shape \(4, 4\).*\[5, 5\]"):
            loss(make_batch())

    def test_only_td0(self) -> None:
        from torchrl.objectives.utils import ValueEstimators

        with pytest.raises(NotImplementedError, match="TD0"):
            make_loss().make_value_estimator(ValueEstimators.TDLambda)


class TestSFSACLossRefusedBatches:
    """Batches that used to pass silently (or fail deep inside): refused, naming the key."""

    def test_int_terminated_is_refused(self) -> None:
        # ~ of an int is -1 - x: an int 0 would bootstrap with -gamma
        loss = make_loss()
        batch = make_batch()
        batch.set(("next", keys.TERMINATED), batch.get(("next", keys.TERMINATED)).long())
        with pytest.raises(TypeError, match=r"'terminated'.*torch.int64.*torch.bool"):
            loss(batch)
        assert keys.PRIORITY not in batch.keys()

    @pytest.mark.parametrize(
        "key", [keys.OBSERVATION, keys.ACTION, keys.GOAL, ("next", keys.OBSERVATION)]
    )
    def test_nan_in_any_input_is_refused(self, key: str | tuple[str, str]) -> None:
        loss = make_loss()
        batch = make_batch()
        batch.get(key)[1, 0] = float("nan")
        with pytest.raises(
            ValueError, match=rf"{key!r}.*NaN".replace("(", r"\(").replace(")", r"\)")
        ):
            loss(batch)
        assert keys.PRIORITY not in batch.keys()

    @pytest.mark.parametrize("key", [keys.OBSERVATION, ("next", keys.FEATURES_LEAF)])
    def test_float64_input_is_refused(self, key: str | tuple[str, str]) -> None:
        loss = make_loss()
        batch = make_batch()
        batch.set(key, batch.get(key).double())
        with pytest.raises(TypeError, match=r"float64, expected torch.float32"):
            loss(batch)

    def test_a_float64_loss_takes_float64_batches(self) -> None:
        loss = make_loss().double()
        batch = make_batch().apply(lambda x: x.double() if x.is_floating_point() else x)
        assert loss(batch)["loss_psi"].dtype == torch.float64

    def test_empty_batch_is_refused(self) -> None:
        with pytest.raises(ValueError, match=r"empty \(batch_size=\(0,\)\)"):
            make_loss()(make_batch(batch=0))


class TestSFSACLossEntropyScaleWarning:
    def test_warns_once_when_sum_w_is_not_one(self) -> None:
        loss = make_loss(entropy_in="features")
        batch = make_batch()
        with pytest.warns(UserWarning, match=r"sum\(w\).*alpha \* sum\(w\)"):
            loss(batch.clone())
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            loss(batch.clone())  # checked once

    @pytest.mark.parametrize(("entropy_in", "w_sum"), [("features", 1.0), ("separate", 3.0)])
    def test_silent_when_the_temperature_is_alpha(self, entropy_in: str, w_sum: float) -> None:
        loss = make_loss(entropy_in=entropy_in)
        batch = make_batch()
        w = torch.rand(B, D)
        batch.set(keys.TASK_WEIGHTS, w / w.sum(-1, keepdim=True) * w_sum)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            loss(batch)


class TestSFSACLossGoalFree:
    def test_goal_free_modules_and_fixed_weights(self) -> None:
        torch.manual_seed(0)
        actor = make_actor(OBS, 0, action_dim=ACT, num_cells=(16,))
        psi = SuccessorFeatureNet(OBS, ACT, 0, D, num_cells=(16,), entropy_component=True)
        w = FixedTaskWeights(torch.randn(D).tolist())
        loss = SFSACLoss(actor, psi, task_weight_network=w, entropy_in="separate")
        loss.make_value_estimator(gamma=0.9)
        loss._updater = SoftUpdate(loss, tau=0.1)
        assert keys.GOAL not in loss.in_keys
        batch = make_batch(with_w=False).exclude(keys.GOAL, ("next", keys.GOAL))
        out = loss(batch)
        assert torch.isfinite(out["loss_psi"]) and out["loss_psi"] > 0
        grads = torch.autograd.grad(out["loss_psi"], leaves(loss.psi_network_params))
        assert any(g.abs().sum() > 0 for g in grads)
