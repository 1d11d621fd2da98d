"""How the training loop collects: TorchRL's ``Collector`` here, or a ``MultiSyncCollector``.

``collector.num_workers=1`` steps the training env in the training process (TorchRL's
:class:`~torchrl.collectors.Collector`); ``N > 1`` steps ``N`` copies of it in ``N`` worker
processes (:class:`~torchrl.collectors.MultiSyncCollector`), each built by a
:class:`WorkerEnv` and seeded with its own :func:`worker_seeds` entry;
``collector.backend=ray`` runs them as Ray actors (TorchRL's ``RayCollector``). Both yield batches of
``frames_per_batch`` frames, random for the first ``init_random_frames``; the sync collector
waits for every worker, and gives the workers the actor's current weights before each
batch, so a batch is collected by the policy the updates left.

Devices (:func:`collector_devices`): the env runs where it was built (the recipes build the
training env on CPU), the actor and the collected batch live on the run's ``device``.
"""

from __future__ import annotations

import copy
import dataclasses
import importlib.util
from collections.abc import Callable

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.collectors import BaseCollector, Collector, MultiSyncCollector
from torchrl.data import ReplayBuffer
from torchrl.envs import Compose, EnvBase, RewardSum, Transform, TransformedEnv
from torchrl.weight_update import SharedMemWeightSyncScheme

from acsf_torchrl.envs.transforms import FeatureTransform
from acsf_torchrl.modules import sampling_policy

# where the collectors run: in this machine's processes, or as Ray actors (the `ray` extra)
BACKENDS = ("local", "ray")

__all__ = [
    "BACKENDS",
    "WorkerEnv",
    "collection_policy",
    "collector_devices",
    "make_collector",
    "on_device",
    "train_transform",
    "worker_seeds",
]


def train_transform(phi: TensorDictModuleBase | None) -> Compose:
    """The training env's transforms: episode returns (``RewardSum``) and, when ``phi`` is
    given, the features at every step (:class:`~acsf_torchrl.envs.transforms.FeatureTransform`).

    Examples:
        >>> [type(t).__name__ for t in train_transform(None)]
        ['RewardSum']
    """
    return Compose(RewardSum(), *([] if phi is None else [FeatureTransform(phi)]))


def worker_seeds(seed: int, num_workers: int) -> list[int]:
    """The seeds of ``num_workers`` workers: distinct, and a function of ``seed`` alone.

    Drawn from NumPy's ``SeedSequence(seed).spawn``, so no two workers (of any run seed)
    share a stream by accident.

    Examples:
        >>> seeds = worker_seeds(0, 3)
        >>> len(set(seeds)), seeds == worker_seeds(0, 3), seeds[:2] == worker_seeds(0, 2)
        (3, True, True)
    """
    children = np.random.SeedSequence(seed).spawn(num_workers)
    return [int(child.generate_state(1)[0]) for child in children]


@dataclasses.dataclass
class WorkerEnv:
    """Builds one worker's training env, in the worker's process.

    ``make_env()`` (a :class:`~acsf_torchrl.training.agent.TaskSetup`'s ``make_train_env``)
    gets ``env.set_seed(seed)`` (its goals and poses), the process's torch RNG (random
    actions, the actor's samples) is seeded with ``seed`` too, and the env is wrapped in
    ``make_transform()``. Picklable (with picklable makers), as ``MultiSyncCollector`` needs.

    Examples:
        >>> from functools import partial
        >>> from acsf_torchrl.envs import make_multigoal_reacher
        >>> make = partial(train_transform, None)
        >>> a, b = (WorkerEnv(make_multigoal_reacher, make, seed=s) for s in worker_seeds(0, 2))
        >>> torch.equal(a().reset()["observation"], a().reset()["observation"])
        True
        >>> torch.equal(a().reset()["observation"], b().reset()["observation"])
        False
    """

    make_env: Callable[[], EnvBase]
    make_transform: Callable[[], Transform]
    seed: int

    def __call__(self) -> TransformedEnv:
        torch.manual_seed(self.seed)
        env = self.make_env()
        env.set_seed(self.seed)
        return TransformedEnv(env, self.make_transform())


def collector_devices(
    env_device: torch.device, device: torch.device, storing_device: torch.device | None = None
) -> dict[str, torch.device]:
    """The collector's device arguments: the env stays on ``env_device``, the actor runs on
    ``device`` (where the updates are), the batches it yields are on ``storing_device``
    (where the replay buffer keeps them; default ``device``).

    Examples:
        >>> cpu, cuda = torch.device("cpu"), torch.device("cuda")
        >>> collector_devices(cpu, cuda) == {
        ...     "env_device": cpu, "policy_device": cuda, "storing_device": cuda}
        True
        >>> collector_devices(cpu, cuda, cpu)["storing_device"]  # a memmap replay buffer's
        device(type='cpu')
    """
    storing_device = device if storing_device is None else storing_device
    return {"env_device": env_device, "policy_device": device, "storing_device": storing_device}


def on_device(
    module: TensorDictModuleBase | None, device: torch.device | None
) -> TensorDictModuleBase | None:
    """``module``, or a copy of it on ``device`` when some of its tensors are elsewhere.

    The env's transforms (phi) run with the env, on its device; the original stays where
    the loss uses it.

    Examples:
        >>> from tensordict.nn import TensorDictModule
        >>> phi = TensorDictModule(torch.nn.Linear(2, 2), in_keys=["x"], out_keys=["y"])
        >>> on_device(phi, torch.device("cpu")) is phi, on_device(None, torch.device("cpu"))
        (True, None)
        >>> moved = on_device(phi, torch.device("meta"))  # "meta": a device without data
        >>> moved.module.weight.device, phi.module.weight.device
        (device(type='meta'), device(type='cpu'))
    """
    if module is None or device is None:
        return module
    tensors = [*module.parameters(), *module.buffers()]
    if all(t.device == device for t in tensors):
        return module
    return copy.deepcopy(module).to(device)


def _without_trajectory_ids(batch: TensorDictBase) -> TensorDictBase:
    return batch.exclude("collector")


def collection_policy(
    actor: TensorDictModuleBase, replay_buffer: ReplayBuffer
) -> TensorDictModuleBase:
    """What the collector runs: :func:`~acsf_torchrl.modules.sampling_policy` (the actor's
    actions, drawn directly), or the actor itself when the buffer already holds entries only the
    actor writes (a run resumed from a checkpoint it collected), so every row has them."""
    policy = sampling_policy(actor)
    if policy is actor or not len(replay_buffer):
        return policy
    stored = set(replay_buffer.storage[:1].keys(include_nested=True, leaves_only=True))
    return actor if (set(actor.out_keys) - set(policy.out_keys)) & stored else policy


def make_collector(
    env: TransformedEnv,
    actor: TensorDictModuleBase,
    *,
    make_env: Callable[[], EnvBase],
    make_transform: Callable[[], Transform],
    num_workers: int,
    seed: int,
    frames_per_batch: int,
    total_frames: int,
    init_random_frames: int,
    device: torch.device,
    storing_device: torch.device | None = None,
    backend: str = "local",
) -> BaseCollector:
    """The training loop's collector: ``Collector(env)`` for one worker, else a ``MultiSyncCollector``.

    One worker steps ``env`` (the loop's training env) in this process. ``num_workers > 1``
    leaves ``env`` alone (its specs built the actor) and steps ``num_workers`` envs
    ``make_env()`` under ``make_transform()`` in their processes (:class:`WorkerEnv`,
    seeded by :func:`worker_seeds`, on ``env``'s device); ``frames_per_batch`` is their
    total (``validate_config`` asks for a multiple of ``num_workers``). The actor is
    feed-forward: no ``InitTracker``.

    ``backend="ray"`` (:data:`BACKENDS`) runs the ``num_workers`` (one or more) collectors
    as Ray actors instead (TorchRL's ``RayCollector``, synchronous, the same
    :class:`WorkerEnv` makers; on the Ray cluster ``RAY_ADDRESS`` names, else a local Ray
    instance). Its actors run the actor on CPU and send their batches back on CPU.
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown collector backend {backend!r}: expected one of {BACKENDS}.")
    makers = [WorkerEnv(make_env, make_transform, seed=s) for s in worker_seeds(seed, num_workers)]
    if backend == "ray":
        return _ray_collector(
            makers,
            actor,
            frames_per_batch=frames_per_batch,
            total_frames=total_frames,
            init_random_frames=init_random_frames,
            env_device=env.device,
        )
    devices = collector_devices(env.device, device, storing_device)
    if num_workers == 1:
        return Collector(
            env,
            actor,
            frames_per_batch=frames_per_batch,
            total_frames=total_frames,
            init_random_frames=init_random_frames,
            **devices,
            auto_register_policy_transforms=False,  # a feed-forward actor needs no InitTracker
            track_traj_ids=False,  # no trajectory ids: transitions are sampled one by one
        )
    return MultiSyncCollector(
        makers,
        actor,
        frames_per_batch=frames_per_batch,
        total_frames=total_frames,
        init_random_frames=init_random_frames,
        **devices,
        auto_register_policy_transforms=False,
        cat_results="stack",
        postproc=_without_trajectory_ids,  # as the one-worker Collector's batches
        # the workers copy the actor's weights before every batch, never in the middle of one
        weight_sync_schemes={"policy": SharedMemWeightSyncScheme(atomic=True)},
        update_at_each_batch=True,
        num_threads=torch.get_num_threads(),  # the training process keeps its thread count
    )


def _ray_collector(
    makers: list[WorkerEnv],
    actor: TensorDictModuleBase,
    *,
    frames_per_batch: int,
    total_frames: int,
    init_random_frames: int,
    env_device: torch.device,
) -> BaseCollector:
    if importlib.util.find_spec("ray") is None:
        raise ImportError(
            "collector.backend=ray needs Ray: pip install 'acsf_torchrl[ray]' (or ray)."
        )
    from torchrl.collectors.distributed import RayCollector

    cpu = torch.device("cpu")
    collector = RayCollector(
        makers,
        actor,
        collector_class=Collector,
        collector_kwargs={"auto_register_policy_transforms": False, "track_traj_ids": False},
        frames_per_batch=frames_per_batch,
        total_frames=total_frames,
        init_random_frames=init_random_frames,  # each actor its share
        **collector_devices(env_device, cpu, cpu),
        sync=True,  # every batch holds frames_per_batch / num_workers frames of each actor
        update_after_each_batch=True,
        remote_configs={"num_cpus": 1},  # TorchRL's default also reserves 2 GiB per actor
    )
    collector.update_policy_weights_()  # the actors start from the actor's weights
    return collector
