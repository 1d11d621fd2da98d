"""The evaluation protocol, the one home: seeded deterministic episodes, their mean metrics.

Episode ``i`` starts from ``env.set_seed(seed + i)``, so two policies (or two points of one
learning curve) evaluated with the same seed start from the same states and differ by their
actions only. A batched env (``batch_size=[N]``, with a ``seed_each`` method such as
:meth:`~acsf_torchrl.envs.reacher.MultiGoalReacherEnv.seed_each`) runs N of those episodes at
once, from the same starts: the policy acts on N states per call, so its actions match the
one-by-one run's up to float rounding (tests/test_evaluation.py measures how close). The
training recipes, the transfer recipes and :func:`~acsf_torchrl.transfer.zero_shot_transfer`
all evaluate with :func:`evaluate_episodes`; the reacher's evaluation (its splits' goals, its
success rule and final distance) is :func:`reacher_evaluation_goals` and
:func:`evaluate_reacher`, for its recipe and the benchmarks that evaluate its agents.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import Tensor
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from acsf_torchrl import envs, keys  # envs' reacher names import dm_control on first use

__all__ = ["evaluate_episodes", "evaluate_reacher", "reacher_evaluation_goals"]


def _episode_starts(
    goals: Tensor | Sequence[TensorDictBase] | None, goal: Tensor | None, num_episodes: int | None
) -> list[TensorDictBase | None]:
    if goals is not None:
        if goal is not None or num_episodes is not None:
            raise ValueError("pass goals (one episode each) or goal and num_episodes, not both.")
        if isinstance(goals, Tensor):
            return [TensorDict({keys.GOAL: g}) for g in goals]
        return list(goals)
    if num_episodes is None:
        raise ValueError("pass num_episodes (or goals, one episode each).")
    if goal is None:
        return [None] * num_episodes
    return [TensorDict({keys.GOAL: goal})] * num_episodes


def _one_by_one(env, policy, starts, max_steps: int, seed: int) -> Iterator[TensorDictBase]:
    for i, start in enumerate(starts):
        env.set_seed(seed + i)
        if start is None:
            start = env.reset()
        else:
            start = env.reset(start.clone().to(env.device), set_state=True)
        yield env.rollout(max_steps, policy, auto_reset=False, tensordict=start)


def _batched(env, policy, starts, max_steps: int, seed: int) -> Iterator[TensorDictBase]:
    seed_each = getattr(env, "seed_each", None)
    if len(env.batch_size) != 1 or seed_each is None:
        raise TypeError(
            f"evaluate_episodes got an env of batch_size {list(env.batch_size)}: expected an "
            "unbatched env, or one of batch_size [N] with a seed_each(seeds) method (one seeded "
            "RNG per env, MultiGoalReacherEnv's)."
        )
    n = env.batch_size[0]
    for first in range(0, len(starts), n):
        chunk = starts[first : first + n]
        seed_each([seed + first + j for j in range(n)])  # the last chunk padded with its last
        if chunk[0] is None:  # _episode_starts: all None or none
            start = env.reset()
        else:
            padded = [*chunk, *[chunk[-1]] * (n - len(chunk))]
            start = torch.stack([s.clone() for s in padded]).to(env.device)
            start = env.reset(start, set_state=True)
        rollout = env.rollout(max_steps, policy, auto_reset=False, tensordict=start)
        ends = rollout.get(("next", "done"))[:, -1].reshape(n)
        if ends.any() and not ends.all():  # the rollout stops at the first end
            raise ValueError(
                "a batched evaluation's episodes ended at different steps: a batched env runs "
                "episodes of one length only (a time limit); evaluate on an unbatched env."
            )
        yield from rollout[: len(chunk)].unbind(0)


@torch.no_grad()
def evaluate_episodes(
    env: EnvBase,
    policy: TensorDictModuleBase,
    *,
    max_steps: int,
    seed: int,
    num_episodes: int | None = None,
    goal: Tensor | None = None,
    goals: Tensor | Sequence[TensorDictBase] | None = None,
    success_fn: Callable[[TensorDictBase], Tensor] | None = None,
    distance_fn: Callable[[TensorDictBase], Tensor] | None = None,
) -> dict[str, float]:
    """Mean return (success, final distance) of ``policy`` over seeded deterministic episodes.

    Args:
        env: the task's env: unbatched, or batched (``batch_size=[N]``) with a
            ``seed_each(seeds)`` method, which then runs N episodes at a time (the last group
            padded) from the starts they have one by one; its episodes must all end together.
        policy: the policy to evaluate; it acts deterministically (its mode).

    Keyword Args:
        max_steps: steps per episode.
        seed: seed of the first episode; episode ``i`` runs after ``env.set_seed(seed + i)``.
        num_episodes: episodes to average over (with ``goal``, or with neither).
        goal: pinned at each reset with ``env.reset(TensorDict(goal=...), set_state=True)``.
        goals: one episode per entry instead: a ``[N, g]`` tensor of goals or reset
            tensordicts (e.g. a Meta-World ``task_id``), each passed as
            ``env.reset(td, set_state=True)``.
        success_fn: maps one episode's rollout to a boolean; its mean is ``"success"``.
        distance_fn: maps one episode's rollout to a distance; its mean is ``"final_distance"``.

    Returns:
        ``{"return"[, "success"][, "final_distance"]}``, in that order.

    Examples:
        >>> from acsf_torchrl.envs import make_multigoal_reacher
        >>> from torchrl.envs.utils import RandomPolicy
        >>> env = make_multigoal_reacher("test", seed=0, max_episode_steps=5)
        >>> m = evaluate_episodes(env, RandomPolicy(env.action_spec), num_episodes=2,
        ...                       max_steps=5, seed=0, goal=torch.tensor([0.1, 0.1]))
        >>> sorted(m), m["return"] < 0
        (['return'], True)
        >>> goals = torch.tensor([[0.1, 0.1], [0.0, -0.15]])  # one episode per goal
        >>> m = evaluate_episodes(env, RandomPolicy(env.action_spec), goals=goals, max_steps=5,
        ...                       seed=0, success_fn=lambda r: r["next", "success"].any())
        >>> list(m), 0.0 <= m["success"] <= 1.0  # the random actions vary: the keys do not
        (['return', 'success'], True)
    """
    returns, successes, distances = [], [], []
    starts = _episode_starts(goals, goal, num_episodes)
    episodes = _one_by_one if env.batch_size == torch.Size([]) else _batched
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for rollout in episodes(env, policy, starts, max_steps, seed):
            returns.append(rollout.get(keys.NEXT_REWARD).sum().item())
            if success_fn is not None:
                successes.append(float(success_fn(rollout)))
            if distance_fn is not None:
                distances.append(float(distance_fn(rollout)))
    metrics = {"return": sum(returns) / len(returns)}
    if successes:
        metrics["success"] = sum(successes) / len(successes)
    if distances:
        metrics["final_distance"] = sum(distances) / len(distances)
    return metrics


def reacher_evaluation_goals(poses: int = 1) -> dict[str, Tensor]:
    """The reacher's evaluation goals, ``{"train": [8 * poses, 2], "test": [12 * poses, 2]}``:
    each split's goals (``REACHER_TRAIN_GOALS``, ``REACHER_TEST_GOALS`` of
    :mod:`acsf_torchrl.envs`) tiled ``poses`` times, not interleaved.

    With one episode per goal (:func:`evaluate_reacher`), episode ``i`` is goal ``i % N`` from
    ``seed + i``: the first ``N`` episodes are the one-pose evaluation's, and more poses only
    add episodes after them.

    Examples:
        >>> goals = reacher_evaluation_goals(2)
        >>> {split: tuple(g.shape) for split, g in goals.items()}
        {'train': (16, 2), 'test': (24, 2)}
        >>> torch.equal(goals["test"][12:], goals["test"][:12])
        True
    """
    return {
        "train": envs.REACHER_TRAIN_GOALS.repeat(poses, 1),
        "test": envs.REACHER_TEST_GOALS.repeat(poses, 1),
    }


def evaluate_reacher(
    env: EnvBase, policy: TensorDictModuleBase, goals: Tensor, *, max_steps: int, seed: int
) -> dict[str, float]:
    """The reacher's evaluation of ``policy``: :func:`evaluate_episodes` with one episode per
    row of ``goals`` (``[N, 2]``; episode ``i`` after ``env.set_seed(seed + i)``), scored by
    the reacher's success rule and final distance
    (``reacher_rollout_success``, ``reacher_final_distance`` of :mod:`acsf_torchrl.envs`).

    Returns:
        ``{"return", "success", "final_distance"}``, means over the episodes.
    """
    return evaluate_episodes(
        env,
        policy,
        goals=goals,
        max_steps=max_steps,
        seed=seed,
        success_fn=envs.reacher_rollout_success,
        distance_fn=envs.reacher_final_distance,
    )
