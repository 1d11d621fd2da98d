"""Tests for acsf_torchrl.envs.TaskWeightsTransform: w drawn per episode."""

from __future__ import annotations

import pytest
import torch
from torchrl.envs import Compose, TransformedEnv
from torchrl.envs.utils import check_env_specs, step_mdp

from acsf_torchrl import keys
from acsf_torchrl.envs import (
    FeatureRewardTransform,
    FeatureTransform,
    GoalRelabel,
    TaskWeightsTransform,
    make_multigoal_reacher,
)
from acsf_torchrl.modules import ReacherL2Features

W = [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, -1.0], [0.5, 0.5, 0.5, 0.5]]


def reacher(num_envs: int | None = None, steps: int = 3, **kwargs) -> TransformedEnv:
    base = make_multigoal_reacher(seed=0, num_envs=num_envs, max_episode_steps=steps)
    return TransformedEnv(
        base,
        Compose(
            FeatureTransform(ReacherL2Features()),
            TaskWeightsTransform(W, generator=torch.Generator().manual_seed(0), **kwargs),
            FeatureRewardTransform(),
        ),
    )


class TestTaskWeightsTransform:
    def test_one_w_per_episode_drawn_from_the_set_reward_is_phi_dot_w(self):
        env = reacher(steps=3)
        check_env_specs(env)
        td = env.rollout(30, break_when_any_done=False)  # 10 episodes of 3 steps
        w = td[keys.TASK_WEIGHTS].reshape(10, 3, 4)
        assert (w == w[:, :1]).all()  # constant within an episode
        torch.testing.assert_close(td["next", keys.TASK_WEIGHTS], td[keys.TASK_WEIGHTS])
        drawn = {tuple(x.tolist()) for x in w[:, 0]}
        assert drawn <= {tuple(x) for x in W} and len(drawn) > 1  # redrawn on reset
        reward = (td["next", "features"] * td["next", keys.TASK_WEIGHTS]).sum(-1, keepdim=True)
        torch.testing.assert_close(td["next", "reward"], reward)

    def test_partial_reset_redraws_only_the_reset_envs(self):
        env = reacher(num_envs=4, steps=50)
        td = step_mdp(env.rollout(2)[:, -1])
        before = td[keys.TASK_WEIGHTS].clone()
        mask = torch.tensor([[False], [True], [False], [True]])
        changed = torch.zeros(4, dtype=torch.bool)
        for _ in range(10):  # a redraw can repeat a w: try until both reset envs changed
            td["_reset"] = mask
            after = env.reset(td.clone())[keys.TASK_WEIGHTS]
            assert torch.equal(after[~mask.squeeze(-1)], before[~mask.squeeze(-1)])
            changed |= (after != before).any(-1)
        assert changed.tolist() == [False, True, False, True]

    def test_set_weights_and_relabelling_with_the_same_set(self):
        env = reacher(steps=2)
        env.transform[1].set_weights([[0.0, 1.0, 0.0, 0.0]])
        td = env.rollout(4, break_when_any_done=False)
        assert (td[keys.TASK_WEIGHTS] == torch.tensor([0.0, 1.0, 0.0, 0.0])).all()
        relabelled = GoalRelabel(torch.tensor(W), fraction=1.0, goal_key=keys.TASK_WEIGHTS)(td)
        assert {tuple(x.tolist()) for x in relabelled[keys.TASK_WEIGHTS]} <= {tuple(x) for x in W}
        torch.testing.assert_close(
            relabelled["next", keys.TASK_WEIGHTS], relabelled[keys.TASK_WEIGHTS]
        )

    @pytest.mark.parametrize(
        ("weights", "match"),
        [([1.0, 2.0], r"\[K, D\]"), ([[1.0, float("nan")]], "finite"), ([], r"\[K, D\]")],
    )
    def test_bad_weights(self, weights, match):
        with pytest.raises(ValueError, match=match):
            TaskWeightsTransform(weights)
        with pytest.raises(ValueError, match="D = 3"):
            TaskWeightsTransform([[1.0, 2.0]]).set_weights([[1.0, 2.0, 3.0]])
