"""Goal relabelling of replay batches: which goals, for which agent, through which TorchRL part.

``replay_buffer.relabel_goals`` is the fraction of each batch given another goal,
``replay_buffer.relabel_from`` (:data:`RELABEL_SOURCES`) where the goals come from:

- ``train_goals`` / ``goal_space``: goals of a fixed set (:class:`~acsf_torchrl.envs.GoalRelabel`,
  a transform on the samples). ACSF only: successor features make it exact without the
  reward (``phi`` does not read the goal, the loss recomputes ``w(g')``), while SAC's stored
  reward belongs to the goal it was collected for.
- ``future`` / ``episode`` / ``final`` / ``random`` (:data:`HINDSIGHT_STRATEGIES`): goals the
  agent reached (Hindsight Experience Replay, Andrychowicz et al. 2017, TorchRL's
  :class:`~torchrl.data.HERReplayBuffer` and its strategy names): a later step of the same
  episode, any step of it, its last step, or any stored step. The reward is recomputed for
  the new goal by the env family's ``goal_reward``, so both agents can relabel. Goals the
  agent reached lie where its data is; goals drawn over the goal space mostly do not, and
  their successor features are bootstrapped from actions no data corrects.

The reached goal of a step is the observation's entries the goal is for
(``TaskSetup.goal_offset``), written into every stored transition as ``"achieved_goal"``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.envs.transforms import UnaryTransform

from acsf_torchrl import keys
from acsf_torchrl.envs.transforms import GoalRelabel

__all__ = [
    "ACHIEVED_GOAL",
    "HINDSIGHT_STRATEGIES",
    "RELABEL_SOURCES",
    "Hindsight",
    "relabel_goal_set",
    "relabelling",
]

# TorchRL's HindsightStrategy values, the goals an HERReplayBuffer relabels with
HINDSIGHT_STRATEGIES = ("future", "episode", "final", "random")
# where goal relabelling draws its goals: a fixed set, or goals the agent reached
RELABEL_SOURCES = ("train_goals", "goal_space", *HINDSIGHT_STRATEGIES)
# the stored key of the goal a step reached
ACHIEVED_GOAL = "achieved_goal"


@dataclasses.dataclass(frozen=True)
class Hindsight:
    """What :func:`~acsf_torchrl.training.agent.make_replay_buffer` needs for an HER buffer.

    Attributes:
        reward_fn: the reward of a transition for the goal it carries (``[*B, 1]``).
        achieved: ``(start, stop)``, the observation's entries that are the goal it reached.
        fraction: TorchRL's ``her_ratio``, in ``[0, 1]``.
        strategy: one of :data:`HINDSIGHT_STRATEGIES`.
    """

    reward_fn: Callable[[TensorDictBase], torch.Tensor]
    achieved: tuple[int, int]
    fraction: float
    strategy: str = "future"

    def achieved_goal_transform(self, observation_key: Any = keys.OBSERVATION) -> UnaryTransform:
        """A replay-buffer transform that writes ``"achieved_goal"`` into what is extended
        (its inverse: TorchRL runs it on ``extend``); samples pass unchanged."""
        start, stop = self.achieved
        return UnaryTransform(
            in_keys=[],
            out_keys=[],
            in_keys_inv=[ACHIEVED_GOAL],
            out_keys_inv=[observation_key],
            fn=lambda value: value,
            inv_fn=lambda observation: observation[..., start:stop],
        )

    def buffer_options(self) -> dict[str, Any]:
        """``HERReplayBuffer``'s keyword arguments, the transform aside."""
        return {
            "reward_fn": self.reward_fn,
            "her_ratio": self.fraction,
            "strategy": self.strategy,
            "goal_key": keys.GOAL,
            "achieved_goal_key": ACHIEVED_GOAL,
        }


def relabel_goal_set(setup: Any, source: str, *, seed: int, n: int = 4096) -> torch.Tensor:
    """The goals a fixed-set relabelling draws from: ``setup.train_goals``, or ``n`` of
    ``setup.goal_space``.

    ``source`` is ``"train_goals"`` or ``"goal_space"``; ``seed`` seeds the goal-space draw
    (its own generator: the run's random streams are untouched).
    """
    fixed = tuple(s for s in RELABEL_SOURCES if s not in HINDSIGHT_STRATEGIES)
    if source not in fixed:
        raise ValueError(f"replay_buffer.relabel_from={source!r}: expected one of {fixed}.")
    goals = setup.train_goals
    if source == "goal_space":
        goals = None if setup.goal_space is None else setup.goal_space(n, seed)
    if goals is None:
        raise ValueError(
            f"replay_buffer.relabel_from={source!r}, but this env family gives no such goals to "
            "relabel with: set replay_buffer.relabel_goals=0 or another relabel_from."
        )
    return goals


def relabelling(
    setup: Any, agent: str, fraction: float, source: str, *, seed: int
) -> tuple[float, GoalRelabel | None, Hindsight | None]:
    """The relabelling a run does: ``(fraction, sample transform, hindsight)``.

    The fraction is 0 for SAC with a fixed goal set (it cannot relabel those: see the module
    docstring), and then neither part is built; a hindsight source needs the family's
    ``goal_reward`` and ``goal_offset``.

    Examples:
        >>> from types import SimpleNamespace
        >>> setup = SimpleNamespace(train_goals=torch.zeros(3, 2), goal_reward=None, goal_offset=None)
        >>> fraction, transform, hindsight = relabelling(setup, "sac", 0.5, "train_goals", seed=0)
        >>> fraction, transform, hindsight
        (0.0, None, None)
        >>> type(relabelling(setup, "acsf", 0.5, "train_goals", seed=0)[1]).__name__
        'GoalRelabel'
    """
    if source not in RELABEL_SOURCES:
        raise ValueError(
            f"replay_buffer.relabel_from={source!r}: expected one of {RELABEL_SOURCES}."
        )
    hindsight = source in HINDSIGHT_STRATEGIES
    if not fraction or (agent != "acsf" and not hindsight):
        return 0.0, None, None
    if not hindsight:
        goals = relabel_goal_set(setup, source, seed=seed)
        return fraction, GoalRelabel(goals, fraction=fraction), None
    if setup.goal_reward is None or setup.goal_offset is None:
        raise ValueError(
            f"replay_buffer.relabel_from={source!r} relabels with goals the agent reached and "
            "recomputes their reward: this env family gives no goal_reward and goal_offset. "
            f"Expected relabel_from in {RELABEL_SOURCES[:2]} or replay_buffer.relabel_goals=0."
        )
    return fraction, None, Hindsight(setup.goal_reward, tuple(setup.goal_offset), fraction, source)
