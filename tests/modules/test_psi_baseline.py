"""psi's baseline: psi = phi'(x) / (1 - gamma) + MLP, exact where the agent stays at x, and
invisible to the actor's gradient and the twin choice."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.objectives import SoftUpdate

from acsf_torchrl import keys
from acsf_torchrl.modules import (
    FeatureNet,
    FeatureStandardizer,
    ReacherL2Features,
    SuccessorFeatureNet,
    make_actor,
)
from acsf_torchrl.modules.psi_baseline import SuccessorBaseline, state_features
from acsf_torchrl.objectives import SFSACLoss

OBS, ACT, GOAL, GAMMA = 8, 2, 2, 0.9


def scaler() -> FeatureStandardizer:
    """eq. 8's statistics with a nonzero mean and spread: the constant dropped, the rest shifted."""
    finger = torch.rand(500, 2, generator=torch.Generator().manual_seed(0)) * 0.4 - 0.1
    td = TensorDict({"next": {"observation": torch.cat([torch.zeros(500, 6), finger], -1)}}, [500])
    return FeatureStandardizer.from_features(ReacherL2Features()(td)["next", "features"])


def baselined_psi(*, zero_mlp: bool, reads: str = "observation") -> SuccessorFeatureNet:
    s = scaler()
    baseline = SuccessorBaseline(
        state_features(ReacherL2Features()), 4, gamma=GAMMA, scaler=s, extra=1, reads=reads
    )
    psi = SuccessorFeatureNet(
        OBS, ACT, GOAL, s.feature_dim, num_cells=(16,), entropy_component=True, baseline=baseline
    )
    if zero_mlp:  # delta = 0: psi is its baseline
        torch.nn.init.zeros_(psi.module.mlp[-1].weight)
        torch.nn.init.zeros_(psi.module.mlp[-1].bias)
    return psi


def batch(n: int = 16, *, stay: bool = False, at_goal: bool = False) -> TensorDict:
    g = torch.Generator().manual_seed(1)
    obs = torch.randn(n, OBS, generator=g) * 0.1
    next_obs = obs.clone() if stay else torch.randn(n, OBS, generator=g) * 0.1
    goal = torch.randn(n, GOAL, generator=g) * 0.1
    if at_goal:  # the finger (the observation's last two entries) at the goal after the step
        next_obs[:, -2:] = goal
    td = TensorDict(
        {
            keys.OBSERVATION: obs,
            keys.ACTION: torch.rand(n, ACT, generator=g) * 2 - 1,
            keys.GOAL: goal,
            "next": {
                keys.OBSERVATION: next_obs,
                keys.TERMINATED: torch.zeros(n, 1, dtype=torch.bool),
                keys.TRUNCATED: torch.zeros(n, 1, dtype=torch.bool),
                keys.DONE: torch.zeros(n, 1, dtype=torch.bool),
            },
        },
        [n],
    )
    td.set(keys.FEATURES, scaler().features(ReacherL2Features())(td.clone()).get(keys.FEATURES))
    td.set(keys.TASK_WEIGHTS, torch.randn(n, 3, generator=g))
    return td


def sf_loss(psi: SuccessorFeatureNet, **kwargs) -> SFSACLoss:
    torch.manual_seed(0)
    actor = make_actor(OBS, GOAL, action_dim=ACT, num_cells=(16,))
    loss = SFSACLoss(actor, psi, entropy_in="separate", **kwargs)
    loss.make_value_estimator(gamma=GAMMA)
    loss._test_updater = SoftUpdate(loss, tau=0.1)  # silences the target-net warning
    return loss


class TestSuccessorBaseline:
    @pytest.mark.parametrize("reads", ["observation", "goal"])
    def test_is_the_standardised_features_of_its_state_over_one_minus_gamma(self, reads) -> None:
        s, td = scaler(), batch()
        baseline = SuccessorBaseline(
            state_features(ReacherL2Features()), 4, gamma=GAMMA, scaler=s, extra=1, reads=reads
        )
        got = baseline.pick([td[keys.OBSERVATION], td[keys.ACTION], td[keys.GOAL]])
        got = baseline(got)
        # phi of the current observation or of the finger at the goal, standardised as the
        # loss sees phi
        finger = td[keys.OBSERVATION].clone()
        if reads == "goal":
            finger[:, -2:] = td[keys.GOAL]
        now = TensorDict({"next": {"observation": finger}}, td.batch_size)
        phi = s.features(ReacherL2Features())(now)["next", "features"]
        torch.testing.assert_close(got[:, :3], phi / (1 - GAMMA))
        assert got[:, 3].abs().max() == 0  # psi_H has no baseline
        assert got[:, :3].abs().min() > 0

    @pytest.mark.parametrize("reads", ["observation", "goal"])
    @pytest.mark.parametrize("deactivate_vmap", [False, True])
    def test_staying_put_is_its_own_td_target(self, deactivate_vmap: bool, reads: str) -> None:
        # psi = b with delta = 0, staying at b's state (s' = s, or the finger at the goal):
        # y = phi' + gamma b = b, whatever the standardisation (the loss's target runs psi's
        # targets, buffers included)
        loss = sf_loss(baselined_psi(zero_mlp=True, reads=reads), deactivate_vmap=deactivate_vmap)
        td = batch(stay=reads == "observation", at_goal=reads == "goal")
        phi, w = td.get(keys.FEATURES), td.get(keys.TASK_WEIGHTS)
        target = loss._psi_target(td, phi, w)
        psi = loss._vmap_psi(td.select(*loss.psi_network.in_keys), loss.psi_network_params)
        torch.testing.assert_close(target[..., :3], psi[keys.SUCCESSOR_FEATURES][0, :, :3])
        away = batch()  # the finger somewhere else after the step
        moved = loss._psi_target(away, away.get(keys.FEATURES), w)
        assert (moved[..., :3] - target[..., :3]).abs().max() > 1.0  # not a trivial identity

    @pytest.mark.parametrize("reads", ["observation", "goal"])
    def test_actor_gradient_is_that_of_the_mlp_alone(self, reads: str) -> None:
        # b . w does not depend on the action nor on the twin: the actor's loss moves by a
        # constant, its gradient not at all
        with_b = baselined_psi(zero_mlp=False, reads=reads)
        without = SuccessorFeatureNet(OBS, ACT, GOAL, 3, num_cells=(16,), entropy_component=True)
        without.module.load_state_dict(with_b.module.mlp.state_dict())
        grads, values = [], []
        for psi in (with_b, without):
            loss = sf_loss(psi, twin_rule="q")
            torch.manual_seed(3)
            out = loss(batch())
            out["loss_actor"].backward()
            values.append(out["loss_actor"].detach())
            grads.append([p.grad.clone() for p in loss.actor_network_params.values(True, True)])
        assert (values[0] - values[1]).abs() > 1e-3
        for a, b in zip(*grads, strict=True):
            torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-4)

    def test_buffers_stay_fixed_through_an_update_and_a_target_step(self) -> None:
        loss = sf_loss(baselined_psi(zero_mlp=False))
        updater = SoftUpdate(loss, tau=0.5)
        before = loss.psi_network_params.get(("module", "baseline", "weight")).clone()
        optim = torch.optim.Adam(loss.parameters(), lr=1e-2)
        out = loss(batch())
        (out["loss_psi"] + out["loss_actor"]).backward()
        optim.step()
        updater.step()
        for params in (loss.psi_network_params, loss.target_psi_network_params):
            torch.testing.assert_close(params.get(("module", "baseline", "weight")), before)

    def test_bad_inputs_name_what_was_expected(self) -> None:
        with pytest.raises(ValueError, match=r"next observation alone.*reads \['observation'"):
            state_features(FeatureNet(OBS, ACT, 4, num_cells=(8,)))
        baseline = SuccessorBaseline(state_features(ReacherL2Features()), 4, gamma=GAMMA)
        with pytest.raises(ValueError, match="the baseline has 4 outputs, psi 5"):
            SuccessorFeatureNet(OBS, ACT, GOAL, 4, entropy_component=True, baseline=baseline)
        with pytest.raises(ValueError, match=r"reads must be one of .*got 'action'"):
            SuccessorBaseline(state_features(ReacherL2Features()), 4, gamma=GAMMA, reads="action")
        with pytest.raises(ValueError, match="reads the goal needs goal_dim > 0"):
            SuccessorFeatureNet(OBS, ACT, 0, 4, baseline=baseline)
        with pytest.raises(ValueError, match=r"gamma must be in \[0, 1\), got 1.0"):
            SuccessorBaseline(state_features(ReacherL2Features()), 4, gamma=1.0)
        with pytest.raises(ValueError, match=r"standardises 4 features.*feature_dim=3"):
            SuccessorBaseline(state_features(ReacherL2Features()), 3, gamma=GAMMA, scaler=scaler())
