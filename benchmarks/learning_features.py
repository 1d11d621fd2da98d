"""The learning benchmark's pretrainings of learned features: ``pretrain_features.py``
overrides and ``D`` per feature family (``learning_plan.FEATURES`` / ``FEATURE_DIM``)."""

from __future__ import annotations


def _pretraining(env: str, dim: int, episodes: int, steps: int) -> tuple[str, ...]:
    sizes = (f"data.episodes_per_task={episodes}", f"optim.steps={steps}")
    return (f"env.name={env}", f"model.feature_dim={dim}", *sizes)


# pretrain_features.py overrides per feature family (joint decomposition, eq. 11, seed 0);
# Meta-World uses D = 16 (the recipe docstring's example). "reacher" and "metaworld" are the
# small pretrainings the paper-critic runs used; "reacher_large" (2.5x the data, 2x the steps,
# D = 8) fits the reward on the agents' own replay far better (learning.md)
FEATURES = {
    "reacher": ("env.name=reacher", "model.feature_dim=4"),
    "reacher_large": _pretraining("reacher", 8, 50, 10000),
    "metaworld": _pretraining("metaworld", 16, 20, 5000),
    # the pretraining recipe's defaults (what fixed the reacher's learned features)
    "metaworld_large": _pretraining("metaworld", 16, 50, 10000),
}
# diagnostics of the Meta-World reward fit (reward_fit.md), not used by a run yet: 40 goals per
# task instead of 4; the same with noisier, longer episodes (half expert, half random)
_MW_GOALS = ("env.metaworld_train_seeds=[" + ",".join(map(str, range(40))) + "]",)
FEATURES["metaworld_goals"] = (
    "env.name=metaworld",
    "model.feature_dim=16",
    *_MW_GOALS,
    "data.episodes_per_task=10",
    "optim.steps=10000",
)
FEATURES["metaworld_noisy"] = (
    *FEATURES["metaworld_goals"],
    "data.expert_noise=0.3",
    "data.action_noise=0.3",
    "data.expert_share=0.5",
    "env.max_episode_steps=150",
)
FEATURE_DIM = {"reacher": 4, "reacher_large": 8} | dict.fromkeys(
    ("metaworld", "metaworld_large", "metaworld_goals", "metaworld_noisy"), 16
)
