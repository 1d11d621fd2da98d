from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import Bounded
from torchrl.envs import TransformedEnv
from torchrl.modules import Delta, ProbabilisticActor

from acsf_torchrl.envs import FeatureTransform, make_multigoal_reacher
from acsf_torchrl.modules import (
    ReacherL2Features,
    ReacherL2TaskWeights,
    SuccessorFeatureNet,
    make_actor,
)
from acsf_torchrl.objectives import SFSACLoss
from acsf_torchrl.transfer import GPIPolicy, TwinSuccessorFeatures

S, A, D, L, GAMMA = 6, 3, 3, 4, 0.9  # states, actions, features, library size, discount


# ---------------------------------------------------------------- a tabular toy with exact psi
class _PolicyTable(nn.Module):
    def __init__(self, table: torch.Tensor) -> None:
        super().__init__()
        self.register_buffer("table", table)  # [L, S] action of policy i in state s

    def forward(self, obs: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return self.table[goal.argmax(-1), obs.argmax(-1)].unsqueeze(-1).float()


class _PsiTable(nn.Module):
    def __init__(self, psi: torch.Tensor) -> None:
        super().__init__()
        self.register_buffer("psi", psi)  # [L, S, A, D]

    def forward(self, obs: torch.Tensor, action: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        a = action.squeeze(-1).round().long()
        return self.psi[goal.argmax(-1), obs.argmax(-1), a]


def _toy(seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    P = torch.rand(S, A, S, generator=g) ** 4
    P = (P / P.sum(-1, keepdim=True)).double()
    phi = torch.randn(S, A, D, generator=g, dtype=torch.float64)
    policies = torch.randint(A, (L, S), generator=g)
    w = torch.randn(D, generator=g, dtype=torch.float64)
    return P, phi, policies, w


def _successor_features(P, phi, policy):
    """Exact psi^pi(s, a) = phi(s, a) + gamma sum_s' P(s'|s, a) psi^pi(s', pi(s'))."""
    rows = torch.arange(S)
    P_pi, phi_pi = P[rows, policy], phi[rows, policy]  # [S, S'], [S, D]
    psi_v = torch.linalg.solve(torch.eye(S, dtype=P.dtype) - GAMMA * P_pi, phi_pi)
    return phi + GAMMA * torch.einsum("sat,td->sad", P, psi_v)


def _gpi_on_toy(P, phi, policies, w, *, twin_offset: float = 1.0, **kwargs):
    psi = torch.stack([_successor_features(P, phi, pi) for pi in policies])  # [L, S, A, D]
    actor = ProbabilisticActor(
        TensorDictModule(
            _PolicyTable(policies), in_keys=["observation", "goal"], out_keys=["param"]
        ),
        in_keys=["param"],
        distribution_class=Delta,
        spec=Bounded(0.0, A - 1.0, (1,)),
    )
    module = TensorDictModule(
        _PsiTable(psi.float()),
        in_keys=["observation", "action", "goal"],
        out_keys=["successor_features"],
    )
    # twin 2 is psi + |offset| on every feature: with w's signs mixed, min over twins of psi.w
    # picks per-(s, a) whichever is lower, so give twin 2 a value that is always higher.
    own = TensorDict.from_module(module)
    higher = own.clone()
    higher["module", "psi"] = (psi + twin_offset * torch.sign(w)).float()
    critic = TwinSuccessorFeatures(module, params=torch.stack([own, higher]))
    gpi = GPIPolicy(actor, critic, torch.eye(L), task_weights=w.float(), num_samples=0, **kwargs)
    return gpi, psi


class TestGPIPolicyToy:
    def test_picks_the_best_library_action_and_improves_on_every_policy(self):
        P, phi, policies, w = _toy()
        gpi, psi = _gpi_on_toy(P, phi, policies, w)
        out = gpi(TensorDict(observation=torch.eye(S), batch_size=[S]))
        chosen = out["action"].squeeze(-1).round().long()

        q = psi @ w  # [L, S, A]: Q_i(s, a) on the new task (eq. 4)
        rows = torch.arange(S)
        proposed = policies.T  # [S, L]: the action each library policy proposes
        value_of_proposal = q[:, rows[:, None], proposed].max(0).values  # [S, L]
        expected = proposed[rows, value_of_proposal.argmax(-1)]
        assert torch.equal(chosen, expected)
        torch.testing.assert_close(
            out["gpi_value"].double(), value_of_proposal.max(-1).values, atol=1e-5, rtol=0
        )
        assert torch.equal(policies[out["gpi_index"], rows], chosen)  # the proposer's action

        # GPI theorem, numerically: Q^GPI(s, a) >= max_i Q^{pi_i}(s, a) everywhere
        q_gpi = _successor_features(P, phi, chosen) @ w
        q_max = q.max(0).values
        assert (q_gpi >= q_max - 1e-9).all()
        v_gpi, v_best = q_gpi[rows, chosen], q[:, rows, policies].diagonal(dim1=0, dim2=1)
        assert (v_gpi >= v_best.max(-1).values - 1e-9).all()
        assert (v_gpi > v_best.max(-1).values + 1e-6).any()  # strictly better somewhere

    def test_twins_are_reduced_by_min(self):
        P, phi, policies, w = _toy(seed=1)
        gpi, psi = _gpi_on_toy(P, phi, policies, w)
        actions = torch.arange(A, dtype=torch.float32).reshape(A, 1, 1).expand(A, S, 1)
        q = gpi.q_values(torch.eye(S), actions)  # [L, C = A, S]
        torch.testing.assert_close(q.double(), (psi @ w).transpose(1, 2), atol=1e-5, rtol=0)

    def test_top_k_keeps_the_guarantee(self):
        P, phi, policies, w = _toy(seed=2)
        gpi, psi = _gpi_on_toy(P, phi, policies, w, top_k=1)
        assert gpi.num_candidates == 1
        out = gpi(TensorDict(observation=torch.eye(S), batch_size=[S]))
        chosen = out["action"].squeeze(-1).round().long()
        q = psi @ w
        rows = torch.arange(S)
        v_best = q[:, rows, policies].diagonal(dim1=0, dim2=1).max(-1)  # [S]
        assert torch.equal(chosen, policies[v_best.indices, rows])  # the best policy's action
        q_gpi = _successor_features(P, phi, chosen) @ w
        assert (q_gpi[rows, chosen] >= v_best.values - 1e-9).all()

    def test_uniform_candidates_reach_the_argmax_over_all_actions(self):
        P, phi, policies, w = _toy(seed=3)
        torch.manual_seed(0)  # 64 uniform draws cover the A = 3 actions (rounded)
        spec = Bounded(-0.49, A - 0.51, (1,))
        gpi, psi = _gpi_on_toy(P, phi, policies, w, num_uniform=64, action_spec=spec)
        library_only, _ = _gpi_on_toy(P, phi, policies, w)
        assert gpi.num_candidates == library_only.num_candidates + 64
        obs = TensorDict(observation=torch.eye(S), batch_size=[S])
        out, proposals = gpi(obs.clone()), library_only(obs.clone())
        chosen = out["action"].squeeze(-1).round().long()

        q = psi @ w  # [L, S, A]
        rows = torch.arange(S)
        best = q.max(0)  # max_i Q_i(s, a): [S, A]
        assert torch.equal(chosen, best.values.argmax(-1))  # GPI's argmax over every action
        torch.testing.assert_close(
            out["gpi_value"].double(), best.values[rows, chosen], atol=1e-5, rtol=0
        )
        unproposed = (policies != chosen).all(0)  # a uniform candidate's source: its best policy
        assert unproposed.any()
        assert torch.equal(out["gpi_index"][unproposed], best.indices[rows, chosen][unproposed])
        assert (out["gpi_value"] >= proposals["gpi_value"] - 1e-6).all()
        assert (out["gpi_value"] > proposals["gpi_value"] + 1e-6).any()  # an action no pi_i takes

    def test_batch_shapes(self):
        P, phi, policies, w = _toy()
        gpi, _ = _gpi_on_toy(P, phi, policies, w)
        single = gpi(TensorDict(observation=torch.eye(S)[2]))
        batched = gpi(TensorDict(observation=torch.eye(S)[:3].expand(2, 3, S), batch_size=[2, 3]))
        assert single["action"].shape == (1,) and single["gpi_index"].shape == ()
        assert batched["action"].shape == (2, 3, 1) and batched["gpi_value"].shape == (2, 3)

    def test_errors(self):
        P, phi, policies, w = _toy()
        gpi, _ = _gpi_on_toy(P, phi, policies, w)
        with pytest.raises(ValueError, match="one actor, critic and goal set"):
            GPIPolicy([gpi.actors[0]], [gpi.critics[0]] * 2, torch.eye(L), task_weights=w)
        with pytest.raises(ValueError, match="num_uniform=4 and action_spec=None"):
            GPIPolicy(gpi.actors[0], gpi.critics[0], torch.eye(L), task_weights=w, num_uniform=4)
        with pytest.raises(ValueError, match=r"of shape \[A\], got shape \[5, 1\]"):
            batched = Bounded(0.0, A - 1.0, (5, 1))
            GPIPolicy(
                gpi.actors[0], gpi.critics[0], torch.eye(L), task_weights=w, action_spec=batched
            )
        with pytest.raises(ValueError, match="finite"):
            gpi.set_task_weights(torch.tensor([float("nan")] * D))
        gpi.set_task_weights(torch.ones(D + 2))
        with pytest.raises(ValueError, match="expected D or D \\+ 1"):
            gpi(TensorDict(observation=torch.eye(S), batch_size=[S]))


# ---------------------------------------------------------------- on the reacher, tiny random nets
def _reacher_gpi(**kwargs) -> tuple[GPIPolicy, SFSACLoss]:
    torch.manual_seed(0)
    actor = make_actor(8, 2, action_dim=2, num_cells=(8,))
    psi = SuccessorFeatureNet(8, 2, 2, 4, num_cells=(8,), entropy_component=True)
    loss = SFSACLoss(actor, psi, task_weight_network=ReacherL2TaskWeights(), entropy_in="separate")
    goals = torch.tensor([[0.1, 0.0], [0.0, 0.1], [-0.1, 0.0]])
    w = ReacherL2TaskWeights()(TensorDict(goal=torch.tensor([0.14, 0.05])))["task_weights"]
    policy = GPIPolicy(
        actor, TwinSuccessorFeatures.from_loss(loss), goals, task_weights=w, num_samples=3, **kwargs
    )
    return policy, loss


def _env(max_steps: int = 5):
    env = make_multigoal_reacher("test", seed=0, max_episode_steps=max_steps)
    return TransformedEnv(env, FeatureTransform(ReacherL2Features()))


class TestGPIPolicyReacher:
    def test_q_values_use_min_twin_and_optional_entropy(self):
        policy, loss = _reacher_gpi(entropy_weight=1.0)
        obs, actions = torch.randn(2, 8), torch.rand(5, 2, 2) * 2 - 1
        q = policy.q_values(obs, actions)  # [K = 3, C = 5, N = 2]
        w = policy.task_weights
        per_twin = []
        for i in range(2):
            with loss.psi_network_params[i].to_module(loss.psi_network):
                td = TensorDict(
                    observation=obs.expand(3, 5, 2, 8),
                    action=actions.expand(3, 5, 2, 2),
                    goal=policy.goals_0[:, None, None].expand(3, 5, 2, 2),
                    batch_size=[3, 5, 2],
                )
                psi = loss.psi_network(td)["successor_features"]
            per_twin.append((psi[..., :4] * w).sum(-1) + psi[..., 4])
        torch.testing.assert_close(q, torch.stack(per_twin).min(0).values)
        policy.entropy_weight = 0.0
        assert not torch.allclose(policy.q_values(obs, actions), q)

    def test_env_rollout(self):
        policy, _ = _reacher_gpi(top_k=2)
        rollout = _env().rollout(5, policy)
        assert rollout["action"].shape == (5, 2)
        assert rollout["action"].abs().max() <= 1.0
        assert set(rollout["gpi_index"].tolist()) <= {0, 1, 2}

    def test_collector(self):
        policy, _ = _reacher_gpi()
        collector = Collector(
            _env(),
            policy,
            frames_per_batch=6,
            total_frames=12,
            auto_register_policy_transforms=False,
        )
        batches = list(collector)
        collector.shutdown()
        assert len(batches) == 2 and batches[0]["action"].shape == (6, 2)
        assert batches[0]["gpi_value"].shape == (6,)
        assert batches[1]["next", "features"][:, 0].eq(1.0).all()  # eq. 8's constant feature


class TestGPIPolicyStandardizedFeatures:
    def test_raw_weights_give_the_choices_of_the_raw_critic(self):
        # psi' of standardised features is an affine map of psi; the constant part is shared
        # by every policy: GPI over psi' with raw w must choose as GPI over psi does
        from acsf_torchrl.modules import FeatureStandardizer

        P, phi, policies, w = _toy(seed=3)
        loc, scale = torch.tensor([0.5, 0.0, -1.0]), torch.tensor([2.0, 0.5, 0.0])  # last: constant
        scaler = FeatureStandardizer(loc, scale)
        phi_scaled = ((phi - loc) / torch.where(scale > 0, scale, 1.0).double())[..., scaler.kept]
        # the constant feature is not constant here: give it its loc everywhere, as in an env
        phi_raw = phi.clone()
        phi_raw[..., 2] = loc[2].double()
        raw, _ = _gpi_on_toy(P, phi_raw, policies, w)
        scaled, _ = _gpi_on_toy(P, phi_scaled, policies, w[:2])
        scaled = GPIPolicy(
            scaled.actors[0],
            scaled.critics[0],
            torch.eye(L),
            task_weights=w.float(),
            num_samples=0,
            feature_standardizer=scaler,
        )
        torch.testing.assert_close(scaled.task_weights, (w.float() * scale)[:2])
        obs = torch.eye(S)
        td = TensorDict(observation=obs, batch_size=[S])
        assert torch.equal(scaled(td.clone())["action"], raw(td.clone())["action"])
        with pytest.raises(ValueError, match="D = 2 but the feature standardizer maps D = 3"):
            scaled.set_task_weights(torch.ones(2))


class TestGPIPolicyChecksAndGoalFree:
    def test_w_of_the_wrong_size_is_refused(self):
        # psi has D = 4 features and an entropy component: a w of D = 5 must not read psi_H
        policy, _ = _reacher_gpi()
        with pytest.raises(ValueError, match=r"D = 5 .*predicts D = 4"):
            policy.set_task_weights(torch.ones(5))
        with pytest.raises(ValueError, match=r"D = 3 .*predicts D = 4"):
            policy.set_task_weights(torch.ones(3))

    def test_a_critic_without_entropy_component_never_reads_one(self):
        # a generic critic with D + 1 outputs and no declared entropy component: w of D
        # used to take psi's last feature as the entropy term
        P, phi, policies, w = _toy()
        gpi, _ = _gpi_on_toy(P, phi, policies, w)
        assert gpi.critics[0].feature_dim is None and not gpi.critics[0].entropy_component
        gpi.set_task_weights(torch.ones(D - 1))
        with pytest.raises(ValueError, match="has no entropy component"):
            gpi(TensorDict(observation=torch.eye(S), batch_size=[S]))

    def test_goal_free_agent(self):
        torch.manual_seed(0)
        actor = make_actor(8, 0, action_dim=2, num_cells=(8,))
        psi = TwinSuccessorFeatures(SuccessorFeatureNet(8, 2, 0, 4, num_cells=(8,)))
        policy = GPIPolicy(actor, psi, task_weights=torch.ones(4), num_samples=3)
        assert len(policy) == 1 and policy.num_candidates == 4
        obs = torch.randn(5, 8)
        out = policy(TensorDict(observation=obs, batch_size=[5]))
        assert out["action"].shape == (5, 2) and out["gpi_index"].eq(0).all()
        # the value is the best candidate's min-twin psi . w
        q = policy.q_values(obs, out["action"][None])  # [K = 1, C = 1, N]
        torch.testing.assert_close(q[0, 0], out["gpi_value"])
        assert "goal" not in out.keys()

    def test_w_per_state_from_the_input(self):
        # a batch of envs, each with its own task: every state acts as GPI with its own w
        P, phi, policies, w = _toy()
        fixed, _ = _gpi_on_toy(P, phi, policies, w)
        per_state = GPIPolicy(
            fixed.actors[0],
            fixed.critics[0],
            torch.eye(L),
            task_weights_key="task_weights",
            num_samples=0,
        )
        assert per_state.in_keys == ["observation", "task_weights"]
        tasks = torch.stack([w, -w, 2 * w, w.flip(0)]).float()  # [4, D]
        obs = torch.eye(S)[[0, 1, 2, 3]]
        out = per_state(TensorDict(observation=obs, task_weights=tasks, batch_size=[4]))
        for i in range(4):
            fixed.set_task_weights(tasks[i])
            one = fixed(TensorDict(observation=obs[i : i + 1], batch_size=[1]))
            assert torch.equal(out["action"][i], one["action"][0])
            torch.testing.assert_close(out["gpi_value"][i], one["gpi_value"][0])
        fixed.set_task_weights(tasks[0])  # one w for all: another answer where w differs
        same = fixed(TensorDict(observation=obs, batch_size=[4]))
        assert not torch.allclose(same["gpi_value"][1:], out["gpi_value"][1:])
        with pytest.raises(ValueError, match="no task_weights and the input holds no"):
            per_state(TensorDict(observation=obs, batch_size=[4]))
        with pytest.raises(ValueError, match="needs task_weights"):
            GPIPolicy(fixed.actors[0], fixed.critics[0], torch.eye(L))
