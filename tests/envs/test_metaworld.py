from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from acsf_torchrl import keys
from acsf_torchrl.envs.metaworld import (
    METAWORLD_TASKS,
    MetaWorldMultiTaskEnv,
    make_metaworld,
)
from acsf_torchrl.envs.metaworld_experts import MetaWorldExpert

TASK_SETS = [
    ("reach-v3",),
    ("door-close-v3",),
    ("reach-wall-v3",),
    ("reach-v3", "door-close-v3"),
    METAWORLD_TASKS,
]


def _request(index: int) -> TensorDict:
    return TensorDict({keys.TASK_ID: torch.tensor([index])})


class TestMakeMetaWorld:
    @pytest.mark.parametrize("tasks", TASK_SETS, ids="+".join)
    def test_specs_and_shapes(self, tasks: tuple[str, ...]) -> None:
        env = make_metaworld(tasks, seed=0, max_episode_steps=4)
        check_env_specs(env)
        td = env.rollout(4)
        for prefix in ((), ("next",)):
            assert td[(*prefix, "observation")].shape == (4, 36)
            assert td[(*prefix, "goal")].shape == (4, len(tasks) + 3)
        one_hot = torch.nn.functional.one_hot(td["task_id"].squeeze(-1), len(tasks))
        torch.testing.assert_close(td["next", "goal"][:, : len(tasks)], one_hot.float())
        assert td["next", "success"].dtype == torch.bool
        assert not td["next", "terminated"].any()
        assert td["next", "truncated"].squeeze(-1).tolist() == [False, False, False, True]
        assert td["next", "done"].squeeze(-1).tolist() == [False, False, False, True]

    def test_goal_is_metaworld_goal_and_observation_is_the_rest(self) -> None:
        env = make_metaworld(("reach-v3", "door-close-v3"), seed=1, max_episode_steps=3)
        for index in (0, 1):
            td = env.reset(_request(index), set_state=True)
            raw = env.base_env._envs[index]
            assert td["task_id"].item() == index
            torch.testing.assert_close(td["goal"][2:], torch.as_tensor(raw._target_pos).float())
            td = env.rand_step(td)
            goal = torch.as_tensor(raw._get_pos_goal()).float()
            torch.testing.assert_close(td["next", "goal"][2:], goal)
            now = torch.as_tensor(raw._get_curr_obs_combined_no_goal()).float()  # hand, objects
            torch.testing.assert_close(td["next", "observation"][:18], now)
            torch.testing.assert_close(td["next", "observation"][18:], td["observation"][:18])

    def test_goals_vary_and_are_seeded(self) -> None:
        def goals(seed: int, randomize: bool) -> torch.Tensor:
            env = make_metaworld(("reach-v3",), seed=seed, randomize_goals=randomize)
            return torch.stack([env.reset()["goal"][1:] for _ in range(4)])

        g = goals(0, True)
        assert torch.cdist(g, g).fill_diagonal_(1.0).min() > 1e-3  # all distinct
        torch.testing.assert_close(g, goals(0, True))
        assert not torch.allclose(g, goals(1, True))
        fixed = goals(0, False)
        torch.testing.assert_close(fixed, fixed[:1].expand_as(fixed))

    def test_rng_state_replays_the_current_episode(self) -> None:
        tasks = ("reach-v3", "door-close-v3")
        env = make_metaworld(tasks, seed=0, max_episode_steps=5)
        env.rollout(5)
        current = [env.reset() for _ in range(3)][-1]  # the episode a checkpoint falls in
        state = (
            env.get_rng_state() if hasattr(env, "get_rng_state") else env.base_env.get_rng_state()
        )
        later = env.reset()
        other = make_metaworld(tasks, seed=9, max_episode_steps=5)
        other.base_env.set_rng_state(state)
        replayed = other.reset()  # a resumed run's first reset: the same task and goal
        for key in (keys.TASK_ID, keys.GOAL, keys.OBSERVATION):
            assert torch.equal(replayed[key], current[key]), key
        assert torch.equal(other.reset()[keys.GOAL], later[keys.GOAL])

    def test_task_sampling_fixed_and_requested(self) -> None:
        env = make_metaworld(("reach-v3", "door-close-v3"), seed=0)
        sampled = {env.reset()["task_id"].item() for _ in range(20)}
        assert sampled == {0, 1}
        env = make_metaworld(("reach-v3", "door-close-v3"), task="door-close-v3", seed=0)
        assert {env.reset()["task_id"].item() for _ in range(5)} == {1}
        assert env.reset(_request(0), set_state=True)["task_id"].item() == 0

    def test_task_id_pins_only_with_set_state(self) -> None:
        env = make_metaworld(("reach-v3", "door-close-v3"), seed=0, max_episode_steps=2)
        assert {env.reset(_request(0))["task_id"].item() for _ in range(20)} == {0, 1}
        # auto-resets inside a rollout keep sampling although "task_id" is carried over
        tasks = env.rollout(40, break_when_any_done=False)["task_id"][::2].unique()
        assert tasks.tolist() == [0, 1]

    def test_unknown_task_names_valid_ones(self) -> None:
        with pytest.raises(ValueError, match=r"'push-v3'.*reach-v3.*door-close-v3.*reach-wall-v3"):
            make_metaworld(("reach-v3", "push-v3"))

    @pytest.mark.parametrize(
        "kwargs",
        [{"tasks": ()}, {"tasks": ("reach-v3", "reach-v3")}, {"task": "reach-wall-v3"}],
    )
    def test_bad_arguments_raise(self, kwargs: dict) -> None:
        with pytest.raises(ValueError):
            make_metaworld(**kwargs)

    def test_bad_task_request_raises(self) -> None:
        env = MetaWorldMultiTaskEnv(("reach-v3",), seed=0)
        with pytest.raises(ValueError, match="task index"):
            env.reset(_request(1), set_state=True)


class TestMetaWorldExpert:
    def test_batched_matches_unbatched(self) -> None:
        tasks = ("reach-v3", "door-close-v3")
        env = make_metaworld(tasks, seed=0)
        expert = MetaWorldExpert(tasks)
        rows = [env.reset(_request(i % 2), set_state=True) for i in range(3)]
        batch = torch.stack([r.clone() for r in rows])
        actions = expert(batch)["action"]
        assert actions.shape == (3, 4) and actions.dtype == torch.float32
        for row, action in zip(rows, actions, strict=True):
            torch.testing.assert_close(expert(row)["action"], action)
        assert actions[1, 3] == 1.0 and actions[0, 3] == 0.0  # door-close grips, reach does not

    def test_wrong_goal_size_raises(self) -> None:
        td = TensorDict({"observation": torch.zeros(36), "goal": torch.zeros(4)})
        with pytest.raises(ValueError, match="one-hot"):
            MetaWorldExpert(("reach-v3", "door-close-v3"))(td)

    @pytest.mark.parametrize("task", ["reach-v3", "door-close-v3", "reach-wall-v3"])
    def test_expert_succeeds_on_seeded_episodes(self, task: str) -> None:
        # Joint env, task fixed: the expert must also route by the goal's one-hot.
        env = make_metaworld(METAWORLD_TASKS, task=task, seed=0, max_episode_steps=150)
        expert = MetaWorldExpert(METAWORLD_TASKS)
        successes = 0
        for _ in range(10):
            rollout = env.rollout(150, expert)
            successes += bool(rollout["next", "success"][-1])  # still successful at the end
        assert successes >= 9, f"{task}: expert succeeded on {successes}/10 episodes"


class TestMetaWorldWithFeatureTransforms:
    def test_specs_with_learned_phi_and_reward_replaced(self) -> None:
        from torchrl.envs import Compose, TransformedEnv

        from acsf_torchrl.envs import FeatureRewardTransform, FeatureTransform
        from acsf_torchrl.modules import FeatureNet, TaskWeightNet

        base = make_metaworld(seed=0, max_episode_steps=20)
        phi = FeatureNet(36, 4, 8, num_cells=(16,))
        env = TransformedEnv(
            base,
            Compose(
                FeatureTransform(phi), FeatureRewardTransform(task_weights=TaskWeightNet(5, 8))
            ),
        )
        check_env_specs(env)
        td = env.rollout(5)
        assert td["next", "features"].shape == (5, 8)
        assert td["next", "reward"].shape == (5, 1)
