"""training/relabel.py: which goals a run relabels with, and TorchRL's HER buffer for reached goals."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import HERReplayBuffer

from acsf_torchrl.envs import (
    REACHER_MAX_GOAL_RADIUS,
    REACHER_MIN_GOAL_RADIUS,
    REACHER_TRAIN_GOALS,
    make_multigoal_reacher,
    reacher_annulus_goals,
    reacher_goal_reward,
)
from acsf_torchrl.envs.transforms import GoalRelabel
from acsf_torchrl.training.agent import TaskSetup, make_replay_buffer, sample_batches
from acsf_torchrl.training.relabel import (
    ACHIEVED_GOAL,
    HINDSIGHT_STRATEGIES,
    Hindsight,
    relabel_goal_set,
    relabelling,
)


def episodes(n_episodes: int = 4, steps: int = 5) -> TensorDict:
    """Transitions of ``n_episodes`` episodes of ``steps`` steps, one after the other: the
    observation's last two entries (the finger) are ``(episode, step)``, every goal ``(-1, -1)``."""
    n = n_episodes * steps
    episode, step = torch.arange(n) // steps, torch.arange(n) % steps
    obs = torch.stack([torch.zeros(n), episode.float(), step.float()], -1)
    nxt = obs + torch.tensor([0.0, 0.0, 1.0])
    goal = torch.full((n, 2), -1.0)
    done = (step == steps - 1).unsqueeze(-1)
    return TensorDict(
        {
            "observation": obs,
            "goal": goal,
            "next": {
                "observation": nxt,
                "goal": goal.clone(),
                "reward": torch.zeros(n, 1),
                "done": done,
                "terminated": torch.zeros_like(done),
            },
        },
        [n],
    )


def her(fraction: float, strategy: str = "future", batch: int = 8, size: int = 100):
    hindsight = Hindsight(reacher_goal_reward, (1, 3), fraction, strategy)
    rb = make_replay_buffer(size, batch, torch.device("cpu"), hindsight=hindsight)
    rb.extend(episodes())
    return rb


class TestHindsightBuffer:
    def test_every_stored_step_keeps_the_goal_it_reached(self):
        rb = her(0.5)
        assert isinstance(rb, HERReplayBuffer)
        stored = rb.storage[: len(rb)]
        assert torch.equal(stored[ACHIEVED_GOAL], stored["observation"][:, 1:])

    def test_relabelled_goals_are_reached_later_in_the_same_episode_with_their_reward(self):
        torch.manual_seed(0)
        batch = her(1.0).sample(400)
        goal, obs = batch["goal"], batch["observation"]
        assert torch.equal(goal[:, 0], obs[:, 1])  # the same episode
        assert bool((goal[:, 1] >= obs[:, 2]).all())  # now or later in it
        assert len(set(goal[:, 1].tolist())) > 1
        assert torch.equal(batch["next", "goal"], goal)
        torch.testing.assert_close(batch["next", "reward"], reacher_goal_reward(batch))
        final = her(1.0, "final").sample(50)["goal"]
        assert bool((final[:, 1] == 4).all())  # the episode's last step

    def test_a_fraction_of_zero_relabels_nothing(self):
        batch = her(0.0).sample(50)
        assert bool((batch["goal"] == -1).all()) and bool((batch["next", "reward"] == 0).all())

    def test_batches_drawn_together_each_hold_their_share(self):
        # HERReplayBuffer relabels the first rows of a draw: sample_batches shuffles them
        torch.manual_seed(0)
        rb = her(0.5, batch=64)
        shares = [
            float((b["goal"] != -1).all(-1).float().mean())
            for b in sample_batches(rb, 8, per_call=8)
        ]
        assert all(0.3 < share < 0.7 for share in shares), shares

    def test_refused_beside_a_sample_transform(self):
        with pytest.raises(ValueError, match="hindsight relabels on its own"):
            make_replay_buffer(
                10,
                2,
                torch.device("cpu"),
                transform=GoalRelabel(REACHER_TRAIN_GOALS),
                hindsight=Hindsight(reacher_goal_reward, (1, 3), 0.5),
            )

    def test_the_reacher_reward_is_the_envs(self):
        env = make_multigoal_reacher("train", seed=0, max_episode_steps=20)
        rollout = env.rollout(20)
        torch.testing.assert_close(reacher_goal_reward(rollout), rollout["next", "reward"])


class TestRelabelling:
    @staticmethod
    def setup(**kw) -> TaskSetup:
        return TaskSetup(
            2, 2, 4, make_train_env=None, evaluate=None, phi=None, task_weights=None, **kw
        )

    def test_a_goal_set_for_acsf_only_reached_goals_for_both(self):
        setup = self.setup(
            train_goals=REACHER_TRAIN_GOALS, goal_offset=(6, 8), goal_reward=reacher_goal_reward
        )
        fraction, transform, hindsight = relabelling(setup, "acsf", 0.25, "train_goals", seed=0)
        assert fraction == 0.25 and isinstance(transform, GoalRelabel) and hindsight is None
        assert relabelling(setup, "sac", 0.25, "train_goals", seed=0) == (0.0, None, None)
        for agent in ("acsf", "sac"):
            for strategy in HINDSIGHT_STRATEGIES:
                fraction, transform, hindsight = relabelling(setup, agent, 0.5, strategy, seed=0)
                assert fraction == 0.5 and transform is None
                assert hindsight == Hindsight(reacher_goal_reward, (6, 8), 0.5, strategy)
        assert relabelling(setup, "sac", 0.0, "future", seed=0) == (0.0, None, None)

    def test_reached_goals_need_the_familys_reward_and_goal_entries(self):
        with pytest.raises(ValueError, match="relabel_from='future' relabels with goals the agent"):
            relabelling(self.setup(goal_offset=(6, 8)), "sac", 0.5, "future", seed=0)
        with pytest.raises(ValueError, match="relabel_from='later': expected one of"):
            relabelling(self.setup(), "acsf", 0.5, "later", seed=0)


class TestRelabelGoalSet:
    setup = staticmethod(TestRelabelling.setup)

    def test_train_goals_or_a_seeded_draw_over_the_goal_space(self):
        setup = self.setup(
            train_goals=REACHER_TRAIN_GOALS,
            goal_space=lambda n, seed: reacher_annulus_goals(n, seed=seed),
        )
        assert relabel_goal_set(setup, "train_goals", seed=0) is REACHER_TRAIN_GOALS
        space = relabel_goal_set(setup, "goal_space", seed=3, n=2000)
        assert space.shape == (2000, 2)
        assert torch.equal(space, relabel_goal_set(setup, "goal_space", seed=3, n=2000))
        assert not torch.equal(space, relabel_goal_set(setup, "goal_space", seed=4, n=2000))
        radius = space.norm(dim=-1)
        assert float(radius.min()) >= REACHER_MIN_GOAL_RADIUS
        assert float(radius.max()) <= REACHER_MAX_GOAL_RADIUS
        # uniform in area: half of the goals lie beyond the radius that halves the annulus
        half = ((REACHER_MIN_GOAL_RADIUS**2 + REACHER_MAX_GOAL_RADIUS**2) / 2) ** 0.5
        assert float((radius > half).float().mean()) == pytest.approx(0.5, abs=0.04)

    def test_a_source_the_family_lacks_or_an_unknown_one_is_refused(self):
        with pytest.raises(ValueError, match="relabel_from='goal_space', but this env family"):
            relabel_goal_set(self.setup(train_goals=REACHER_TRAIN_GOALS), "goal_space", seed=0)
        with pytest.raises(ValueError, match="relabel_from='train_goals', but this env family"):
            relabel_goal_set(self.setup(), "train_goals", seed=0)
        with pytest.raises(ValueError, match="relabel_from='test_goals': expected one of"):
            relabel_goal_set(self.setup(), "test_goals", seed=0)
