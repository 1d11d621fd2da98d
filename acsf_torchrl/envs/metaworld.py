"""Meta-World tasks (paper section 4) as one multi-task TorchRL env.

Design: one :class:`~torchrl.envs.EnvBase` (:class:`MetaWorldMultiTaskEnv`) holds
one Meta-World env per task and picks a task on every reset (uniformly, or a
fixed one, or the one asked for in the reset tensordict). One env therefore
serves a single collector that trains all tasks jointly, as in the paper's joint
reach + door-close experiment, with batch size ``[]`` so that
:class:`~torchrl.envs.ParallelEnv` / :class:`~torchrl.envs.SerialEnv` batch it as
usual. The base env emits Meta-World's full 39-dim observation and a
``"task_id"``; :func:`make_metaworld` appends :class:`GoalTransform` to split the
goal position out of the observation, so the goal handling is the library's
reusable transform rather than env code.

Goals: each Meta-World env draws its goal (and object placement) from its own
random-reset space with its own seeded generator, the mechanism Meta-World uses
to build its benchmark task lists (``seeded_rand_vec``), so goals vary per
episode and are reproducible from ``seed``. With ``randomize_goals=False`` each
task keeps the one goal drawn when the env is seeded (the paper's single-goal tasks).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from metaworld.env_dict import ALL_V3_ENVIRONMENTS
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase, TransformedEnv

from acsf_torchrl import keys
from acsf_torchrl.envs.goal_transform import GoalTransform

__all__ = [
    "METAWORLD_GOAL_DIM",
    "METAWORLD_OBS_DIM",
    "METAWORLD_TASKS",
    "MetaWorldMultiTaskEnv",
    "make_metaworld",
]

#: Task names supported (env + scripted expert + tests): the paper's reach and
#: door-close (trained jointly) and reach-wall (the "reacher with an obstacle").
METAWORLD_TASKS: tuple[str, ...] = ("reach-v3", "door-close-v3", "reach-wall-v3")
#: Meta-World's observation: hand xyz, gripper opening, 14 object entries, the same
#: 18 for the previous frame, then the goal xyz (last 3 entries).
METAWORLD_OBS_DIM = 39
METAWORLD_GOAL_DIM = 3


def _check_tasks(tasks: Sequence[str]) -> tuple[str, ...]:
    if isinstance(tasks, str):
        tasks = (tasks,)
    tasks = tuple(tasks)
    if not tasks:
        raise ValueError(f"tasks must name at least one of {list(METAWORLD_TASKS)}.")
    for name in tasks:
        if name not in METAWORLD_TASKS:
            raise ValueError(
                f"unknown Meta-World task {name!r}: expected names from {list(METAWORLD_TASKS)}."
            )
    if len(set(tasks)) != len(tasks):
        raise ValueError(f"tasks must not repeat a name, got {list(tasks)}.")
    return tasks


def _make_raw_env(name: str, max_episode_steps: int):
    """A Meta-World env with the goal in its observation and a fresh goal each reset."""
    # Meta-World has no public switch for the private attributes set here and in _set_seed:
    # tests/test_private_names.py checks that it still reads them.
    env = ALL_V3_ENVIRONMENTS[name]()
    env._partially_observable = False  # the goal goes in the observation's last 3 entries
    del env.sawyer_observation_space  # cached with a zero goal: recompute (used to clip)
    env._freeze_rand_vec = False
    env.seeded_rand_vec = True  # draw goals from env.np_random, seeded by env.seed()
    env._set_task_called = True  # we manage goals ourselves, no set_task/Task needed
    env.max_path_length = max_episode_steps
    return env


class MetaWorldMultiTaskEnv(EnvBase):
    """Several Meta-World tasks behind one env; a task is picked on each reset.

    Outputs, root and ``"next"``: ``"observation"`` (Meta-World's full 39-dim
    observation, goal included), ``"task_id"`` (index into ``tasks``, shape
    ``[1]``) and ``"success"`` (Meta-World's ``info["success"]``, False at reset).
    Reward is Meta-World's (v2 reward, in ``[0, 10]``). ``("next", "terminated")``
    is always False (Meta-World never terminates); the time limit shows as
    ``truncated``. Use :func:`make_metaworld` for the goal split out of the
    observation.

    A reset picks the task in this order: the ``"task_id"`` of the reset
    tensordict when called as ``env.reset(td, set_state=True)`` (TorchRL's
    deterministic-reset API; ``"task_id"`` is the env's state spec), else ``task``
    if fixed, else uniformly at random. Rollouts and collectors reset with
    ``set_state=False``, so a ``"task_id"`` carried over from the last episode
    never pins the task.

    Args:
        tasks: Meta-World task names, a subset of :data:`METAWORLD_TASKS`.

    Keyword Args:
        task: a task name from ``tasks`` to use on every reset instead of sampling.
        randomize_goals: draw a new goal every episode (else one goal per task, drawn
            when the env is seeded).
        max_episode_steps: steps before ``truncated`` (Meta-World's horizon is 500).
        seed: seed for task sampling and each task's goals.
        device: device of the output tensors.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> env = MetaWorldMultiTaskEnv(("reach-v3", "door-close-v3"), seed=0)
        >>> td = env.reset(TensorDict({"task_id": torch.tensor([1])}), set_state=True)
        >>> td["task_id"], td["observation"].shape
        (tensor([1]), torch.Size([39]))
        >>> td = env.rand_step(td)
        >>> td["next", "success"], td["next", "terminated"]
        (tensor([False]), tensor([False]))
    """

    # ``_reset`` honours a task passed in the reset tensordict: ``reset(td, set_state=True)``.
    _supports_set_state = True

    def __init__(
        self,
        tasks: Sequence[str] = ("reach-v3", "door-close-v3"),
        *,
        task: str | None = None,
        randomize_goals: bool = True,
        max_episode_steps: int = 500,
        seed: int | None = None,
        device: torch.device | str = "cpu",
    ) -> None:
        super().__init__(device=device, batch_size=torch.Size([]))
        self.tasks = _check_tasks(tasks)
        if task is not None and task not in self.tasks:
            raise ValueError(f"task {task!r} is not one of tasks={list(self.tasks)}.")
        if max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be >= 1, got {max_episode_steps}.")
        self.fixed_task = None if task is None else self.tasks.index(task)
        self.randomize_goals = randomize_goals
        self.max_episode_steps = max_episode_steps
        self._envs = [_make_raw_env(name, max_episode_steps) for name in self.tasks]
        self._task = 0
        self._make_specs()
        self._set_seed(seed)

    def _make_specs(self) -> None:
        f32, dev = torch.float32, self.device
        bool_spec = Categorical(2, shape=(1,), dtype=torch.bool, device=dev)
        task_spec = Categorical(len(self.tasks), shape=(1,), dtype=torch.int64, device=dev)
        self.observation_spec = Composite(
            {
                keys.OBSERVATION: Unbounded(shape=(METAWORLD_OBS_DIM,), dtype=f32, device=dev),
                keys.TASK_ID: task_spec,
                # success lives with the observations so that it is in the spec at reset too.
                keys.SUCCESS: bool_spec.clone(),
            },
        )
        # The task is also state: reset(td, set_state=True) reads it (and TransformedEnv
        # forwards only state keys to its base env's reset).
        self.state_spec = Composite({keys.TASK_ID: task_spec.clone()})
        self.action_spec = Bounded(low=-1.0, high=1.0, shape=(4,), dtype=f32, device=dev)
        self.reward_spec = Unbounded(shape=(1,), dtype=f32, device=dev)
        self.full_done_spec = Composite(
            {
                keys.DONE: bool_spec.clone(),
                keys.TERMINATED: bool_spec.clone(),
                keys.TRUNCATED: bool_spec.clone(),
            },
        )

    def _choose_task(self, tensordict: TensorDictBase | None, set_state: bool) -> int:
        request = None
        if set_state and tensordict is not None:
            request = tensordict.get(keys.TASK_ID, None)
        if request is not None:
            index = int(request.reshape(-1)[0])
            if not 0 <= index < len(self.tasks):
                raise ValueError(
                    f"task_id={index} is not a task index for "
                    f"tasks={list(self.tasks)} (expected 0..{len(self.tasks) - 1})."
                )
            return index
        if self.fixed_task is not None:
            return self.fixed_task
        return int(self._rng.integers(len(self.tasks)))

    def _observe(self, obs: np.ndarray, success: bool) -> TensorDict:
        return TensorDict(
            {
                keys.OBSERVATION: torch.as_tensor(obs, dtype=torch.float32),
                keys.TASK_ID: torch.tensor([self._task]),
                keys.SUCCESS: torch.tensor([success]),
            },
        )

    def _rng_states(self) -> dict[str, Any]:
        return copy.deepcopy(
            {
                "tasks": self._rng.bit_generator.state,
                "envs": [env.np_random.bit_generator.state for env in self._envs],
            }
        )

    def get_rng_state(self) -> dict[str, Any]:
        """The task and goal RNGs as they were before the last reset drew the current episode.

        Plain values, for a checkpoint. A new env given it by :meth:`set_rng_state` redraws
        that episode's task and goal at its first reset (a resumed run replays them).

        Examples:
            >>> env = MetaWorldMultiTaskEnv(("reach-v3", "door-close-v3"), seed=0)
            >>> first = env.reset()
            >>> other = MetaWorldMultiTaskEnv(("reach-v3", "door-close-v3"), seed=3)
            >>> other.set_rng_state(env.get_rng_state())
            >>> torch.equal(other.reset()["observation"], first["observation"])
            True
        """
        return copy.deepcopy(self._rng_at_reset)

    def set_rng_state(self, state: dict[str, Any]) -> None:
        """Restores what :meth:`get_rng_state` returned (see its example)."""
        if len(state["envs"]) != len(self._envs):
            raise ValueError(
                f"the RNG state has {len(state['envs'])} task envs, this env {len(self._envs)}."
            )
        self._rng.bit_generator.state = state["tasks"]
        for env, env_state in zip(self._envs, state["envs"], strict=True):
            env.np_random.bit_generator.state = env_state
        self._rng_at_reset = self._rng_states()

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        self._rng_at_reset = self._rng_states()
        self._task = self._choose_task(tensordict, bool(kwargs.get("set_state")))
        obs, _ = self._envs[self._task].reset()
        td = self._observe(obs, False)
        false = torch.zeros(1, dtype=torch.bool)
        td.update({keys.DONE: false, keys.TERMINATED: false.clone(), keys.TRUNCATED: false.clone()})
        return td.to(self.device)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get(keys.ACTION).detach().cpu().clamp(-1.0, 1.0).numpy()
        obs, reward, terminated, truncated, info = self._envs[self._task].step(action)
        td = self._observe(obs, bool(info["success"]))
        td.update(
            {
                keys.REWARD: torch.tensor([float(reward)], dtype=torch.float32),
                keys.DONE: torch.tensor([bool(terminated or truncated)]),
                keys.TERMINATED: torch.tensor([bool(terminated)]),
                keys.TRUNCATED: torch.tensor([bool(truncated)]),
            }
        )
        return td.to(self.device)

    def _set_seed(self, seed: int | None) -> None:
        children = np.random.SeedSequence(seed).spawn(len(self._envs) + 1)
        self._rng = np.random.default_rng(children[0])
        for env, child in zip(self._envs, children[1:], strict=True):
            env.seed(int(child.generate_state(1)[0]))
            env._freeze_rand_vec = False
            if not self.randomize_goals:  # draw this task's single goal now, then keep it
                env.reset()
                env._freeze_rand_vec = True
        self._rng_at_reset = self._rng_states()


def make_metaworld(
    tasks: Sequence[str] = ("reach-v3", "door-close-v3"),
    *,
    task: str | None = None,
    randomize_goals: bool = True,
    seed: int | None = None,
    device: torch.device | str = "cpu",
    max_episode_steps: int = 500,
) -> TransformedEnv:
    """Builds the Meta-World multi-task env with the goal split out of the observation.

    One env samples a task per episode (see :class:`MetaWorldMultiTaskEnv` for why),
    wrapped in :class:`GoalTransform`: ``"observation"`` is Meta-World's observation
    without the goal (36 dims) and ``"goal"`` is the task one-hot over ``tasks``
    followed by the goal xyz (``len(tasks) + 3`` dims), root and ``"next"``. Also
    output: ``"task_id"``, and ``"success"`` from Meta-World's info. A reset may ask
    for a task: ``env.reset(TensorDict({"task_id": torch.tensor([i])}), set_state=True)``.

    Args:
        tasks: task names, a subset of :data:`METAWORLD_TASKS` (order fixes the one-hot).

    Keyword Args:
        task: name of a task to use on every reset instead of sampling one.
        randomize_goals: new goal each episode (else one goal per task, fixed by ``seed``).
        seed: seed for task sampling and goals.
        device: device of the output tensors.
        max_episode_steps: env steps per episode (time limit, reported as ``truncated``).

    Raises:
        ValueError: an unknown or repeated task name, or ``task`` not in ``tasks``.

    Examples:
        >>> env = make_metaworld(("reach-v3", "door-close-v3"), seed=0, max_episode_steps=5)
        >>> td = env.rollout(5)
        >>> td["observation"].shape, td["next", "goal"].shape
        (torch.Size([5, 36]), torch.Size([5, 5]))
        >>> bool(td["next", "truncated"][-1]), bool(td["next", "terminated"].any())
        (True, False)
        >>> make_metaworld(("push-v3",))
        Traceback (most recent call last):
        ...
        ValueError: unknown Meta-World task 'push-v3': expected names from ['reach-v3', 'door-close-v3', 'reach-wall-v3'].
    """
    base = MetaWorldMultiTaskEnv(
        tasks,
        task=task,
        randomize_goals=randomize_goals,
        max_episode_steps=max_episode_steps,
        seed=seed,
        device=device,
    )
    split = GoalTransform(
        goal_slice=slice(-METAWORLD_GOAL_DIM, None),
        task_key=keys.TASK_ID,
        num_tasks=len(base.tasks),
    )
    return TransformedEnv(base, split)
