"""Tensordict key names used across acsf_torchrl, spelled once.

Every component takes overrides for these (``set_keys`` on losses, ``*_key``
arguments on modules and transforms); these are only the defaults:

| key                        | meaning                                                     | shape         |
|----------------------------|-------------------------------------------------------------|---------------|
| ``"observation"``          | state for the dynamics (no goal in it)                      | ``[*B, obs]`` |
| ``"goal"``                 | task description: a goal position and / or task one-hot     | ``[*B, g]``   |
| ``"action"``               | action                                                      | ``[*B, act]`` |
| ``("next", "reward")``     | true reward (kept for evaluation and regression)            | ``[*B, 1]``   |
| ``("next", "features")``   | ``phi(s, a, s')``, attached by a transform or a module      | ``[*B, D]``   |
| ``"task_weights"``         | ``w(goal)``                                                 | ``[*B, D]``   |
| ``"successor_features"``   | ``psi(s, a, goal)``; ``[n, *B, D]`` in the loss (n critics) | ``[*B, D]``   |
| ``("next", "terminated")`` | bootstrapping stops on termination only, never truncation   | ``[*B, 1]``   |

Examples:
    >>> from acsf_torchrl import keys
    >>> keys.FEATURES
    ('next', 'features')
    >>> keys.NEXT_OBSERVATION
    ('next', 'observation')
"""

from __future__ import annotations

OBSERVATION = "observation"
GOAL = "goal"
ACTION = "action"
REWARD = "reward"
DONE = "done"
TERMINATED = "terminated"
TRUNCATED = "truncated"
SUCCESS = "success"
TASK_ID = "task_id"
FEATURES_LEAF = "features"
FEATURES = ("next", FEATURES_LEAF)
TASK_WEIGHTS = "task_weights"
SUCCESSOR_FEATURES = "successor_features"
NEXT_OBSERVATION = ("next", OBSERVATION)
NEXT_REWARD = ("next", REWARD)
NEXT_TERMINATED = ("next", TERMINATED)
SAMPLE_LOG_PROB = "action_log_prob"
PRIORITY = "td_error"
PRIORITY_WEIGHT = "priority_weight"
# Offline reward-decomposition data (acsf_torchrl.data) and reward models.
TASK_INDEX = "task_index"
EPISODE = "episode"
EXPERT = "expert"
PREDICTED_REWARD = ("next", "predicted_reward")

__all__ = [
    "ACTION",
    "DONE",
    "EPISODE",
    "EXPERT",
    "FEATURES",
    "FEATURES_LEAF",
    "GOAL",
    "NEXT_OBSERVATION",
    "NEXT_REWARD",
    "NEXT_TERMINATED",
    "OBSERVATION",
    "PREDICTED_REWARD",
    "PRIORITY",
    "PRIORITY_WEIGHT",
    "REWARD",
    "SAMPLE_LOG_PROB",
    "SUCCESS",
    "SUCCESSOR_FEATURES",
    "TASK_ID",
    "TASK_INDEX",
    "TASK_WEIGHTS",
    "TERMINATED",
    "TRUNCATED",
]
