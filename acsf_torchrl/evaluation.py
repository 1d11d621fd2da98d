"""The evaluation protocol, the one home: seeded deterministic episodes, their mean metrics.

Episode ``i`` starts from ``env.set_seed(seed + i)``, so two policies (or two points of one
learning curve) evaluated with the same seed start from the same states and differ by their
actions only. The training recipes, the transfer recipes and
:func:`~acsf_torchrl.transfer.zero_shot_transfer` all evaluate with :func:`evaluate_episodes`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import Tensor
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from acsf_torchrl import keys

__all__ = ["evaluate_episodes"]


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
        env: the task's env.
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
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for i, start in enumerate(_episode_starts(goals, goal, num_episodes)):
            env.set_seed(seed + i)
            if start is None:
                start = env.reset()
            else:
                start = env.reset(start.clone().to(env.device), set_state=True)
            rollout = env.rollout(max_steps, policy, auto_reset=False, tensordict=start)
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
