"""Tests for acsf_torchrl.objectives.SFSACLoss."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives import SoftUpdate

from acsf_torchrl import keys
from acsf_torchrl.objectives import SFSACLoss
from acsf_torchrl.objectives.functional import select_twin, successor_q
from tests.objectives.sfsac_cases import (
    ACT,
    GOAL,
    OBS,
    B,
    D,
    assert_same_as_sac,
    leaves,
    make_batch,
    make_loss,
    sac_pair,
)

RULES = ("feature_mean", "q", "elementwise")
PLACEMENTS = ("features", "separate")
PSI_LOSSES = ("per_feature", "q", "task_metric")


class TestSFSACLossReductionToSAC:
    """D = 1, phi = r, w = 1, entropy in features, element-wise min: exactly SACLoss("l2")."""

    @pytest.mark.parametrize("fixed_alpha", [False, True])
    @pytest.mark.parametrize("psi_loss", PSI_LOSSES)
    def test_losses_gradients_and_priority_equal_sac(
        self, fixed_alpha: bool, psi_loss: str
    ) -> None:
        sac, sf = sac_pair(
            alpha_init=0.7, fixed_alpha=fixed_alpha, psi_loss=psi_loss, entropy_in="features"
        )
        batch = make_batch(d=1, batch=16, reward_features=True)
        assert batch.get(("next", keys.TERMINATED)).any()  # both branches of the bootstrap
        assert_same_as_sac(sac, sf, batch)


class TestSFSACLossGradients:
    @pytest.mark.parametrize("twin_rule", RULES)
    @pytest.mark.parametrize("entropy_in", PLACEMENTS)
    def test_each_loss_reaches_only_its_parameters(self, twin_rule: str, entropy_in: str) -> None:
        loss = make_loss(
            w_net=True, train_task_weights=True, twin_rule=twin_rule, entropy_in=entropy_in
        )
        out = loss(make_batch(with_w=False))
        groups = {
            "actor": leaves(loss.actor_network_params),
            "psi": leaves(loss.psi_network_params),
            "alpha": [loss.log_alpha],
            "w": leaves(loss.task_weight_network_params),
        }
        expected = {
            "loss_psi": {"psi"},
            "loss_actor": {"actor"},
            "loss_alpha": {"alpha"},
            "loss_task_weights": {"w"},
        }
        assert {k for k in out.keys() if k.startswith("loss_")} == set(expected)
        for name, owners in expected.items():
            reached = set()
            for group, params in groups.items():
                grads = torch.autograd.grad(out[name], params, retain_graph=True, allow_unused=True)
                if any(g is not None and g.abs().sum() > 0 for g in grads):
                    reached.add(group)
            assert reached == owners, name
        for k in ("alpha", "entropy", "q_value", "psi_td_error"):
            assert not out[k].requires_grad

    def test_targets_and_frozen_task_weights_get_no_gradient(self) -> None:
        loss = make_loss(w_net=True)
        assert not any(p.requires_grad for p in leaves(loss.target_psi_network_params))
        assert not any(p.requires_grad for p in leaves(loss.task_weight_network_params))
        n_params = len(list(loss.parameters()))
        assert (
            n_params
            == len(leaves(loss.actor_network_params)) + len(leaves(loss.psi_network_params)) + 1
        )
        out = loss(make_batch(with_w=False))
        sum(v for k, v in out.items() if k.startswith("loss_")).backward()
        assert all(p.grad is None for p in leaves(loss.target_psi_network_params))
        assert all(p.grad is not None for p in leaves(loss.psi_network_params))

    def test_actor_reads_the_psi_parameters_after_each_step_and_cast(self) -> None:
        # the actor's detached psi parameters are made once (cached): they must follow the
        # optimiser's in-place steps and a cast that replaces the tensors
        loss, batch = make_loss(), make_batch()
        optimizer = torch.optim.Adam(loss.parameters(), lr=0.1)
        for _ in range(2):
            out = loss(batch.clone())
            optimizer.zero_grad()
            sum(v for k, v in out.items() if k.startswith("loss_")).backward()
            optimizer.step()
        fresh = make_loss()
        fresh.load_state_dict(loss.state_dict())
        torch.manual_seed(0)
        after = loss(batch.clone())["q_value"]
        torch.manual_seed(0)
        torch.testing.assert_close(after, fresh(batch.clone())["q_value"])
        loss.double()
        out = loss(batch.clone().apply(lambda t: t.double() if t.is_floating_point() else t))
        assert out["q_value"].dtype == torch.float64

    def test_soft_update_moves_targets(self) -> None:
        loss = make_loss(updater=False)
        updater = SoftUpdate(loss, tau=0.25)
        target_before = leaves(loss.target_psi_network_params.clone())
        with torch.no_grad():
            for p in leaves(loss.psi_network_params):
                p.add_(1.0)
        updater.step()
        for before, after in zip(
            target_before, leaves(loss.target_psi_network_params), strict=True
        ):
            torch.testing.assert_close(after, before + 0.25)


class TestSFSACLossKeys:
    def test_set_keys_round_trip_and_rejects_unknown_names(self) -> None:
        loss = make_loss()
        loss.set_keys(features="phi", terminated="term", priority="prio")
        assert (loss.tensor_keys.features, loss.tensor_keys.terminated) == ("phi", "term")
        assert ("next", "phi") in loss.in_keys and ("next", "term") in loss.in_keys
        loss.set_keys(features=None, terminated=None, priority=None)
        assert loss.tensor_keys == SFSACLoss.default_keys()
        with pytest.raises(ValueError, match="not_a_key"):
            loss.set_keys(not_a_key="x")

    def test_renamed_keys_give_the_same_losses(self) -> None:
        renamed = make_loss()
        renamed.set_keys(features="phi", terminated="term", task_weights="w", priority="prio")
        default = make_loss()
        batch = make_batch()
        moved = batch.clone()
        moved.rename_key_(("next", keys.FEATURES_LEAF), ("next", "phi"))
        moved.rename_key_(("next", keys.TERMINATED), ("next", "term"))
        moved.rename_key_(keys.TASK_WEIGHTS, "w")
        torch.manual_seed(3)
        out_default = default(batch)
        torch.manual_seed(3)
        out_renamed = renamed(moved)
        for k in ("loss_psi", "loss_actor", "loss_alpha"):
            torch.testing.assert_close(out_renamed[k], out_default[k])
        torch.testing.assert_close(moved["prio"], batch[keys.PRIORITY])

    @pytest.mark.parametrize("w_net", [False, True])
    def test_input_unchanged_but_priority(self, w_net: bool) -> None:
        loss = make_loss(w_net=w_net)
        batch = make_batch(with_w=not w_net)
        before = batch.clone()
        loss(batch)
        assert set(batch.keys(True, True)) == set(before.keys(True, True)) | {keys.PRIORITY}
        assert (batch.exclude(keys.PRIORITY) == before).all()
        assert batch[keys.PRIORITY].shape == (B,)

    def test_next_goal_falls_back_on_goal(self) -> None:
        loss = make_loss()
        batch = make_batch()
        torch.manual_seed(0)
        out = loss(batch.clone())
        torch.manual_seed(0)
        out_no_next_goal = loss(batch.exclude(("next", keys.GOAL)))
        torch.testing.assert_close(out_no_next_goal["loss_psi"], out["loss_psi"])


class TestSFSACLossOptions:
    def test_priority_weights_reweight_the_batch(self) -> None:
        loss = make_loss(alpha_init=0.5)  # log(alpha) != 0, so loss_alpha is not 0
        batch = make_batch()

        def losses(weights: torch.Tensor | None) -> TensorDict:
            td = batch.clone()
            if weights is not None:
                td.set(keys.PRIORITY_WEIGHT, weights)
            torch.manual_seed(0)
            return loss(td)

        plain = losses(None)
        uniform, skewed = losses(torch.full((B,), 3.0)), losses(torch.eye(B)[0])
        for k in ("loss_psi", "loss_actor", "loss_alpha"):
            torch.testing.assert_close(uniform[k], plain[k])
            assert not torch.allclose(skewed[k], plain[k])

    def test_select_out_keys_as_sac_loss(self) -> None:
        loss = make_loss()
        batch = make_batch()
        torch.manual_seed(0)
        full = loss(batch.clone())
        loss.select_out_keys("loss_actor", "loss_psi")
        assert loss.out_keys == ["loss_actor", "loss_psi"]
        torch.manual_seed(0)
        out = loss(batch.clone())
        assert set(out.keys()) == {"loss_actor", "loss_psi"}
        torch.testing.assert_close(out["loss_psi"], full["loss_psi"])

    def test_pseudo_vmap_matches_vmap(self) -> None:
        batch = make_batch()
        torch.manual_seed(0)
        out = make_loss()(batch.clone())
        torch.manual_seed(0)
        out_loop = make_loss(deactivate_vmap=True)(batch.clone())
        for k in ("loss_psi", "loss_actor", "loss_alpha", "q_value"):
            torch.testing.assert_close(out_loop[k], out[k])


class TestSFSACLossTarget:
    @pytest.mark.parametrize(
        ("rule", "expected"),
        [("feature_mean", [1.0, 1.0]), ("q", [0.0, 3.0]), ("elementwise", [0.0, 1.0])],
    )
    def test_twin_rules_select_differently(self, rule: str, expected: list[float]) -> None:
        psi = torch.tensor([[[0.0, 3.0]], [[1.0, 1.0]]])  # [twins=2, B=1, D=2]
        w = torch.tensor([[1.0, -1.0]])  # Q_1 = -3 < Q_2 = 0; mean_1 = 1.5 > mean_2 = 1
        torch.testing.assert_close(select_twin(psi, w, rule), torch.tensor([expected]))

    def test_elementwise_is_pessimistic_in_q_only_for_nonnegative_weights(self) -> None:
        torch.manual_seed(0)
        psi = torch.randn(2, 64, 3)
        w_pos = torch.rand(64, 3)
        q_min = successor_q(psi, w_pos).min(0).values
        assert (successor_q(select_twin(psi, w_pos, "elementwise"), w_pos) <= q_min + 1e-6).all()
        # a negative weight flips it: the per-feature minimum is then the optimistic value
        psi = torch.tensor([[[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]]])
        w_neg = torch.tensor([[-1.0, -1.0, 0.0]])
        q_twins = successor_q(psi, w_neg)  # both -1
        q_elementwise = successor_q(select_twin(psi, w_neg, "elementwise"), w_neg)  # 0
        assert (q_elementwise > q_twins.max(0).values).all()

    def test_bootstrap_only_on_terminated(self) -> None:
        loss = make_loss()
        batch = make_batch()
        batch.set(("next", keys.TRUNCATED), torch.ones(B, 1, dtype=torch.bool))
        batch.set(("next", keys.DONE), torch.ones(B, 1, dtype=torch.bool))

        def psi_loss(td: TensorDict) -> torch.Tensor:
            torch.manual_seed(0)
            return loss(td.clone())["loss_psi"]

        for terminated, depends_on_target in ((False, True), (True, False)):
            batch.set(("next", keys.TERMINATED), torch.full((B, 1), terminated))
            before = psi_loss(batch)
            saved = loss.target_psi_network_params.clone()
            loss.target_psi_network_params.data.apply_(lambda x: x + 1.0)
            changed = not torch.allclose(psi_loss(batch), before)
            loss.target_psi_network_params.data.update_(saved.data)
            assert changed == depends_on_target


GAMMA_1, ALPHA_1 = 0.5, 0.5  # the one-state problem's discount and (fixed) temperature
PHI_1, W_1 = torch.tensor([1.0, -2.0, 0.5]), torch.tensor([1.0, 0.5, 2.0])


def train_one_state(**kwargs) -> tuple[SFSACLoss, torch.Tensor, torch.Tensor]:
    """psi trained on one state with constant phi, fixed policy and alpha; returns the loss,
    the learned psi (mean over twins and batch) and the policy's entropy there."""
    n = 128
    loss = make_loss(d=3, updater=False, alpha_init=ALPHA_1, fixed_alpha=True, **kwargs)
    loss.make_value_estimator(gamma=GAMMA_1)
    updater = SoftUpdate(loss, tau=0.2)
    obs, goal = torch.ones(n, OBS), torch.full((n, GOAL), 0.5)
    batch = TensorDict(
        {
            keys.OBSERVATION: obs,
            keys.GOAL: goal,
            keys.TASK_WEIGHTS: W_1.expand(n, 3),
            "next": {
                keys.OBSERVATION: obs,
                keys.FEATURES_LEAF: PHI_1.expand(n, 3),
                keys.TERMINATED: torch.zeros(n, 1, dtype=torch.bool),
            },
        },
        batch_size=[n],
    )
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        big = TensorDict({keys.OBSERVATION: torch.ones(1, OBS), keys.GOAL: goal[:1]}, [1])
        entropy = -loss.actor_network(big.expand(20000).clone())[keys.SAMPLE_LOG_PROB].mean()
    optim = torch.optim.Adam(loss.psi_network_params.values(True, True), lr=2e-2)
    torch.manual_seed(0)
    for _ in range(250):
        batch.set(keys.ACTION, torch.rand(n, ACT) * 2 - 1)
        optim.zero_grad()
        loss(batch)["loss_psi"].backward()
        optim.step()
        updater.step()
    with torch.no_grad():
        psi = loss._vmap_psi(batch.select(*loss.psi_network.in_keys), loss.psi_network_params)
    return loss, psi[keys.SUCCESSOR_FEATURES].mean((0, 1)), entropy


class TestSFSACLossConvergence:
    """One state, constant phi, fixed policy and alpha: psi has a closed form."""

    @pytest.mark.parametrize("twin_rule", RULES)
    @pytest.mark.parametrize("entropy_in", PLACEMENTS)
    def test_psi_converges_to_closed_form(self, twin_rule: str, entropy_in: str) -> None:
        _, learned, entropy = train_one_state(twin_rule=twin_rule, entropy_in=entropy_in)
        # eq. 5 with one state: psi = (phi + gamma * alpha * H) / (1 - gamma) for the bonus in
        # every feature; separate: psi = phi / (1 - gamma), psi_H = gamma * alpha * H / (1 - gamma)
        bonus = GAMMA_1 * ALPHA_1 * entropy / (1 - GAMMA_1)
        if entropy_in == "features":
            expected = PHI_1 / (1 - GAMMA_1) + bonus
        else:
            expected = torch.cat([PHI_1 / (1 - GAMMA_1), bonus.reshape(1)])
        torch.testing.assert_close(learned, expected, atol=0.03, rtol=0.0)

    @pytest.mark.parametrize("psi_loss", ["q", "task_metric"])
    @pytest.mark.parametrize("entropy_in", PLACEMENTS)
    def test_q_converges_to_closed_form(self, psi_loss: str, entropy_in: str) -> None:
        # Q-space losses train psi only along w (one task here): Q has the closed form
        _, learned, entropy = train_one_state(
            twin_rule="q", entropy_in=entropy_in, psi_loss=psi_loss
        )
        # the bonus enters Q with weight sum(w) (every feature) or 1 (separate)
        k = W_1.sum() if entropy_in == "features" else 1.0
        expected = ((PHI_1 * W_1).sum() + GAMMA_1 * ALPHA_1 * entropy * k) / (1 - GAMMA_1)
        torch.testing.assert_close(successor_q(learned, W_1), expected, atol=0.1, rtol=0.0)


class TestSFSACLossPsiLoss:
    """The error e = psi - y weighed per feature (eq. 12), in Q, or in the task metric."""

    @staticmethod
    def psi_and_target(loss: SFSACLoss, batch: TensorDict) -> tuple[torch.Tensor, torch.Tensor]:
        phi, w = batch.get(("next", keys.FEATURES_LEAF)), batch.get(keys.TASK_WEIGHTS)
        torch.manual_seed(0)
        target = loss._psi_target(batch, phi, w)
        td = batch.select(*loss.psi_network.in_keys)
        psi = loss._vmap_psi(td, loss.psi_network_params)[keys.SUCCESSOR_FEATURES]
        return psi.detach(), target

    @pytest.mark.parametrize("entropy_in", PLACEMENTS)
    def test_losses_match_their_equations(self, entropy_in: str) -> None:
        batch = make_batch(batch=32)
        w = batch.get(keys.TASK_WEIGHTS)
        if entropy_in == "separate":  # psi_H weighs 1 in Q and in M
            w = torch.cat([w, torch.ones(32, 1)], -1)
        losses = {}
        for psi_loss in PSI_LOSSES:
            loss = make_loss(twin_rule="q", entropy_in=entropy_in, psi_loss=psi_loss)
            psi, target = self.psi_and_target(loss, batch)
            e = psi - target  # [twins, B, D']
            own = (e * w).sum(-1).pow(2)  # (e . w_b)^2
            others = torch.einsum("nbi,ci->nbc", e, w).pow(2).mean(-1)  # e^T (W^T W / B) e
            expected = {
                "per_feature": e.pow(2).mean(-1),
                "q": own,
                "task_metric": 0.5 * (own + others),
            }[psi_loss]
            torch.manual_seed(0)
            losses[psi_loss] = loss(batch.clone())["loss_psi"]
            torch.testing.assert_close(losses[psi_loss], expected.sum(0).mean())
        assert len({round(v.item(), 6) for v in losses.values()}) == 3

    @pytest.mark.parametrize("psi_loss", ["q", "task_metric"])
    def test_own_entropy_loss_regresses_psi_h_apart(self, psi_loss: str) -> None:
        batch = make_batch(batch=32)
        w = batch.get(keys.TASK_WEIGHTS)
        loss = make_loss(
            twin_rule="q", entropy_in="separate", psi_loss=psi_loss, entropy_loss="own"
        )
        psi, target = self.psi_and_target(loss, batch)
        e, e_h = (psi - target)[..., :D], (psi - target)[..., D]
        own = (e * w).sum(-1).pow(2)
        others = torch.einsum("nbi,ci->nbc", e, w).pow(2).mean(-1)  # M over w alone
        features = own if psi_loss == "q" else 0.5 * (own + others)
        torch.manual_seed(0)
        got = loss(batch.clone())["loss_psi"]
        torch.testing.assert_close(got, (features + e_h.pow(2)).sum(0).mean())
        in_q = make_loss(twin_rule="q", entropy_in="separate", psi_loss=psi_loss)
        torch.manual_seed(0)
        assert not torch.allclose(in_q(batch.clone())["loss_psi"], got)

    def test_given_metric_equals_the_batch_estimate_on_that_batch(self) -> None:
        batch = make_batch(batch=32)
        w = batch.get(keys.TASK_WEIGHTS)
        given = make_loss(psi_loss="task_metric", task_metric=w.T @ w / 32)
        estimated = make_loss(psi_loss="task_metric")
        torch.manual_seed(0)
        want = estimated(batch.clone())["loss_psi"]
        torch.manual_seed(0)
        torch.testing.assert_close(given(batch.clone())["loss_psi"], want)
        # another metric gives another loss: the given one is really used
        other = make_loss(psi_loss="task_metric", task_metric=torch.eye(D))
        torch.manual_seed(0)
        assert not torch.allclose(other(batch.clone())["loss_psi"], want)

    def test_q_space_losses_leave_the_null_space_of_w_untrained(self) -> None:
        # one task in the batch: an error orthogonal to w costs nothing in Q space
        loss = make_loss(d=2, twin_rule="q", psi_loss="q")
        batch = make_batch(d=2)
        batch.set(keys.TASK_WEIGHTS, torch.tensor([[1.0, 0.0]]).expand(B, 2).clone())
        psi, _ = self.psi_and_target(loss, batch)
        grads = torch.autograd.grad(
            loss(batch.clone())["loss_psi"], leaves(loss.psi_network_params)
        )
        last_bias = next(g for g in reversed(grads) if g.ndim == 2 and g.shape[-1] == 2)
        assert last_bias[:, 1].abs().max() == 0 and last_bias[:, 0].abs().max() > 0
        assert psi.shape[-1] == 2
