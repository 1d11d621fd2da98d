"""Zero-shot transfer helpers: collect a new task's rewarded transitions, infer ``w``, evaluate.

The workflow for a new task (an env whose reward is the new task's)::

    features, rewards = collect_transitions(env, 100)            # e.g. a random policy
    metrics = zero_shot_transfer(gpi_policy, env, num_transitions=100)

The episodes are scored by :func:`acsf_torchrl.evaluation.evaluate_episodes` (re-exported
here). :class:`~acsf_torchrl.modules.FixedTaskWeights` (re-exported here) defines a task by its
weights alone, for a reward that is no goal (put it in a
:class:`~acsf_torchrl.envs.FeatureRewardTransform`).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torch import Tensor
from torchrl.envs import EnvBase

from acsf_torchrl import keys
from acsf_torchrl.evaluation import evaluate_episodes  # re-exported: it lived here first
from acsf_torchrl.modules import FixedTaskWeights  # re-exported: it lived here before modules
from acsf_torchrl.task_inference import infer_task_weights
from acsf_torchrl.transfer.gpi import GPIPolicy

__all__ = ["FixedTaskWeights", "collect_transitions", "evaluate_episodes", "zero_shot_transfer"]


@torch.no_grad()
def collect_transitions(
    env: EnvBase,
    num_transitions: int,
    *,
    policy: TensorDictModuleBase | None = None,
    features_key: NestedKey = keys.FEATURES,
    reward_key: NestedKey = keys.NEXT_REWARD,
) -> tuple[Tensor, Tensor]:
    """``num_transitions`` rewarded transitions of ``env``'s task: ``([N, D] features, [N] rewards)``.

    Runs ``policy`` (uniformly random actions when ``None``), resetting at episode ends.
    The env must attach features (a :class:`~acsf_torchrl.envs.FeatureTransform`) and
    hold one task: an env that draws a new goal at each reset mixes several ``w``.

    Examples:
        >>> from torchrl.envs import TransformedEnv
        >>> from acsf_torchrl.envs import FeatureTransform, make_multigoal_reacher
        >>> from acsf_torchrl.modules import ReacherL2Features
        >>> from acsf_torchrl.transfer import infer_task_weights
        >>> goal = torch.tensor([[0.1, 0.1]])
        >>> env = TransformedEnv(make_multigoal_reacher(goals=goal, seed=0, max_episode_steps=4),
        ...                      FeatureTransform(ReacherL2Features()))
        >>> phi, r = collect_transitions(env, 10)
        >>> phi.shape, r.shape
        (torch.Size([10, 4]), torch.Size([10]))
        >>> w, r2 = infer_task_weights(phi, r)  # eq. 8: w = (-||g||^2, 2 g, -1)
        >>> torch.allclose(w, torch.tensor([-0.02, 0.2, 0.2, -1.0]), atol=1e-3)
        True
    """
    if num_transitions < 1:
        raise ValueError(f"num_transitions must be >= 1, got {num_transitions}.")
    rollout = env.rollout(num_transitions, policy, break_when_any_done=False)
    rollout = rollout.reshape(-1)[:num_transitions]
    return rollout.get(features_key), rollout.get(reward_key).reshape(-1)


def zero_shot_transfer(
    policy: GPIPolicy,
    env: EnvBase,
    *,
    num_transitions: int,
    num_episodes: int,
    max_steps: int,
    seed: int,
    p: float = 2.0,
    l2: float = 0.0,
    exploration_policy: TensorDictModuleBase | None = None,
    reward_noise: float = 0.0,
    goal: Tensor | None = None,
    success_fn: Callable[[TensorDictBase], Tensor] | None = None,
) -> dict[str, float | Tensor]:
    """Infer the task's ``w`` from ``num_transitions`` of ``env`` (eq. 9), then act with GPI.

    Sets ``policy``'s task weights to the inferred ``w``. ``reward_noise`` adds Gaussian
    noise of that std to the observed rewards (the evaluation uses the env's reward).

    Returns:
        ``{"w", "r2", "return"[, "success"]}``: the inferred weights, the fit's R^2 on the
        transitions, and :func:`evaluate_episodes`'s metrics of the GPI policy.

    Examples:
        >>> from torchrl.envs import TransformedEnv
        >>> from acsf_torchrl.envs import FeatureTransform, make_multigoal_reacher
        >>> from acsf_torchrl.modules import ReacherL2Features, SuccessorFeatureNet, make_actor
        >>> from acsf_torchrl.transfer import TwinSuccessorFeatures
        >>> _ = torch.manual_seed(0)
        >>> one_goal = torch.tensor([[0.1, 0.1]])  # one task: every reset keeps this goal
        >>> env = TransformedEnv(make_multigoal_reacher(goals=one_goal, seed=0, max_episode_steps=5),
        ...                      FeatureTransform(ReacherL2Features()))
        >>> gpi = GPIPolicy(make_actor(8, 2, action_dim=2, num_cells=(8,)),
        ...                 TwinSuccessorFeatures(SuccessorFeatureNet(8, 2, 2, 4, num_cells=(8,))),
        ...                 torch.tensor([[0.1, 0.0]]), task_weights=torch.zeros(4), num_samples=2)
        >>> out = zero_shot_transfer(gpi, env, num_transitions=20, num_episodes=1, max_steps=5, seed=0)
        >>> round(out["r2"], 4), torch.equal(gpi.task_weights, out["w"])
        (1.0, True)
    """
    features, rewards = collect_transitions(env, num_transitions, policy=exploration_policy)
    if reward_noise > 0:
        rewards = rewards + reward_noise * torch.randn_like(rewards)
    w, r2 = infer_task_weights(features, rewards, p=p, l2=l2)
    policy.set_task_weights(w)
    metrics = evaluate_episodes(
        env,
        policy,
        num_episodes=num_episodes,
        max_steps=max_steps,
        seed=seed,
        goal=goal,
        success_fn=success_fn,
    )
    return {"w": w.detach().clone(), "r2": r2, **metrics}  # as inferred (raw features)
