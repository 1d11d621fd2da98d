from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs
from torchrl.testing.mocking_classes import ContinuousActionVecMockEnv

from acsf_torchrl.envs.goal_transform import GoalTransform


class TestGoalTransform:
    def test_fixed_one_hot_values(self) -> None:
        obs = torch.arange(12.0).reshape(2, 6)
        td = TensorDict({"observation": obs.clone()}, batch_size=[2])
        out = GoalTransform(task_one_hot=[1.0, 0.0])(td)
        torch.testing.assert_close(out["observation"], obs[:, :3])
        expected = torch.cat([torch.tensor([[1.0, 0.0]] * 2), obs[:, 3:]], dim=-1)
        torch.testing.assert_close(out["goal"], expected)

    def test_middle_slice_and_custom_keys(self) -> None:
        td = TensorDict({"obs": torch.arange(6.0)})
        out = GoalTransform(observation_key="obs", goal_key="g", goal_slice=slice(1, 3))(td)
        assert out["obs"].tolist() == [0.0, 3.0, 4.0, 5.0]
        assert out["g"].tolist() == [1.0, 2.0]

    def test_task_index_key_is_one_hot_encoded(self) -> None:
        td = TensorDict(
            {"observation": torch.arange(10.0).reshape(2, 5), "task_id": torch.tensor([[2], [0]])},
            batch_size=[2],
        )
        out = GoalTransform(task_key="task_id", num_tasks=3)(td)
        assert out["goal"].tolist() == [[0, 0, 1, 2, 3, 4], [1, 0, 0, 7, 8, 9]]
        assert out["task_id"].tolist() == [[2], [0]]  # left in place

    def test_task_vector_key(self) -> None:
        td = TensorDict({"observation": torch.arange(4.0), "task": torch.tensor([0.0, 1.0])})
        out = GoalTransform(task_key="task", goal_slice=slice(-1, None))(td)
        assert out["goal"].tolist() == [0.0, 1.0, 3.0]

    def test_forward_splits_root_and_next(self) -> None:
        td = TensorDict(
            {"observation": torch.arange(5.0), "next": {"observation": torch.arange(5.0) + 10}}
        )
        out = GoalTransform()(td)
        assert out["observation"].tolist() == [0.0, 1.0]
        assert out["next", "observation"].tolist() == [10.0, 11.0]
        assert out["next", "goal"].tolist() == [12.0, 13.0, 14.0]

    def test_env_specs_unbounded(self) -> None:
        env = TransformedEnv(ContinuousActionVecMockEnv(), GoalTransform(task_one_hot=[0.0, 1.0]))
        check_env_specs(env)
        assert env.observation_spec["observation"].shape == (4,)
        assert env.observation_spec["goal"].shape == (5,)
        td = env.rollout(3)
        assert td["next", "goal"][:, :2].tolist() == [[0.0, 1.0]] * 3

    def test_bounded_spec_is_sliced_and_honest(self) -> None:
        low = torch.tensor([-1.0, -2.0, -3.0, -4.0, -5.0])
        spec = Composite(
            observation=Bounded(low=low, high=-low),
            task_id=Categorical(2, shape=(1,), dtype=torch.int64),
        )
        t = GoalTransform(goal_slice=slice(-2, None), task_key="task_id", num_tasks=2)
        new = t.transform_observation_spec(spec.clone())
        assert new["observation"].space.low.tolist() == [-1.0, -2.0, -3.0]
        assert new["goal"].space.low.tolist() == [0.0, 0.0, -4.0, -5.0]
        assert new["goal"].space.high.tolist() == [1.0, 1.0, 4.0, 5.0]
        for _ in range(5):  # a value inside the old spec maps inside the new one
            assert new.is_in(t(spec.rand()))

    def test_unbounded_spec_shape_with_task_vector(self) -> None:
        spec = Composite(observation=Unbounded(shape=(6,)), task=Unbounded(shape=(4,)))
        new = GoalTransform(task_key="task").transform_observation_spec(spec)
        assert isinstance(new["goal"], Unbounded)
        assert new["goal"].shape == (7,) and new["observation"].shape == (3,)

    @pytest.mark.parametrize(
        "kwargs",
        [
            {"task_one_hot": [1.0], "task_key": "task"},
            {"num_tasks": 2},
            {"task_one_hot": [[1.0]]},
        ],
    )
    def test_bad_options_raise(self, kwargs: dict) -> None:
        with pytest.raises(ValueError):
            GoalTransform(**kwargs)

    def test_slice_leaving_nothing_raises(self) -> None:
        td = TensorDict({"observation": torch.arange(3.0)})
        with pytest.raises(ValueError, match="non-empty"):
            GoalTransform(goal_slice=slice(0, None))(td)

    def test_missing_observation_raises(self) -> None:
        with pytest.raises(KeyError, match="observation"):
            GoalTransform()(TensorDict({"other": torch.zeros(3)}))
