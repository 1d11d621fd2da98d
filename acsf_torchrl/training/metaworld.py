"""The Meta-World task setup shared by ``recipes/metaworld_multitask.py`` and ``recipes/transfer_metaworld.py``.

:func:`metaworld_setup` says what the training loop (:mod:`acsf_torchrl.training.loop`) needs of
Meta-World's tasks ``env.tasks`` trained jointly: phi / w (``features=reward``: phi = r,
w = 1; ``features=learned``: a pretrained eq. 11 decomposition), the envs, and one success
rate per task. The transfer recipe reuses it with a new task in one slot.
"""

from __future__ import annotations

from pathlib import Path

import torch
from omegaconf import DictConfig
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn

from acsf_torchrl import keys
from acsf_torchrl.envs import METAWORLD_GOAL_DIM, make_metaworld
from acsf_torchrl.evaluation import evaluate_episodes
from acsf_torchrl.modules import FixedTaskWeights
from acsf_torchrl.training.agent import TaskSetup
from acsf_torchrl.training.features import (
    load_features,
    online_features,
    pretrain_features,
    residual_features,
)

__all__ = ["FEATURES", "metaworld_setup"]

FEATURES = ("reward", "learned")


class _Identity(nn.Module):
    def forward(self, reward: torch.Tensor) -> torch.Tensor:
        return reward


def metaworld_setup(cfg: DictConfig, device: torch.device, *, recipes: Path) -> TaskSetup:
    """Features, envs and per-task evaluation of the Meta-World tasks ``env.tasks``, trained jointly.

    ``recipes`` is the folder of the recipes, whose ``pretrain_features.py`` pretrains phi / w
    for ``features=learned`` without a ``features_checkpoint``.
    """
    if cfg.features not in FEATURES:
        raise ValueError(
            f"unknown features {cfg.features!r} for Meta-World: expected one of {FEATURES}."
        )
    tasks = tuple(cfg.env.tasks)
    goal_dim = len(tasks) + METAWORLD_GOAL_DIM
    if cfg.features == "reward":
        # phi(s, a, s') = r, w = 1: the ACSF machinery on a 1-D reward "feature"
        phi = TensorDictModule(_Identity(), in_keys=[keys.NEXT_REWARD], out_keys=[keys.FEATURES])
        phi.feature_dim = 1
        w, dim = FixedTaskWeights([1.0], anchor_key=keys.GOAL), 1
    else:
        path = cfg.features_checkpoint or pretrain_features(
            Path(cfg.run_dir) / "features.pt",
            script=Path(recipes) / "pretrain_features.py",
            env_name="metaworld",
            feature_dim=cfg.feature_dim,
            seed=cfg.seed,
            overrides={"env": {"metaworld_tasks": list(tasks)}, **cfg.pretrain},
        )
        phi, w, dim = load_features(path, cfg.feature_dim, device)
        phi, w, dim = residual_features(cfg, phi, w, dim)
    phi, online_phi = online_features(cfg, phi)

    def make_env(seed: int | None, on: torch.device | str = device):
        return make_metaworld(
            tasks, seed=seed, device=on, max_episode_steps=cfg.env.max_episode_steps
        )

    eval_env = make_env(None)

    @torch.no_grad()
    def evaluate(actor) -> dict[str, dict[str, float]]:
        results = {}
        for task_id, name in enumerate(tasks):
            goals = [
                TensorDict({keys.TASK_ID: torch.tensor([task_id])})
            ] * cfg.eval.episodes_per_task
            results[name] = evaluate_episodes(
                eval_env,
                actor,
                goals=goals,
                max_steps=cfg.env.max_episode_steps,
                seed=cfg.eval.seed,
                # Meta-World's convention: an episode succeeds if the task is solved at any step
                success_fn=lambda r: r["next", keys.SUCCESS].any(),
            )
        return results

    return TaskSetup(
        observation_dim=eval_env.observation_spec[keys.OBSERVATION].shape[-1],
        goal_dim=goal_dim,
        feature_dim=dim,
        make_train_env=lambda: make_env(cfg.seed, on="cpu"),  # the collector moves its data
        evaluate=evaluate,
        phi=phi,
        task_weights=w,
        online_phi=online_phi,
    )
