"""Multi-goal reacher: ACSF (SF-SAC) vs goal-conditioned SAC, evaluated on seen and held-out goals.

    python recipes/multigoal_reacher.py                       # ACSF, hand-crafted features (eq. 8)
    python recipes/multigoal_reacher.py agent=both            # ACSF, then SAC, one plot
    python recipes/multigoal_reacher.py preset=paper          # Table 1's sizes
    python recipes/multigoal_reacher.py resume=true           # continue run_dir's last checkpoint

This file says what the reacher task is (:func:`reacher_setup`: features, envs, evaluation);
the loop that trains on it, collect -> extend -> sample -> update -> log (-> evaluate,
checkpoint), is :func:`acsf_torchrl.training.loop.train`, the one the Meta-World recipes run
with their own setup. Config: ``multigoal_reacher.yaml`` beside this file.
"""

from __future__ import annotations

from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig

from acsf_torchrl.envs import (
    REACHER_TRAIN_GOALS,
    make_multigoal_reacher,
    reacher_annulus_goals,
    reacher_goal_reward,
)
from acsf_torchrl.evaluation import evaluate_reacher, reacher_evaluation_goals
from acsf_torchrl.modules import (
    REACHER_L2_DIM,
    FeatureNet,
    ReacherL2Features,
    ReacherL2TaskWeights,
    TaskWeightNet,
)
from acsf_torchrl.training.agent import TaskSetup
from acsf_torchrl.training.features import (
    load_features,
    online_features,
    pretrain_features,
    residual_features,
)
from acsf_torchrl.training.loop import run

FEATURES = ("handcrafted", "learned", "phi_fixed_w_regressed", "w_fixed_phi_regressed")
OBS_DIM, GOAL_DIM, ACTION_DIM = 8, 2, 2


def reacher_setup(cfg: DictConfig, device: torch.device) -> TaskSetup:
    """Features (Figure 2's variants included), envs and evaluation of the multi-goal reacher."""
    if cfg.features not in FEATURES:
        raise ValueError(f"unknown features {cfg.features!r}: expected one of {FEATURES}.")
    phi, w, train_w, online_phi, dim = (
        ReacherL2Features(),
        ReacherL2TaskWeights(),
        False,
        None,
        REACHER_L2_DIM,
    )
    if cfg.features == "phi_fixed_w_regressed":
        w, train_w = TaskWeightNet(GOAL_DIM, dim).to(device), True
    elif cfg.features == "w_fixed_phi_regressed":
        phi, online_phi = None, FeatureNet(OBS_DIM, ACTION_DIM, dim).to(device)
    elif cfg.features == "learned":
        path = cfg.features_checkpoint or pretrain_features(
            Path(cfg.run_dir) / "features.pt",
            script=Path(__file__).with_name("pretrain_features.py"),
            env_name="reacher",
            feature_dim=cfg.feature_dim,
            seed=cfg.seed,
            overrides=cfg.pretrain,
        )
        phi, w, dim = load_features(path, cfg.feature_dim, device)
        phi, w, dim = residual_features(cfg, phi, w, dim)
        phi, online_phi = online_features(cfg, phi)

    def make_env(split: str, seed: int | None, num_envs: int | None = None, on=device):
        return make_multigoal_reacher(
            split,
            seed=seed,
            num_envs=num_envs,
            device=on,
            max_episode_steps=cfg.env.max_episode_steps,
            frame_skip=cfg.env.frame_skip,
        )

    # eval.episodes_per_goal start poses per goal (checked by validate_config)
    eval_goals = reacher_evaluation_goals(cfg.eval.get("episodes_per_goal", 1))
    # eval.batched: all of a split's episodes in one batched env, from the same seeded starts
    batched = cfg.eval.get("batched", False)
    eval_envs = {
        split: make_env(split, None, len(goals) if batched else None)
        for split, goals in eval_goals.items()
    }

    def evaluate(actor) -> dict[str, dict[str, float]]:
        steps, seed = cfg.env.max_episode_steps, cfg.eval.seed
        return {
            split: evaluate_reacher(env, actor, eval_goals[split], max_steps=steps, seed=seed)
            for split, env in eval_envs.items()
        }

    return TaskSetup(
        observation_dim=OBS_DIM,
        goal_dim=GOAL_DIM,
        goal_offset=(OBS_DIM - GOAL_DIM, OBS_DIM),  # the finger's xy ends the observation
        feature_dim=dim,
        phi=phi,
        task_weights=w,
        train_task_weights=train_w,
        online_phi=online_phi,
        # on CPU: the collector moves its data to the actor's device
        make_train_env=lambda: make_env("train", cfg.seed, cfg.env.num_envs, on="cpu"),
        evaluate=evaluate,
        train_goals=REACHER_TRAIN_GOALS,
        goal_space=lambda n, seed: reacher_annulus_goals(n, seed=seed),
        goal_reward=reacher_goal_reward,
    )


@hydra.main(version_base="1.3", config_path=".", config_name="multigoal_reacher")
def main(cfg: DictConfig) -> None:
    run(cfg, reacher_setup)


if __name__ == "__main__":
    main()
