"""evaluation.py: one seeded protocol, whichever way the episodes' starts are given."""

from __future__ import annotations

import pytest
import torch
from torchrl.testing.mocking_classes import MockBatchedLockedEnv

from acsf_torchrl import keys
from acsf_torchrl.envs import REACHER_TEST_GOALS, make_multigoal_reacher
from acsf_torchrl.evaluation import evaluate_episodes
from acsf_torchrl.modules import make_actor


@pytest.fixture
def env_and_actor():
    torch.manual_seed(0)
    env = make_multigoal_reacher("test", max_episode_steps=10)
    return env, make_actor(8, 2, action_spec=env.action_spec, num_cells=[16])


def success(rollout):
    return rollout["next", keys.SUCCESS].any()


class TestEvaluateEpisodes:
    def test_goals_are_episodes_seeded_in_turn(self, env_and_actor):
        env, actor = env_and_actor
        goals = REACHER_TEST_GOALS[:3]
        together = evaluate_episodes(env, actor, goals=goals, max_steps=10, seed=7)
        one_by_one = [
            evaluate_episodes(env, actor, goal=g, num_episodes=1, max_steps=10, seed=7 + i)
            for i, g in enumerate(goals)
        ]
        expected = sum(m["return"] for m in one_by_one) / 3
        assert together["return"] == pytest.approx(expected, rel=1e-6)
        # the same seed gives the same numbers; another seed other start states
        assert evaluate_episodes(env, actor, goals=goals, max_steps=10, seed=7) == together
        assert evaluate_episodes(env, actor, goals=goals, max_steps=10, seed=8) != together

    def test_metrics_in_order_and_only_when_asked(self, env_and_actor):
        env, actor = env_and_actor
        goals = REACHER_TEST_GOALS[:2]
        plain = evaluate_episodes(env, actor, goals=goals, max_steps=10, seed=0)
        full = evaluate_episodes(
            env,
            actor,
            goals=goals,
            max_steps=10,
            seed=0,
            success_fn=success,
            distance_fn=lambda r: torch.tensor(1.5),
        )
        assert list(plain) == ["return"]
        assert list(full) == ["return", "success", "final_distance"]
        assert full["final_distance"] == 1.5 and full["return"] == plain["return"]

    def test_starts_given_twice_or_not_at_all_are_refused(self, env_and_actor):
        env, actor = env_and_actor
        with pytest.raises(ValueError, match="not both"):
            evaluate_episodes(
                env,
                actor,
                goals=REACHER_TEST_GOALS,
                goal=REACHER_TEST_GOALS[0],
                max_steps=5,
                seed=0,
            )
        with pytest.raises(ValueError, match="num_episodes"):
            evaluate_episodes(env, actor, max_steps=5, seed=0)

    @pytest.mark.parametrize("num_envs", [2, 4])  # 4: the last of two groups padded
    def test_a_batched_env_runs_the_same_seeded_episodes_at_once(self, env_and_actor, num_envs):
        env, actor = env_and_actor
        batched = make_multigoal_reacher("test", num_envs=num_envs, max_episode_steps=10)
        options = {"goals": REACHER_TEST_GOALS[:6], "max_steps": 10, "seed": 3}
        start = {"distance_fn": lambda r: (r["observation"][0, -2:] - r["goal"][0]).norm()}
        # the same start states, exactly; the actions equal up to the batched matmul's rounding
        starts = (evaluate_episodes(e, actor, **options, **start) for e in (env, batched))
        assert next(starts)["final_distance"] == next(starts)["final_distance"]
        one, together = (
            evaluate_episodes(e, actor, **options, success_fn=success) for e in (env, batched)
        )
        assert together["success"] == one["success"]
        assert together["return"] == pytest.approx(one["return"], rel=1e-5)

    def test_a_batched_env_without_seeds_per_env_is_refused(self, env_and_actor):
        _, actor = env_and_actor
        batched = MockBatchedLockedEnv(batch_size=torch.Size([2]))
        with pytest.raises(TypeError, match=r"batch_size \[2\].*seed_each"):
            evaluate_episodes(batched, actor, num_episodes=2, max_steps=3, seed=0)
