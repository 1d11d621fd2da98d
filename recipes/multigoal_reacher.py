"""Multi-goal reacher: ACSF (SF-SAC) vs goal-conditioned SAC, evaluated on seen and held-out goals.

    python recipes/multigoal_reacher.py                       # ACSF, hand-crafted features (eq. 8)
    python recipes/multigoal_reacher.py agent=both            # ACSF, then SAC, one plot
    python recipes/multigoal_reacher.py preset=paper          # Table 1's sizes
    python recipes/multigoal_reacher.py resume=true           # continue run_dir's last checkpoint

One visible loop in :func:`train`: collect -> extend -> sample -> update -> log (-> evaluate,
checkpoint). :func:`train` takes a :class:`utils.TaskSetup`, so the Meta-World recipe
reuses it with its own envs and evaluation. Config: ``multigoal_reacher.yaml`` beside this file.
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
    GoalRelabel,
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

import utils

FEATURES = ("handcrafted", "learned", "phi_fixed_w_regressed", "w_fixed_phi_regressed")
OBS_DIM, GOAL_DIM, ACTION_DIM = 8, 2, 2


def reacher_setup(cfg: DictConfig, device: torch.device) -> utils.TaskSetup:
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
        path = cfg.features_checkpoint or utils.pretrain_features(
            Path(cfg.run_dir) / "features.pt",
            env_name="reacher",
            feature_dim=cfg.feature_dim,
            seed=cfg.seed,
            overrides=cfg.pretrain,
        )
        phi, w, dim = utils.load_features(path, cfg.feature_dim, device)

    def make_env(split: str, seed: int | None, num_envs: int | None = None):
        return make_multigoal_reacher(
            split,
            seed=seed,
            num_envs=num_envs,
            device=device,
            max_episode_steps=cfg.env.max_episode_steps,
            frame_skip=cfg.env.frame_skip,
        )

    eval_envs = {split: make_env(split, None) for split in ("train", "test")}
    eval_goals = {"train": REACHER_TRAIN_GOALS, "test": REACHER_TEST_GOALS}

    def evaluate(actor) -> dict[str, dict[str, float]]:
        return {
            split: utils.evaluate_goals(
                env,
                actor,
                eval_goals[split],
                max_steps=cfg.env.max_episode_steps,
                seed=cfg.eval.seed,
                success_fn=lambda r: reacher_episode_success(r["next", keys.SUCCESS]),
                distance_fn=final_distance,
            )
            for split, env in eval_envs.items()
        }

    return utils.TaskSetup(
        observation_dim=OBS_DIM,
        goal_dim=GOAL_DIM,
        feature_dim=dim,
        make_train_env=lambda: make_env("train", cfg.seed, cfg.env.num_envs),
        evaluate=evaluate,
        phi=phi,
        task_weights=w,
        train_task_weights=train_w,
        online_phi=online_phi,
        train_goals=REACHER_TRAIN_GOALS,
    )


def final_distance(rollout: TensorDictBase) -> torch.Tensor:
    finger = rollout["next", keys.OBSERVATION][-1, -2:]
    return (finger - rollout["next", keys.GOAL][-1]).norm()


# settings that change what a run does: a resume must not change them (checkpoint "settings")
RUN_SETTINGS = (
    "seed",
    "features_checkpoint",
    "env.max_episode_steps",
    "env.frame_skip",
    "env.num_envs",
    "env.tasks",
    "collector.frames_per_batch",
    "collector.init_random_frames",
    "replay_buffer.size",
    "optim.batch_size",
    "optim.lr",
    "optim.tau",
    "optim.utd_ratio",
    "optim.actor_every",
    "optim.target_every",
    "optim.max_grad_norm",
)


def train(
    cfg: DictConfig,
    agent: str,
    out: Path,
    setup: utils.TaskSetup,
    *,
    start_if_missing: bool = False,
    record: DictConfig | None = None,
) -> None:
    """Trains ``agent`` ("acsf" or "sac") on ``setup``; writes eval.csv, logs and checkpoints in ``out``.

    ``cfg.resume`` continues ``out``'s checkpoint, records cut back to its frame count; with
    ``start_if_missing`` an agent without a checkpoint starts fresh instead (``agent=both``
    interrupted before its second agent's first checkpoint). Once the checks pass, ``record``
    (default ``cfg``) is written as the run's config.
    """
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed)
    device = utils.get_device(cfg.device)
    ckpt_dir = out / "checkpoint"
    found = utils.find_checkpoint(ckpt_dir)
    if found is not None and not cfg.resume:
        raise FileExistsError(
            f"{out} already holds a checkpoint: pass resume=true to continue it, or another run_dir."
        )
    if cfg.resume and found is None and not start_if_missing:
        raise FileNotFoundError(f"resume=true but {ckpt_dir} holds no checkpoint.")
    out.mkdir(parents=True, exist_ok=True)

    # --- features (standardised for ACSF unless feature_scaling.method=none)
    phi, task_weights, feature_dim = setup.phi, setup.task_weights, setup.feature_dim
    scaler = None
    if agent == "acsf":
        scaler = utils.feature_scaler(
            cfg.feature_scaling.method,
            setup,
            frames=cfg.feature_scaling.frames,
            seed=cfg.seed,
            checkpoint=found,
        )
    if scaler is not None:
        phi, task_weights = scaler.features(phi), scaler.task_weights(task_weights)
        feature_dim = scaler.feature_dim

    # --- env (phi attached at every step for ACSF), agent, loss, optimiser, buffer, logger
    env = setup.make_train_env()
    transforms = [RewardSum()]
    if agent == "acsf" and phi is not None:
        transforms.append(FeatureTransform(phi))
    train_env = TransformedEnv(env, Compose(*transforms))
    agent_kwargs = {
        "observation_dim": setup.observation_dim,
        "goal_dim": setup.goal_dim,
        "feature_dim": feature_dim,
        "train_task_weights": setup.train_task_weights,
        "num_cells": list(cfg.network.num_cells),
        "activation": cfg.network.activation,
        "critic_activation": cfg.network.critic_activation or cfg.network.activation,
        "twin_rule": cfg.loss.twin_rule,
        "entropy_in": cfg.loss.entropy_in,
        "psi_loss": cfg.loss.psi_loss,
        "layer_norm": cfg.network.layer_norm,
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
    # the compiled wrapper shares loss_module's parameters; checkpoints keep using loss_module
    loss_fn = (
        torch.compile(loss_module, mode=cfg.compile.compile_mode, backend=cfg.compile.backend)
        if cfg.compile.compile
        else loss_module
    )
    target_updater = SoftUpdate(loss_module, tau=cfg.optim.tau)
    optimizer = torch.optim.Adam(loss_module.parameters(), lr=cfg.optim.lr)
    online_phi = setup.online_phi if agent == "acsf" else None
    phi_optimizer = (
        torch.optim.Adam(online_phi.parameters(), lr=cfg.optim.lr) if online_phi else None
    )
    schedule = UpdateSchedule(
        actor_every=cfg.optim.actor_every, target_every=cfg.optim.target_every
    )
    # goal relabelling (ACSF only: SAC's stored reward belongs to the goal it was collected for)
    relabel = float(cfg.replay_buffer.relabel_goals) if agent == "acsf" else 0.0
    if relabel and setup.train_goals is None:
        raise ValueError(
            f"replay_buffer.relabel_goals={relabel} but this env family gives no train goals to "
            "relabel with: set replay_buffer.relabel_goals=0."
        )
    replay_buffer = utils.make_replay_buffer(
        cfg.replay_buffer.size,
        cfg.optim.batch_size,
        device,
        transform=GoalRelabel(setup.train_goals, fraction=relabel) if relabel else None,
    )
    # what a checkpoint must agree on to be resumed, and what rebuilds the agent from it
    scaling = cfg.feature_scaling.method if agent == "acsf" else "none"
    sizes = {
        "agent": agent,
        "features": cfg.features,
        "feature_scaling": scaling,
        "relabel_goals": relabel,
        **agent_kwargs,
    }

    settings = {name: utils.config_value(cfg, name) for name in RUN_SETTINGS}
    allowed = list(cfg.resume_allow or [])
    if unknown := sorted(set(allowed) - set(RUN_SETTINGS)):
        raise ValueError(f"resume_allow names {unknown}: expected names in {list(RUN_SETTINGS)}.")
    setting_changes = []  # what resumes changed, with resume_allow: part of the run's record
    base_env = train_env.base_env  # its goal / pose RNG is saved when it offers one

    frames, updates = 0, 0
    if found is not None:
        saved = utils.load_state(found)
        utils.check_compatible(utils.checkpoint_sizes(saved), sizes, sizes)
        if "settings" in saved:  # absent from checkpoints written before they were saved
            fixed = [name for name in settings if name not in allowed]
            utils.check_compatible(saved["settings"], settings, fixed)
            setting_changes = list(saved.get("setting_changes", []))
            changed = {n: [saved["settings"].get(n), settings[n]] for n in allowed}
            changed = {n: v for n, v in changed.items() if v[0] != v[1]}
            if changed:
                setting_changes.append({"frames": saved["frames"], "changed": changed})
                print(f"{out}: resumed at {saved['frames']} frames with changed {changed}")
        state = utils.load_run(found, replay_buffer)
        loss_module.load_state_dict(state["loss"])
        optimizer.load_state_dict(state["optimizer"])
        if online_phi is not None:
            online_phi.load_state_dict(state["phi"])
            phi_optimizer.load_state_dict(state["phi_optimizer"])
        if "env_rng" in state and hasattr(base_env, "set_rng_state"):
            base_env.set_rng_state(state["env_rng"])
        frames, updates = state["frames"], state["updates"]
    # records past the checkpoint (or of a run that never wrote one) would repeat
    utils.cut_records(out, frames if found is not None else None)
    utils.write_run_record(cfg if record is None else record)
    if frames >= cfg.collector.total_frames:
        print(f"{out}: already trained for {frames} frames")
        return
    config = OmegaConf.to_container(cfg, resolve=True)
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
            features = online_phi(batch.copy())[keys.FEATURES]
            weights = setup.task_weights(batch.copy())[keys.TASK_WEIGHTS]
            predicted = (features * weights).sum(-1, keepdim=True)
            phi_loss = ((predicted - batch[keys.NEXT_REWARD]) ** 2).mean()
            phi_loss.backward()
            utils.check_update({"loss_phi": phi_loss}, online_phi, step=step)
            phi_optimizer.step()
            with torch.no_grad():
                online_phi(batch)
        loss_td = loss_fn(batch)
        optimizer.zero_grad(set_to_none=True)
        schedule.objective(loss_td, step).backward()
        utils.check_update(loss_td, loss_module, step=step)
        if cfg.optim.max_grad_norm is not None:
            torch.nn.utils.clip_grad_norm_(loss_module.parameters(), cfg.optim.max_grad_norm)
        optimizer.step()
        if schedule.update_target(step):
            target_updater.step()
        return loss_td.detach()

    def evaluate() -> dict[str, float]:
        metrics = {}
        for split, result in setup.evaluate(actor).items():
            utils.append_csv(out / "eval.csv", {"frames": frames, "split": split, **result})
            metrics.update({f"eval/{split}/{k}": v for k, v in result.items()})
        utils.log_metrics(logger, metrics, frames)
        return metrics

    def checkpoint() -> None:
        # a non-finite network is never written over the last good checkpoint
        check_finite_state = [*loss_module.state_dict().items()]
        if online_phi is not None:
            check_finite_state += online_phi.state_dict().items()
        utils.check_finite(
            check_finite_state,
            what="parameters",
            where=f"after {frames} frames: the checkpoint is not written",
        )
        state = {
            "frames": frames,
            "updates": updates,
            "sizes": sizes,
            "settings": settings,
            "setting_changes": setting_changes,
            "features_checkpoint": cfg.features_checkpoint,
            "loss": loss_module.state_dict(),
            "optimizer": optimizer.state_dict(),
        }
        if online_phi is not None:
            state.update(phi=online_phi.state_dict(), phi_optimizer=phi_optimizer.state_dict())
        if scaler is not None:
            state["feature_scaler"] = scaler.state_dict()
        if hasattr(base_env, "get_rng_state"):
            state["env_rng"] = base_env.get_rng_state()
        utils.save_run(ckpt_dir, state=state, replay_buffer=replay_buffer)

    # --- the loop: collect -> extend -> sample -> update -> log
    total = cfg.collector.total_frames
    collector = Collector(
        train_env,
        actor,
        frames_per_batch=cfg.collector.frames_per_batch,
        total_frames=max(total - frames, 1),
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
        # the collector's trajectory ids restart in a resumed run: not part of a transition
        data = data.exclude("collector")
        utils.check_transitions(data, frames=frames)
        replay_buffer.extend(data.reshape(-1))
        new_frames = data.numel()
        frames += new_frames
        metrics = {}
        if frames >= cfg.collector.init_random_frames:
            losses = []
            for _ in range(max(1, int(new_frames * cfg.optim.utd_ratio))):
                losses.append(update(replay_buffer.sample(), updates))
                updates += 1
            metrics.update({f"train/{k}": v.item() for k, v in torch.stack(losses).mean().items()})
        ended = data["next", keys.DONE].squeeze(-1)
        if ended.any():
            metrics["train/episode_return"] = data["next", "episode_reward"][ended].mean().item()
        utils.log_metrics(logger, metrics, frames)
        if utils.crossed(frames, new_frames, cfg.eval.every_frames) or frames >= total:
            last_eval = evaluate()
        if utils.crossed(frames, new_frames, cfg.checkpoint.every_frames) or frames >= total:
            checkpoint()
        pbar.update(new_frames)
        pbar.set_postfix(
            fps=f"{(frames - start_frames) / (time.perf_counter() - start):.0f}",
            **{
                k.split("/", 1)[1]: f"{v:.2f}"
                for k, v in last_eval.items()
                if k.endswith("/return")
            },
        )
        if cfg.stop_after_frames is not None and frames >= cfg.stop_after_frames:
            break  # as if interrupted: no final checkpoint
    pbar.close()
    collector.shutdown()


def run(cfg: DictConfig, make_setup) -> Path:
    """Trains the configured agent(s) into ``cfg.run_dir`` and plots their learning curves."""
    utils.validate_config(cfg)
    torch.set_num_threads(cfg.threads)
    run_dir = Path(cfg.run_dir)
    agents = list(utils.AGENTS) if cfg.agent == "both" else [cfg.agent]
    for i, agent in enumerate(agents):
        setup = make_setup(cfg, utils.get_device(cfg.device))
        # a resumed agent=both starts an agent its interrupted run had not checkpointed yet
        train(cfg, agent, run_dir / agent, setup, start_if_missing=i > 0)
    plot = utils.plot_learning_curves(run_dir, run_dir / "learning_curves.png")
    print(f"eval.csv, checkpoints and {plot.name} in {run_dir}")
    return run_dir


@hydra.main(version_base="1.3", config_path=".", config_name="multigoal_reacher")
def main(cfg: DictConfig) -> None:
    run(cfg, reacher_setup)


if __name__ == "__main__":
    main()
