"""Multi-goal 2D reacher on dm_control's reacher physics (paper section 4).

The env steps dm_control's ``reacher`` MuJoCo model directly (no ``dm_env``
wrapper, no ``DMControlEnv``): the goal is ours, not the task's, so the only
part of dm_control we need is the physics, and skipping its wrappers keeps the
env close to raw physics speed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from dm_control.suite import reacher as dm_reacher
from dm_control.suite.utils import randomizers
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from acsf_torchrl import keys

__all__ = [
    "REACHER_ARM_LENGTHS",
    "REACHER_MAX_GOAL_RADIUS",
    "REACHER_MIN_GOAL_RADIUS",
    "REACHER_SUCCESS_RADIUS",
    "REACHER_TEST_GOALS",
    "REACHER_TRAIN_GOALS",
    "MultiGoalReacherEnv",
    "make_multigoal_reacher",
    "reacher_annulus_goals",
    "reacher_episode_success",
    "reacher_final_distance",
    "reacher_goal_reward",
    "reacher_rollout_success",
]

#: Shoulder-to-wrist and wrist-to-finger lengths of dm_control's reacher (reacher.xml).
REACHER_ARM_LENGTHS = (0.12, 0.12)
#: The wrist is limited to +-160 deg, so the finger cannot come closer than ~0.042
#: to the base; the outer edge is 0.24. Goals must sit inside this annulus with a margin.
REACHER_MIN_GOAL_RADIUS = 0.05
REACHER_MAX_GOAL_RADIUS = 0.22
#: reacher-easy's target radius: a step is a success when the finger is this close.
REACHER_SUCCESS_RADIUS = 0.05


def _ring(radius: float, n: int, offset_deg: float) -> list[list[float]]:
    angles = [math.radians(offset_deg + 360.0 * k / n) for k in range(n)]
    return [[radius * math.cos(a), radius * math.sin(a)] for a in angles]


#: 8 training goals: 4 on a ring of radius 0.10 (at 0, 90, 180, 270 deg) and 4 on a
#: ring of radius 0.18 (at 45, 135, 225, 315 deg).
REACHER_TRAIN_GOALS = torch.tensor(_ring(0.10, 4, 0.0) + _ring(0.18, 4, 45.0))
#: 12 held-out goals, none closer than 0.05 to a training goal: *between* the train
#: rings (radius 0.14, at 22.5 + 90k deg), *beyond* them (radius 0.21, at 67.5 + 90k deg)
#: and *inside* them (radius 0.06, at 22.5 + 90k deg).
REACHER_TEST_GOALS = torch.tensor(
    _ring(0.14, 4, 22.5) + _ring(0.21, 4, 67.5) + _ring(0.06, 4, 22.5)
)

_SPLITS = {"train": REACHER_TRAIN_GOALS, "test": REACHER_TEST_GOALS}


def reacher_annulus_goals(n: int, *, seed: int) -> torch.Tensor:
    """``n`` goals uniform (in area) over the reachable annulus, from a generator seeded by ``seed``.

    The whole goal space the train and held-out goals are taken from; independent of both.

    Examples:
        >>> goals = reacher_annulus_goals(1000, seed=0)
        >>> goals.shape, bool((goals.norm(dim=-1) >= REACHER_MIN_GOAL_RADIUS).all())
        (torch.Size([1000, 2]), True)
        >>> torch.equal(goals, reacher_annulus_goals(1000, seed=0))
        True
    """
    g = torch.Generator().manual_seed(seed)
    lo, hi = REACHER_MIN_GOAL_RADIUS**2, REACHER_MAX_GOAL_RADIUS**2
    radius = (lo + (hi - lo) * torch.rand(n, generator=g)).sqrt()
    angle = 2 * math.pi * torch.rand(n, generator=g)
    return torch.stack([radius * angle.cos(), radius * angle.sin()], -1)


def _check_goals(goals: torch.Tensor | Sequence) -> torch.Tensor:
    goals = torch.as_tensor(goals, dtype=torch.float32)
    if goals.ndim != 2 or goals.shape[-1] != 2 or goals.shape[0] == 0:
        raise ValueError(
            f"goals must be a non-empty [N, 2] tensor of xy positions, got shape {tuple(goals.shape)}."
        )
    if not goals.isfinite().all():
        idx = int((~goals.isfinite()).any(-1).nonzero()[0])
        raise ValueError(f"goal {goals[idx].tolist()} is not finite: expected xy positions.")
    radius = goals.norm(dim=-1)
    bad = (radius < REACHER_MIN_GOAL_RADIUS) | (radius > REACHER_MAX_GOAL_RADIUS)
    if bad.any():
        idx = int(bad.nonzero()[0])
        raise ValueError(
            f"goal {goals[idx].tolist()} (radius {radius[idx]:.3f}) is outside the reachable "
            f"annulus: its radius must lie in [{REACHER_MIN_GOAL_RADIUS}, {REACHER_MAX_GOAL_RADIUS}]."
        )
    return goals


class MultiGoalReacherEnv(EnvBase):
    """dm_control's two-link reacher with a goal drawn from a fixed set on each reset.

    Observation (8 dims, no goal in it): ``cos`` and ``sin`` of the shoulder and
    wrist angles, the two joint velocities, and the finger's xy position. The goal
    xy is under ``"goal"`` at the root and in ``"next"``. The reward is the dense
    ``-||finger - goal||^2`` after the step (the paper replaces dm_control's sparse
    reward with it). ``("next", "terminated")`` is always False; the time limit
    shows as ``truncated``. ``("next", "success")`` is True on steps where the
    finger is within :data:`REACHER_SUCCESS_RADIUS` of the goal;
    :func:`reacher_episode_success` turns it into the episode metric.

    A reset may pick the goal: ``env.reset(TensorDict(goal=g), set_state=True)``
    (TorchRL's way to pass state to a reset; ``"goal"`` is in the state spec, so
    this also works through a ``TransformedEnv``). Without ``set_state=True`` the
    goal is drawn from the goal set, so a goal left over in a rollout never pins it.

    With ``num_envs=N`` the env is batched (``batch_size=[N]``): N physics stepped in one
    ``step`` call, so TorchRL's per-step cost (specs, tensordict building, ``step_mdp``) is
    paid once for N frames. Partial resets follow TorchRL's ``"_reset"`` mask (what
    collectors send when some episodes end).

    Args:
        goals: ``[G, 2]`` goal positions to sample from on reset.

    Keyword Args:
        num_envs: ``None`` for an unbatched env, else the batch size N.
        frame_skip: physics steps (of 0.02 s) per env step.
        max_episode_steps: env steps before ``truncated``.
        seed: seed for goal sampling and the initial arm pose.
        device: device of the output tensors.

    Examples:
        >>> env = MultiGoalReacherEnv(REACHER_TRAIN_GOALS, seed=0)
        >>> td = env.rollout(3)
        >>> td["observation"].shape, td["next", "goal"].shape, td["next", "reward"].shape
        (torch.Size([3, 8]), torch.Size([3, 2]), torch.Size([3, 1]))
        >>> bool(td["next", "terminated"].any())
        False
        >>> MultiGoalReacherEnv(REACHER_TRAIN_GOALS, num_envs=4, seed=0).rollout(3).shape
        torch.Size([4, 3])
    """

    # frame_skip is done in _step: stop EnvBase from wrapping us in a FrameSkipTransform.
    _has_frame_skip = True
    # reset(td, set_state=True) honours a goal in td.
    _supports_set_state = True

    def __init__(
        self,
        goals: torch.Tensor,
        *,
        num_envs: int | None = None,
        frame_skip: int = 2,
        max_episode_steps: int = 100,
        seed: int | None = None,
        device: torch.device | str = "cpu",
    ) -> None:
        if num_envs is not None and (isinstance(num_envs, bool) or num_envs < 1):
            raise ValueError(f"num_envs must be None or an int >= 1, got {num_envs!r}.")
        batch = torch.Size([]) if num_envs is None else torch.Size([num_envs])
        super().__init__(device=device, batch_size=batch)
        for name, value in (("frame_skip", frame_skip), ("max_episode_steps", max_episode_steps)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}.")
        self.goals = _check_goals(goals)
        self.num_envs = num_envs
        self.frame_skip = frame_skip
        self.max_episode_steps = max_episode_steps
        n = 1 if num_envs is None else num_envs
        model = dm_reacher.get_model_and_assets()
        self._physics = [dm_reacher.Physics.from_xml_string(*model) for _ in range(n)]
        self._finger_id = self.physics.model.name2id("finger", "geom")
        self._rng = np.random.RandomState(seed)
        self._rng_at_reset = self._rng.get_state()
        self._env_rngs: list[np.random.RandomState] | None = None  # seed_each's, one per env
        self._goal = self.goals[:1].expand(n, 2).clone()  # [n, 2]
        self._steps = np.zeros(n, dtype=np.int64)
        self._state = np.zeros((n, 6))
        self._make_specs()

    @property
    def physics(self):
        """The (first) env's dm_control ``Physics``."""
        return self._physics[0]

    def _make_specs(self) -> None:
        f32, b, dev = torch.float32, self.batch_size, self.device
        self.observation_spec = Composite(
            {
                keys.OBSERVATION: Unbounded(shape=(*b, 8), dtype=f32, device=dev),
                keys.GOAL: Unbounded(shape=(*b, 2), dtype=f32, device=dev),
            },
            shape=b,
        )
        self.action_spec = Bounded(low=-1.0, high=1.0, shape=(*b, 2), dtype=f32, device=dev)
        self.reward_spec = Unbounded(shape=(*b, 1), dtype=f32, device=dev)
        bool_spec = Categorical(2, shape=(*b, 1), dtype=torch.bool, device=dev)
        self.full_done_spec = Composite(
            {
                keys.DONE: bool_spec.clone(),
                keys.TERMINATED: bool_spec.clone(),
                keys.TRUNCATED: bool_spec.clone(),
            },
            shape=b,
        )
        # success lives with the observations so that it is in the spec at reset too.
        self.observation_spec[keys.SUCCESS] = bool_spec.clone()
        # the goal is also state, so that TransformedEnv forwards it to _reset.
        self.state_spec = Composite(
            {keys.GOAL: Unbounded(shape=(*b, 2), dtype=f32, device=dev)}, shape=b
        )

    def _observe(self, *, reward: bool, **extra: torch.Tensor) -> TensorDict:
        """Observations of every env (and ``-||finger - goal||^2`` as reward), batch-shaped."""
        state = self._state  # [n, 6]: qpos, qvel, finger xy; gathered per env, math batched
        for i, physics in enumerate(self._physics):
            data = physics.data
            state[i, :2], state[i, 2:4] = data.qpos, data.qvel
            state[i, 4:] = data.geom_xpos[self._finger_id, :2]
        qpos = state[:, :2]
        obs = torch.from_numpy(
            np.concatenate([np.cos(qpos), np.sin(qpos), state[:, 2:]], axis=1).astype(np.float32)
        )  # [n, 8]
        dist2 = _finger_dist2(obs, self._goal)  # [n, 1]
        fields = {
            keys.OBSERVATION: obs,
            keys.GOAL: self._goal.clone(),
            keys.SUCCESS: dist2 <= REACHER_SUCCESS_RADIUS**2,
            **extra,
        }
        if reward:
            fields[keys.REWARD] = -dist2
        if self.num_envs is None:  # unbatched: drop the env dimension of size 1
            fields = {k: v[0] for k, v in fields.items()}
        # one TensorDict built on the right device: cheaper than update() then to()
        return TensorDict(fields, batch_size=self.batch_size, device=self.device)

    def _reset(
        self, tensordict: TensorDictBase | None = None, *, set_state: bool = False, **kwargs
    ) -> TensorDictBase:
        n = len(self._physics)
        self._rng_at_reset = self._rng.get_state()
        mask = None if tensordict is None else tensordict.get("_reset", None)
        envs = range(n) if mask is None else mask.reshape(n).nonzero().squeeze(-1).tolist()
        goal = None
        if set_state and tensordict is not None:
            goal = tensordict.get(keys.GOAL, None)
        if goal is not None:
            goal = _check_goals(goal.reshape(-1, 2).cpu())
            if len(goal) not in (1, n):
                raise ValueError(
                    f"reset got {len(goal)} goals for {n} envs: expected one goal or one per env."
                )
            goal = goal.expand(n, 2)
        for i in envs:
            rng = self._rng if self._env_rngs is None else self._env_rngs[i]
            if goal is not None:
                self._goal[i] = goal[i]
            else:
                self._goal[i] = self.goals[rng.randint(len(self.goals))]
            physics = self._physics[i]
            with physics.reset_context():
                randomizers.randomize_limited_and_rotational_joints(physics, rng)
                physics.named.model.geom_pos["target", "x"] = float(self._goal[i, 0])
                physics.named.model.geom_pos["target", "y"] = float(self._goal[i, 1])
            self._steps[i] = 0
        # envs not in the mask report their current state; TorchRL keeps theirs from the input
        false = torch.zeros(n, 1, dtype=torch.bool)
        return self._observe(
            reward=False,
            **{keys.DONE: false, keys.TERMINATED: false.clone(), keys.TRUNCATED: false.clone()},
        )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        n = len(self._physics)
        actions = tensordict.get(keys.ACTION).detach().cpu().clamp(-1.0, 1.0).reshape(n, 2)
        for physics, action in zip(self._physics, actions.numpy(), strict=True):
            physics.set_control(action)
            for _ in range(self.frame_skip):
                physics.step()
        self._steps += 1
        truncated = torch.from_numpy(self._steps >= self.max_episode_steps).reshape(n, 1)
        return self._observe(
            reward=True,
            **{
                keys.DONE: truncated.clone(),
                keys.TERMINATED: torch.zeros(n, 1, dtype=torch.bool),
                keys.TRUNCATED: truncated,
            },
        )

    def _set_seed(self, seed: int | None) -> None:
        self._rng = np.random.RandomState(seed)
        self._rng_at_reset = self._rng.get_state()
        self._env_rngs = None

    def seed_each(self, seeds: Sequence[int]) -> None:
        """Gives env ``i`` of the batch its own RNG, seeded with ``seeds[i]``.

        From then on env ``i`` draws its goals (those a reset does not give) and poses as an
        unbatched env seeded with ``seeds[i]`` would, so N seeded episodes run as one batch
        start from the states they start from one by one (``evaluate_episodes`` on a batched
        env). :meth:`set_seed` gives the batch one RNG again.

        Examples:
            >>> one = MultiGoalReacherEnv(REACHER_TRAIN_GOALS)
            >>> starts = []
            >>> for seed in (3, 4):
            ...     _ = one.set_seed(seed)
            ...     starts.append(one.reset()["observation"])
            >>> batch = MultiGoalReacherEnv(REACHER_TRAIN_GOALS, num_envs=2)
            >>> batch.seed_each([3, 4])
            >>> torch.equal(batch.reset()["observation"], torch.stack(starts))
            True
        """
        if len(seeds) != len(self._physics):
            raise ValueError(
                f"seed_each got {len(seeds)} seeds for {len(self._physics)} envs: expected one "
                "per env."
            )
        self._env_rngs = [np.random.RandomState(seed) for seed in seeds]

    def get_rng_state(self) -> dict[str, Any]:
        """The goal / pose RNG as it was before the last reset drew the current episode.

        Tensors and numbers, for a checkpoint. A new env given it by :meth:`set_rng_state`
        redraws that episode at its first reset: a resumed run replays the goals and poses
        of the uninterrupted one (exactly when it was saved between episodes, for one env).

        Examples:
            >>> env = MultiGoalReacherEnv(REACHER_TRAIN_GOALS, seed=0)
            >>> first = env.reset()["goal"]
            >>> other = MultiGoalReacherEnv(REACHER_TRAIN_GOALS, seed=5)
            >>> other.set_rng_state(env.get_rng_state())
            >>> torch.equal(other.reset()["goal"], first)
            True
        """
        _, key, pos, has_gauss, cached = self._rng_at_reset
        return {
            "keys": torch.from_numpy(key.astype(np.int64)),
            "pos": int(pos),
            "has_gauss": int(has_gauss),
            "cached": float(cached),
        }

    def set_rng_state(self, state: dict[str, Any]) -> None:
        """Restores what :meth:`get_rng_state` returned (see its example)."""
        key = state["keys"].numpy().astype(np.uint32)
        self._rng.set_state(("MT19937", key, state["pos"], state["has_gauss"], state["cached"]))
        self._rng_at_reset = self._rng.get_state()


def make_multigoal_reacher(
    split: str = "train",
    *,
    goals: torch.Tensor | None = None,
    num_envs: int | None = None,
    seed: int | None = None,
    device: torch.device | str = "cpu",
    max_episode_steps: int = 100,
    frame_skip: int = 2,
) -> MultiGoalReacherEnv:
    """Builds the multi-goal reacher on a goal split.

    Args:
        split: ``"train"`` (:data:`REACHER_TRAIN_GOALS`) or ``"test"``
            (:data:`REACHER_TEST_GOALS`, held out). Ignored when ``goals`` is given.

    Keyword Args:
        goals: ``[N, 2]`` goals to use instead of the split's.
        num_envs: ``None`` (unbatched) or the number of envs stepped together
            (``batch_size=[num_envs]``, see :class:`MultiGoalReacherEnv`).
        seed: seed for goal sampling and initial poses.
        device: device of the output tensors.
        max_episode_steps: env steps per episode (time limit, reported as ``truncated``).
        frame_skip: physics steps of 0.02 s per env step.

    Examples:
        >>> env = make_multigoal_reacher("test", seed=0)
        >>> td = env.reset()
        >>> any(torch.equal(td["goal"], g) for g in REACHER_TEST_GOALS)
        True
        >>> make_multigoal_reacher("val")
        Traceback (most recent call last):
        ...
        ValueError: unknown split 'val': expected one of ['train', 'test'].
    """
    if goals is None:
        if split not in _SPLITS:
            raise ValueError(f"unknown split {split!r}: expected one of {list(_SPLITS)}.")
        goals = _SPLITS[split]
    return MultiGoalReacherEnv(
        goals,
        num_envs=num_envs,
        frame_skip=frame_skip,
        max_episode_steps=max_episode_steps,
        seed=seed,
        device=device,
    )


def reacher_episode_success(success: torch.Tensor, *, tail_fraction: float = 0.1) -> torch.Tensor:
    """Episode success: the finger stays within the target radius over the episode's tail.

    Args:
        success: per-step success flags of whole episodes, ``[*B, T]`` or ``[*B, T, 1]``
            (``rollout["next", "success"]``).

    Keyword Args:
        tail_fraction: the share of the last steps that must all be successes.

    Returns:
        A boolean tensor of shape ``[*B]``.

    Examples:
        >>> flags = torch.tensor([[False] * 9 + [True], [True] * 9 + [False]])
        >>> reacher_episode_success(flags)
        tensor([ True, False])
    """
    if not 0.0 < tail_fraction <= 1.0:
        raise ValueError(f"tail_fraction must be in (0, 1], got {tail_fraction}.")
    if success.ndim >= 2 and success.shape[-1] == 1:
        success = success.squeeze(-1)
    horizon = success.shape[-1]
    tail = max(1, math.ceil(tail_fraction * horizon))
    return success[..., -tail:].all(dim=-1)


def reacher_rollout_success(rollout: TensorDictBase) -> torch.Tensor:
    """:func:`reacher_episode_success` of an episode's rollout ``[*B, T]``: the evaluators'
    ``success_fn`` on the reacher.

    Examples:
        >>> from tensordict import TensorDict
        >>> flags = torch.tensor([False] * 9 + [True]).unsqueeze(-1)
        >>> reacher_rollout_success(TensorDict({"next": {"success": flags}}, [10]))
        tensor(True)
    """
    return reacher_episode_success(rollout["next", keys.SUCCESS])


def reacher_final_distance(rollout: TensorDictBase) -> torch.Tensor:
    """The finger's distance to the goal after an episode's last step, from its rollout ``[T]``.

    The observation's last two entries are the finger's xy position
    (:class:`MultiGoalReacherEnv`).

    Examples:
        >>> from tensordict import TensorDict
        >>> obs = torch.zeros(3, 8)
        >>> obs[-1, -2:] = torch.tensor([0.3, 0.4])
        >>> rollout = TensorDict({"next": {"observation": obs, "goal": torch.zeros(3, 2)}}, [3])
        >>> reacher_final_distance(rollout)
        tensor(0.5000)
    """
    finger = rollout["next", keys.OBSERVATION][-1, -2:]
    return (finger - rollout["next", keys.GOAL][-1]).norm()


def _finger_dist2(observation: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    # the observation's last two entries are the finger's xy: its squared distance to the goal
    return ((observation[..., -2:] - goal) ** 2).sum(-1, keepdim=True)


def reacher_goal_reward(transitions: TensorDictBase) -> torch.Tensor:
    """The env's reward ``-||finger' - g||^2`` of transitions ``[*B]`` for the goal each carries.

    What :class:`MultiGoalReacherEnv` writes as ``("next", "reward")``, recomputed from the
    next observation and the root ``"goal"``: the reward of a transition given another goal
    (hindsight relabelling, :mod:`acsf_torchrl.training.relabel`). Returns ``[*B, 1]``.

    Examples:
        >>> from tensordict import TensorDict
        >>> obs = torch.zeros(2, 8)
        >>> obs[:, -2:] = torch.tensor([[0.1, 0.0], [0.0, 0.2]])
        >>> td = TensorDict({"goal": torch.zeros(2, 2), "next": {"observation": obs}}, [2])
        >>> reacher_goal_reward(td).squeeze(-1)
        tensor([-0.0100, -0.0400])
    """
    return -_finger_dist2(transitions["next", keys.OBSERVATION], transitions[keys.GOAL])
