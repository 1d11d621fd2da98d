"""Meta-World reach + door-close, trained jointly: ACSF vs goal-conditioned SAC, success per task.

    python recipes/metaworld_multitask.py                         # ACSF, both tasks jointly
    python recipes/metaworld_multitask.py agent=both              # ACSF then SAC, one plot
    python recipes/metaworld_multitask.py env.tasks=[door-close-v3]  # one task alone
    python recipes/metaworld_multitask.py features=learned features_checkpoint=<phi/w .pt> feature_dim=16

The training loop is the reacher recipe's (:func:`multigoal_reacher.train`); this file only
says what Meta-World's envs, features and evaluation are.
"""

from __future__ import annotations

from pathlib import Path

import hydra
import torch
from multigoal_reacher import run
from omegaconf import DictConfig
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn

from acsf_torchrl import keys
from acsf_torchrl.envs import METAWORLD_GOAL_DIM, make_metaworld

import utils

FEATURES = ("reward", "learned")


class _Constant(nn.Module):
    def forward(self, goal: torch.Tensor) -> torch.Tensor:
        return torch.ones_like(goal[..., :1])


class _Identity(nn.Module):
    def forward(self, reward: torch.Tensor) -> torch.Tensor:
        return reward


def metaworld_setup(cfg: DictConfig, device: torch.device) -> utils.TaskSetup:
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
        w, dim = TensorDictModule(_Constant(), in_keys=[keys.GOAL], out_keys=[keys.TASK_WEIGHTS]), 1
    else:
        path = cfg.features_checkpoint or utils.pretrain_features(
            Path(cfg.run_dir) / "features.pt",
            env_name="metaworld",
            feature_dim=cfg.feature_dim,
            seed=cfg.seed,
            overrides={"env": {"metaworld_tasks": list(tasks)}, **cfg.pretrain},
        )
        phi, w, dim = utils.load_features(path, cfg.feature_dim, device)

    def make_env(seed: int | None, task: str | None = None):
        return make_metaworld(
            tasks, task=task, seed=seed, device=device, max_episode_steps=cfg.env.max_episode_steps
        )

    eval_env = make_env(None)

    @torch.no_grad()
    def evaluate(actor) -> dict[str, dict[str, float]]:
        results = {}
        for task_id, name in enumerate(tasks):
            goals = [
                TensorDict({keys.TASK_ID: torch.tensor([task_id])})
            ] * cfg.eval.episodes_per_task
            results[name] = utils.evaluate_goals(
                eval_env,
                actor,
                goals,
                max_steps=cfg.env.max_episode_steps,
                seed=cfg.eval.seed,
                # Meta-World's convention: an episode succeeds if the task is solved at any step
                success_fn=lambda r: r["next", keys.SUCCESS].any(),
            )
        return results

    return utils.TaskSetup(
        observation_dim=eval_env.observation_spec[keys.OBSERVATION].shape[-1],
        goal_dim=goal_dim,
        feature_dim=dim,
        make_train_env=lambda: make_env(cfg.seed),
        evaluate=evaluate,
        phi=phi,
        task_weights=w,
    )


@hydra.main(version_base="1.3", config_path=".", config_name="metaworld_multitask")
def main(cfg: DictConfig) -> None:
    run(cfg, metaworld_setup)


if __name__ == "__main__":
    main()
