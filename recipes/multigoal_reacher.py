"""Multi-goal reacher: ACSF (SF-SAC) vs goal-conditioned SAC, evaluated on seen and held-out goals.

    python recipes/multigoal_reacher.py                       # ACSF, hand-crafted features (eq. 8)
    python recipes/multigoal_reacher.py agent=both            # ACSF, then SAC, one plot
    python recipes/multigoal_reacher.py preset=paper          # Table 1's sizes
    python recipes/multigoal_reacher.py resume=true           # continue run_dir's last checkpoint

One visible loop: collect -> extend -> sample -> update -> log (-> evaluate, checkpoint).
Helpers live in ``utils.py`` beside this file; the config in ``multigoal_reacher.yaml``.
"""

from __future__ import annotations

import time
from pathlib import Path

import hydra
import numpy as np
import torch
import tqdm
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase
from torchrl.collectors import Collector
from torchrl.envs import Compose, RewardSum, TransformedEnv
from torchrl.objectives import SoftUpdate

from acsf_torchrl import keys
from acsf_torchrl.envs import (
    REACHER_TEST_GOALS,
    REACHER_TRAIN_GOALS,
    FeatureTransform,
    make_multigoal_reacher,
    reacher_episode_success,
)
from acsf_torchrl.modules import (
    REACHER_L2_DIM,
    FeatureNet,
    ReacherL2Features,
    ReacherL2TaskWeights,
    TaskWeightNet,
)
from acsf_torchrl.objectives import UpdateSchedule
from acsf_torchrl.utils import check_feature_dim, load_checkpoint

import utils

FEATURES = ("handcrafted", "learned", "phi_fixed_w_regressed", "w_fixed_phi_regressed")
OBS_DIM, GOAL_DIM = 8, 2


def make_features(cfg: DictConfig, device: torch.device):
    """phi for the env, w, whether w trains, phi trained online (or None), feature dim."""
    if cfg.features not in FEATURES:
        raise ValueError(f"unknown features {cfg.features!r}: expected one of {FEATURES}.")
    if cfg.features == "handcrafted":
        return ReacherL2Features(), ReacherL2TaskWeights(), False, None, REACHER_L2_DIM
    if cfg.features == "phi_fixed_w_regressed":
        w = TaskWeightNet(GOAL_DIM, REACHER_L2_DIM).to(device)
        return ReacherL2Features(), w, True, None, REACHER_L2_DIM
    if cfg.features == "w_fixed_phi_regressed":
        phi = FeatureNet(OBS_DIM, 2, REACHER_L2_DIM, num_cells=(256, 256)).to(device)
        return None, ReacherL2TaskWeights(), False, phi, REACHER_L2_DIM
    if cfg.features_checkpoint is None:
        raise ValueError(
            "features=learned needs features_checkpoint=<path from pretrain_features.py>."
        )
    ckpt = load_checkpoint(cfg.features_checkpoint)
    dim = ckpt["feature_dim"]
    check_feature_dim(ckpt, dim, source=str(cfg.features_checkpoint))
    phi = FeatureNet(OBS_DIM, 2, dim, **ckpt.get("phi_kwargs", {}))
    w = TaskWeightNet(GOAL_DIM, dim, **ckpt.get("w_kwargs", {}))
    phi.load_state_dict(ckpt["phi"])
    w.load_state_dict(ckpt["w"])
    return (
        phi.to(device).requires_grad_(False),
        w.to(device).requires_grad_(False),
        False,
        None,
        dim,
    )


def make_env(split: str, cfg: DictConfig, phi, *, seed: int, device: torch.device):
    env = make_multigoal_reacher(
        split,
        seed=seed,
        device=device,
        max_episode_steps=cfg.env.max_episode_steps,
        frame_skip=cfg.env.frame_skip,
    )
    transforms = [RewardSum()] + ([FeatureTransform(phi)] if phi is not None else [])
    return TransformedEnv(env, Compose(*transforms))


def final_distance(rollout: TensorDictBase) -> torch.Tensor:
    finger = rollout["next", keys.OBSERVATION][-1, -2:]
    return (finger - rollout["next", keys.GOAL][-1]).norm()


def train(cfg: DictConfig, agent: str, out: Path) -> None:
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed)
    device = utils.get_device(cfg.device)
    out.mkdir(parents=True, exist_ok=True)
    ckpt_dir = out / "checkpoint"
    found = utils.find_checkpoint(ckpt_dir)
    if found is not None and not cfg.resume:
        raise FileExistsError(
            f"{out} already holds a checkpoint: pass resume=true to continue it, or another run_dir."
        )
    if cfg.resume and found is None:
        raise FileNotFoundError(f"resume=true but {ckpt_dir} holds no checkpoint.")

    # --- features, envs, agent, loss, buffer, logger
    phi, task_weights, train_w, online_phi, feature_dim = make_features(cfg, device)
    env_phi = phi if agent == "acsf" else None
    train_env = make_env("train", cfg, env_phi, seed=cfg.seed, device=device)
    eval_envs = {
        split: make_multigoal_reacher(
            split,
            device=device,
            max_episode_steps=cfg.env.max_episode_steps,
            frame_skip=cfg.env.frame_skip,
        )
        for split in ("train", "test")
    }
    eval_goals = {"train": REACHER_TRAIN_GOALS, "test": REACHER_TEST_GOALS}
    agent_kwargs = {
        "observation_dim": OBS_DIM,
        "goal_dim": GOAL_DIM,
        "feature_dim": feature_dim,
        "train_task_weights": train_w,
        "num_cells": list(cfg.network.num_cells),
        "twin_rule": cfg.loss.twin_rule,
        "entropy_in": cfg.loss.entropy_in,
        "alpha_init": cfg.loss.alpha_init,
        "gamma": cfg.optim.gamma,
    }
    actor, loss_module, _ = utils.make_agent_and_loss(
        agent,
        action_spec=train_env.action_spec,
        task_weights=task_weights,
        device=device,
        **agent_kwargs,
    )
    target_updater = SoftUpdate(loss_module, tau=cfg.optim.tau)
    optimizer = torch.optim.Adam(loss_module.parameters(), lr=cfg.optim.lr)
    phi_optimizer = (
        torch.optim.Adam(online_phi.parameters(), lr=cfg.optim.lr) if online_phi else None
    )
    schedule = UpdateSchedule(
        actor_every=cfg.optim.actor_every, target_every=cfg.optim.target_every
    )
    replay_buffer = utils.make_replay_buffer(cfg.replay_buffer.size, cfg.optim.batch_size, device)
    config = OmegaConf.to_container(cfg, resolve=True)
    # what a checkpoint must agree on to be resumed (and what rebuilds the agent from it)
    sizes = {"agent": agent, "features": cfg.features, **agent_kwargs}

    frames, updates = 0, 0
    if found is not None:
        state = utils.load_run(found, replay_buffer)
        utils.check_compatible(state["sizes"], sizes, sizes)
        loss_module.load_state_dict(state["loss"])
        optimizer.load_state_dict(state["optimizer"])
        if online_phi is not None:
            online_phi.load_state_dict(state["phi"])
            phi_optimizer.load_state_dict(state["phi_optimizer"])
        frames, updates = state["frames"], state["updates"]
    logger = utils.make_logger(
        cfg.logger.backend,
        out,
        exp_name=f"{cfg.logger.exp_name}_{agent}",
        config=config,
        wandb=cfg.logger,
    )

    def update(batch: TensorDictBase, step: int) -> TensorDictBase:
        if online_phi is not None:  # Figure 2: w fixed, phi regressed on the reward, then used
            phi_optimizer.zero_grad(set_to_none=True)
            predicted = (
                online_phi(batch.copy())[keys.FEATURES]
                * task_weights(batch.copy())[keys.TASK_WEIGHTS]
            ).sum(-1, keepdim=True)
            ((predicted - batch[keys.NEXT_REWARD]) ** 2).mean().backward()
            phi_optimizer.step()
            with torch.no_grad():
                online_phi(batch)
        loss_td = loss_module(batch)
        optimizer.zero_grad(set_to_none=True)
        schedule.objective(loss_td, step).backward()
        optimizer.step()
        if schedule.update_target(step):
            target_updater.step()
        return loss_td.detach()

    def checkpoint() -> None:
        state = {
            "frames": frames,
            "updates": updates,
            "sizes": sizes,
            "features_checkpoint": cfg.features_checkpoint,
            "loss": loss_module.state_dict(),
            "optimizer": optimizer.state_dict(),
        }
        if online_phi is not None:
            state.update(phi=online_phi.state_dict(), phi_optimizer=phi_optimizer.state_dict())
        utils.save_run(ckpt_dir, state=state, replay_buffer=replay_buffer)

    def evaluate() -> dict[str, float]:
        metrics = {}
        for split, env in eval_envs.items():
            result = utils.evaluate_goals(
                env,
                actor,
                eval_goals[split],
                max_steps=cfg.env.max_episode_steps,
                seed=cfg.eval.seed,
                success_fn=lambda r: reacher_episode_success(r["next", keys.SUCCESS]),
                distance_fn=final_distance,
            )
            utils.append_csv(out / "eval.csv", {"frames": frames, "split": split, **result})
            metrics.update({f"eval/{split}/{k}": v for k, v in result.items()})
        log_metrics(metrics)
        return metrics

    def log_metrics(metrics: dict[str, float]) -> None:
        utils.log_metrics(logger, metrics, frames)

    # --- the loop: collect -> extend -> sample -> update -> log
    total = cfg.collector.total_frames
    collector = Collector(
        train_env,
        actor,
        frames_per_batch=cfg.collector.frames_per_batch,
        total_frames=max(total - frames, 0) or 1,
        init_random_frames=max(cfg.collector.init_random_frames - frames, 0),
        device=device,
        auto_register_policy_transforms=False,  # a feed-forward actor needs no InitTracker
    )
    pbar = tqdm.tqdm(total=total, initial=frames, desc=agent, unit="frames")
    last_eval = evaluate() if frames == 0 else {}
    start, start_frames = time.perf_counter(), frames
    for data in collector:
        if frames >= total:
            break
        replay_buffer.extend(data.reshape(-1))
        new_frames = data.numel()
        frames += new_frames
        if frames >= cfg.collector.init_random_frames:
            losses = []
            for _ in range(max(1, int(new_frames * cfg.optim.utd_ratio))):
                losses.append(update(replay_buffer.sample(), updates))
                updates += 1
            loss_td = torch.stack(losses).mean()
            log_metrics({f"train/{k}": v.item() for k, v in loss_td.items()})
        ended = data["next", keys.DONE].squeeze(-1)
        if ended.any():
            log_metrics(
                {"train/episode_return": data["next", "episode_reward"][ended].mean().item()}
            )
        if (
            frames // cfg.eval.every_frames > (frames - new_frames) // cfg.eval.every_frames
            or frames >= total
        ):
            last_eval = evaluate()
        if (
            frames // cfg.checkpoint.every_frames
            > (frames - new_frames) // cfg.checkpoint.every_frames
            or frames >= total
        ):
            checkpoint()
        fps = (frames - start_frames) / (time.perf_counter() - start)
        pbar.update(new_frames)
        pbar.set_postfix(
            fps=f"{fps:.0f}",
            eval_train=f"{last_eval.get('eval/train/return', float('nan')):.2f}",
            eval_test=f"{last_eval.get('eval/test/return', float('nan')):.2f}",
        )
        if cfg.stop_after_frames is not None and frames >= cfg.stop_after_frames:
            break  # as if interrupted: no final checkpoint
    pbar.close()
    collector.shutdown()


@hydra.main(version_base="1.3", config_path=".", config_name="multigoal_reacher")
def main(cfg: DictConfig) -> None:
    torch.set_num_threads(cfg.threads)
    run_dir = Path(cfg.run_dir)
    agents = list(utils.AGENTS) if cfg.agent == "both" else [cfg.agent]
    for agent in agents:
        train(cfg, agent, run_dir / agent)
    plot = utils.plot_learning_curves(run_dir, run_dir / "learning_curves.png")
    print(f"eval CSV, checkpoints and {plot} in {run_dir}")


if __name__ == "__main__":
    main()
