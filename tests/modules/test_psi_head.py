"""psi's heads: the Q-aligned one, psi = H(w) o, so that Q = psi . w = ||w|| o_1, and the
goal-centred one, psi = C(g)^-1 o, so that Q = -o_q (+ psi_H), in every path psi runs."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded
from torchrl.objectives import SoftUpdate

from acsf_torchrl import keys
from acsf_torchrl.modules import (
    GoalCentredHead,
    QAlignedHead,
    ReacherL2Features,
    ReacherL2TaskWeights,
    SuccessorFeatureNet,
    make_actor,
    stacked_forward,
)
from acsf_torchrl.modules.psi_baseline import BaselinedMLP, SuccessorBaseline, state_features
from acsf_torchrl.objectives import SFSACLoss
from acsf_torchrl.training.agent import make_agent_and_loss

OBS, ACT, GOAL, GAMMA = 8, 2, 2, 0.9


class _Fixed(torch.nn.Module):
    """Task weights that ignore the goal: ``w`` given."""

    def __init__(self, w: list[float]) -> None:
        super().__init__()
        self.w = w

    def forward(self, goal: torch.Tensor) -> torch.Tensor:
        return torch.tensor(self.w).expand(*goal.shape[:-1], len(self.w))


def goals(n: int = 32) -> torch.Tensor:
    return torch.rand(n, GOAL, generator=torch.Generator().manual_seed(0)) * 0.4 - 0.2


def head_psi(*, baseline: bool, head_class=QAlignedHead) -> SuccessorFeatureNet:
    torch.manual_seed(0)
    b = None
    if baseline:
        b = SuccessorBaseline(
            state_features(ReacherL2Features()), 4, gamma=GAMMA, extra=1, reads="goal"
        )
    head = head_class(ReacherL2TaskWeights().module, extra=1)
    return SuccessorFeatureNet(
        OBS, ACT, GOAL, 4, num_cells=(16,), entropy_component=True, baseline=b, head=head
    )


def batch(n: int = 16) -> TensorDict:
    """Random transitions toward goals in the reacher's range, eq. 8's raw features attached."""
    g = torch.Generator().manual_seed(1)
    obs, next_obs = torch.randn(n, OBS, generator=g) * 0.1, torch.randn(n, OBS, generator=g) * 0.1
    flags = {k: torch.zeros(n, 1, dtype=torch.bool) for k in (keys.TERMINATED, keys.DONE)}
    now = {keys.OBSERVATION: obs, keys.ACTION: torch.rand(n, ACT, generator=g) * 2 - 1}
    td = TensorDict(
        {**now, keys.GOAL: goals(n), "next": {keys.OBSERVATION: next_obs, **flags}}, [n]
    )
    return ReacherL2Features()(td)


class TestQAlignedHead:
    @pytest.mark.parametrize("extra", [0, 1])
    def test_q_reads_the_first_output_alone(self, extra: int) -> None:
        head = QAlignedHead(ReacherL2TaskWeights().module, extra=extra)
        g = goals()
        o = torch.randn(3, len(g), 4 + extra)  # three twins' outputs, one frame per goal
        psi = head(o, g)
        w = head.weights(g)
        torch.testing.assert_close((psi * w).sum(-1), w.norm(dim=-1) * o[..., 0])
        # moving any other output leaves Q alone, and moves psi
        moved = o.clone()
        moved[..., 1:] += 1.0
        torch.testing.assert_close((head(moved, g) * w).sum(-1), (psi * w).sum(-1))
        assert (head(moved, g) - psi).abs().max() > 0.5

    def test_is_an_orthogonal_involution(self) -> None:
        head = QAlignedHead(ReacherL2TaskWeights().module, extra=1)
        g, o = goals(), torch.randn(len(goals()), 5)
        psi = head(o, g)
        torch.testing.assert_close(head(psi, g), o)  # its own inverse
        torch.testing.assert_close(psi.norm(dim=-1), o.norm(dim=-1))  # lengths kept
        first = head(torch.eye(5)[0].expand(len(g), 5), g)  # e_1 -> w / ||w||
        w = head.weights(g)
        torch.testing.assert_close(first, w / w.norm(dim=-1, keepdim=True))

    def test_weights_along_the_first_axis_give_the_identity(self) -> None:
        for w in ([2.0, 0.0, 0.0], [1.0, 1e-9, 0.0]):
            o = torch.randn(4, 3)
            out = QAlignedHead(_Fixed(w))(o, torch.zeros(4, GOAL))
            assert torch.isfinite(out).all()
            torch.testing.assert_close(out, o)

    def test_refuses_task_weights_it_could_train(self) -> None:
        with pytest.raises(ValueError, match=r"closed form.*\['weight', 'bias'\]"):
            QAlignedHead(torch.nn.Linear(GOAL, 4))
        with pytest.raises(ValueError, match="extra must be >= 0, got -1"):
            QAlignedHead(ReacherL2TaskWeights().module, extra=-1)
        head = QAlignedHead(ReacherL2TaskWeights().module)  # 4 weights, psi has 5 outputs
        with pytest.raises(ValueError, match="the head's w has 4 entries, psi 5 outputs"):
            SuccessorFeatureNet(OBS, ACT, GOAL, 4, entropy_component=True, head=head)
        with pytest.raises(ValueError, match="needs goal_dim > 0"):
            SuccessorFeatureNet(OBS, ACT, 0, 4, head=head)


class TestGoalCentredHead:
    @pytest.mark.parametrize("extra", [0, 1])
    def test_q_is_minus_the_offset_output(self, extra: int) -> None:
        head = GoalCentredHead(ReacherL2TaskWeights().module, extra=extra)
        g = goals()
        o = torch.randn(3, len(g), 4 + extra)  # three twins' outputs against one goal each
        psi = head(o, g)
        q = (psi * head.weights(g)).sum(-1)
        torch.testing.assert_close(q, -o[..., 3] + (o[..., 4] if extra else 0.0))
        moved = o.clone()
        moved[..., :3] += 1.0  # the constant's and the offset's outputs: Q stays, psi moves
        torch.testing.assert_close((head(moved, g) * head.weights(g)).sum(-1), q)
        assert (head(moved, g) - psi).abs().max() > 0.5
        torch.testing.assert_close(head.centre(psi, g), o)

    def test_is_eq8s_psi_of_the_offset_from_the_goal(self) -> None:
        """On one fixed trajectory, C(g) of eq. 8's discounted feature sum is the discounted sum
        of the features of mu - g; their Q is minus the discounted squared distance."""
        g = goals(4)
        mu = torch.randn(10, 1, GOAL) * 0.1  # 10 steps, the same path for every goal
        disc = GAMMA ** torch.arange(10.0).view(10, 1, 1)

        def features(x):
            return torch.cat([torch.ones_like(x[..., :1]), x, (x * x).sum(-1, keepdim=True)], -1)

        psi = (disc * features(mu.expand(10, len(g), GOAL))).sum(0)
        centred = (disc * features(mu - g)).sum(0)
        head = GoalCentredHead(ReacherL2TaskWeights().module)
        torch.testing.assert_close(head.centre(psi, g), centred)
        torch.testing.assert_close(head(centred, g), psi)
        dist2 = (disc[..., 0] * ((mu - g) ** 2).sum(-1)).sum(0)
        torch.testing.assert_close((psi * head.weights(g)).sum(-1), -dist2)

    def test_refuses_other_task_weights(self) -> None:
        with pytest.raises(ValueError, match=r"needs eq\. 8's task weights"):
            GoalCentredHead(_Fixed([1.0, 0.0, 0.0, -1.0]))
        with pytest.raises(ValueError, match=r"closed form.*\['weight', 'bias'\]"):
            GoalCentredHead(torch.nn.Linear(GOAL, 4))


HEADS = [QAlignedHead, GoalCentredHead]


class TestPsiWithTheHead:
    @pytest.mark.parametrize("head_class", HEADS)
    @pytest.mark.parametrize("baseline", [False, True])
    def test_module_and_batched_twins_agree(self, baseline: bool, head_class) -> None:
        psi = head_psi(baseline=baseline, head_class=head_class)
        assert isinstance(psi.module, BaselinedMLP) and psi.module.head is not None
        other = head_psi(baseline=baseline, head_class=head_class)
        for p in other.parameters():
            p.data.normal_()
        twins = TensorDict.from_modules(psi, other, as_module=False)
        td = batch()
        out = stacked_forward(psi)(td.select(*psi.in_keys), twins)[keys.SUCCESSOR_FEATURES]
        for i, module in enumerate((psi, other)):
            torch.testing.assert_close(out[i], module(td.clone())[keys.SUCCESSOR_FEATURES])

    @pytest.mark.parametrize("head_class", HEADS)
    @pytest.mark.parametrize("deactivate_vmap", [False, True])
    def test_the_loss_q_is_the_heads_q_output(self, deactivate_vmap, head_class) -> None:
        psi = head_psi(baseline=True, head_class=head_class)
        actor = make_actor(OBS, GOAL, action_dim=ACT, num_cells=(16,))
        loss = SFSACLoss(
            actor,
            psi,
            task_weight_network=ReacherL2TaskWeights(),
            entropy_in="separate",
            psi_loss="task_metric",
            twin_rule="q",
            deactivate_vmap=deactivate_vmap,
        )
        loss.make_value_estimator(gamma=GAMMA)
        loss._test_updater = SoftUpdate(loss, tau=0.1)  # silences the target-net warning
        td = batch()
        got = loss._vmap_psi(td.select(*psi.in_keys), loss.psi_network_params)
        q = got[keys.SUCCESSOR_FEATURES] * loss.psi_network.module.head.weights(td[keys.GOAL])
        with loss.psi_network_params[0].to_module(psi):  # the loss's first twin
            mlp_out = psi.module.mlp(td[keys.OBSERVATION], td[keys.ACTION], td[keys.GOAL])
        w = psi.module.head.weights(td[keys.GOAL])
        # the goal's baseline is worth 0 in Q (phi(g) . w(g) = 0): Q = ||w|| o_1, or -o_q + psi_H
        if head_class is QAlignedHead:
            expected = w.norm(dim=-1) * mlp_out[:, 0]
        else:
            expected = -mlp_out[:, 3] + mlp_out[:, 4]
        torch.testing.assert_close(q.sum(-1)[0], expected)
        out = loss(td)
        (out["loss_psi"] + out["loss_actor"]).backward()
        grads = [p.grad for p in loss.psi_network_params.values(True, True) if p.requires_grad]
        assert all(torch.isfinite(g).all() for g in grads) and any(g.abs().sum() > 0 for g in grads)


class TestAgentOption:
    def test_builds_the_head_on_eq8_and_refuses_other_weights(self) -> None:
        action_spec = Bounded(-1.0, 1.0, shape=(ACT,))
        common = {"observation_dim": OBS, "goal_dim": GOAL, "feature_dim": 4}
        for name, head_class in (("q_aligned", QAlignedHead), ("goal_centred", GoalCentredHead)):
            _, loss = make_agent_and_loss(
                "acsf",
                action_spec=action_spec,
                task_weights=ReacherL2TaskWeights(),
                psi_head=name,
                num_cells=(16,),
                **common,
            )
            assert isinstance(loss.psi_network.module.head, head_class)
        _, plain = make_agent_and_loss(
            "acsf", action_spec=action_spec, task_weights=ReacherL2TaskWeights(), **common
        )
        assert getattr(plain.psi_network.module, "head", None) is None
        with pytest.raises(
            ValueError, match=r"psi_head must be one of \('plain', 'q_aligned', 'goal_centred'\)"
        ):
            make_agent_and_loss("acsf", action_spec=action_spec, psi_head="aligned", **common)
        with pytest.raises(ValueError, match="fixed task weights of the goal"):
            make_agent_and_loss("acsf", action_spec=action_spec, psi_head="q_aligned", **common)
