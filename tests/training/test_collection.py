"""training/collection.py: the worker envs' seeds, and the collector the loop gets for N workers."""

from __future__ import annotations

import functools

import pytest
import torch
from torchrl.envs import TransformedEnv

from acsf_torchrl.envs import make_multigoal_reacher
from acsf_torchrl.modules import SamplingPolicy, make_actor
from acsf_torchrl.training import collection
from acsf_torchrl.training.agent import make_replay_buffer
from acsf_torchrl.training.collection import (
    WorkerEnv,
    collection_policy,
    collector_devices,
    make_collector,
    train_transform,
    worker_seeds,
)


class TestWorkerEnv:
    def test_seeds_are_distinct_and_a_function_of_the_run_seed(self):
        seeds = worker_seeds(0, 4)
        assert len(set(seeds)) == 4 and seeds == worker_seeds(0, 4)
        assert not set(seeds) & set(worker_seeds(1, 4))

    def test_each_worker_draws_its_own_episodes_and_random_actions_again_and_again(self):
        make = functools.partial(make_multigoal_reacher, max_episode_steps=5)
        transform = functools.partial(train_transform, None)
        envs = [WorkerEnv(make, transform, seed=s) for s in worker_seeds(3, 2)]

        def first_steps(worker: WorkerEnv) -> torch.Tensor:
            env = worker()  # seeds the torch RNG: rollout's random actions included
            rollout = env.rollout(5)
            return torch.cat([rollout["observation"], rollout["action"]], -1)

        a, b = first_steps(envs[0]), first_steps(envs[1])
        assert torch.equal(a, first_steps(envs[0])) and torch.equal(b, first_steps(envs[1]))
        assert not torch.equal(a[:, -2:], b[:, -2:])  # other random actions
        assert not torch.equal(a[0, :-2], b[0, :-2])  # another first pose

    def test_transform_adds_features_only_with_phi(self):
        from acsf_torchrl.modules import ReacherL2Features

        names = [type(t).__name__ for t in train_transform(ReacherL2Features())]
        assert names == ["RewardSum", "FeatureTransform"]


class FakeCollector:
    """Records what a collector class was built with."""

    def __init__(self, *args, **kwargs) -> None:
        self.args, self.kwargs = args, kwargs


class TestMakeCollector:
    @pytest.fixture
    def built(self, monkeypatch):
        monkeypatch.setattr(collection, "Collector", FakeCollector)
        monkeypatch.setattr(collection, "MultiSyncCollector", FakeCollector)
        make = functools.partial(make_multigoal_reacher, max_episode_steps=5)
        transform = functools.partial(train_transform, None)
        env = WorkerEnv(make, transform, seed=0)()
        actor = make_actor(8, 2, action_spec=env.action_spec, num_cells=[8])

        def build(num_workers: int, device: str, backend: str = "local") -> FakeCollector:
            return make_collector(
                env,
                actor,
                make_env=make,
                make_transform=transform,
                num_workers=num_workers,
                seed=7,
                frames_per_batch=100,
                total_frames=400,
                init_random_frames=200,
                device=torch.device(device),
                backend=backend,
            )

        return env, build

    @pytest.mark.parametrize("num_workers", [1, 3])
    def test_env_on_its_device_actor_and_batches_on_the_run_device(self, built, num_workers):
        # a CUDA device object needs no GPU: the arguments are inspected, nothing runs on it
        env, build = built
        kwargs = build(num_workers, "cuda").kwargs
        assert kwargs["env_device"] == env.device == torch.device("cpu")
        assert kwargs["policy_device"] == kwargs["storing_device"] == torch.device("cuda")
        assert (kwargs["frames_per_batch"], kwargs["total_frames"]) == (100, 400)
        assert kwargs["init_random_frames"] == 200

    def test_one_worker_steps_the_loop_env_and_more_get_seeded_env_makers(self, built):
        env, build = built
        single = build(1, "cpu")
        assert single.args[0] is env and single.kwargs["track_traj_ids"] is False
        multi = build(3, "cpu")
        makers = multi.args[0]
        assert [m.seed for m in makers] == worker_seeds(7, 3)
        assert all(isinstance(m, WorkerEnv) for m in makers)
        assert multi.kwargs["update_at_each_batch"] is True  # weights before every batch

    def test_collector_devices(self):
        cpu, cuda = torch.device("cpu"), torch.device("cuda")
        assert collector_devices(cpu, cuda) == {
            "env_device": cpu,
            "policy_device": cuda,
            "storing_device": cuda,
        }

    def test_backends_are_checked_and_ray_needs_ray(self, built, monkeypatch):
        _, build = built
        with pytest.raises(ValueError, match=r"unknown collector backend 'dask'"):
            build(2, "cpu", backend="dask")
        monkeypatch.setattr(collection.importlib.util, "find_spec", lambda name: None)
        with pytest.raises(ImportError, match=r"pip install 'acsf_torchrl\[ray\]'"):
            build(2, "cpu", backend="ray")


class TestCollectionPolicy:
    @staticmethod
    def actor():
        env = make_multigoal_reacher("train", seed=0)
        return make_actor(8, 2, action_spec=env.action_spec, num_cells=(16,))

    @staticmethod
    def batches(policy, n: int = 2) -> list:
        env = TransformedEnv(make_multigoal_reacher("train", seed=0), train_transform(None))
        torch.manual_seed(0)
        collector = make_collector(
            env,
            policy,
            make_env=None,
            make_transform=None,
            num_workers=1,
            seed=0,
            frames_per_batch=50,
            total_frames=50 * n,
            init_random_frames=0,
            device=torch.device("cpu"),
        )
        return list(collector)

    def test_the_collector_gets_the_actors_actions_without_its_other_outputs(self):
        actor = self.actor()
        buffer = make_replay_buffer(100, 4, torch.device("cpu"))
        policy = collection_policy(actor, buffer)
        assert isinstance(policy, SamplingPolicy)
        fast, slow = self.batches(policy), self.batches(actor)
        for a, b in zip(fast, slow, strict=True):
            assert torch.equal(a["action"], b["action"])
            assert torch.equal(a["next", "observation"], b["next", "observation"])
        assert {"loc", "scale", "action_log_prob"} <= set(slow[0].keys())
        assert not {"loc", "scale", "action_log_prob"} & set(fast[0].keys())

    def test_a_buffer_the_actor_filled_keeps_the_actor(self):
        actor = self.actor()
        resumed = make_replay_buffer(100, 4, torch.device("cpu"))
        resumed.extend(self.batches(actor, 1)[0])
        assert collection_policy(actor, resumed) is actor  # every row keeps loc, scale, ...
        fresh = make_replay_buffer(100, 4, torch.device("cpu"))
        fresh.extend(self.batches(SamplingPolicy(actor), 1)[0])
        assert isinstance(collection_policy(actor, fresh), SamplingPolicy)
