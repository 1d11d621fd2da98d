"""The training loop the RL recipes share: collect -> extend -> sample -> update -> log.

:func:`train` is one visible loop (evaluate and checkpoint every ``eval.every_frames`` /
``checkpoint.every_frames``, resume from the last checkpoint); :func:`run` trains the
configured agent(s) and plots their learning curves. ``recipes/multigoal_reacher.py``,
``recipes/metaworld_multitask.py`` and ``recipes/transfer_metaworld.py`` call it with their
own :class:`~acsf_torchrl.training.agent.TaskSetup` (envs, features, evaluation): the recipes
say what their task is, this module how an agent is trained on it.

It reads the run config (the keys of ``recipes/multigoal_reacher.yaml``). The counters
``frames`` and ``updates`` belong to the loop: ``update``, ``evaluate`` and ``checkpoint``
get them as arguments, never through a closure over a name the loop rebinds. :func:`train`
returns the wall time of each phase (:class:`~acsf_torchrl.training.loop_times.LoopTimes`; ``benchmarks/profile_loop.py`` reads it).
"""

from __future__ import annotations

import functools
import shutil
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
import tqdm
from omegaconf import DictConfig
from tensordict import TensorDictBase
from torchrl.envs import TransformedEnv

from acsf_torchrl import keys
from acsf_torchrl.modules import LinearReward
from acsf_torchrl.objectives import DecompositionLoss, UpdateSchedule
from acsf_torchrl.training import guards, records, run_state
from acsf_torchrl.training.agent import (
    AGENTS,
    TaskSetup,
    get_device,
    make_agent_and_loss,
    make_replay_buffer,
    psi_baseline_for,
    sample_batches,
)
from acsf_torchrl.training.collection import (
    collection_policy,
    make_collector,
    on_device,
    train_transform,
)
from acsf_torchrl.training.config import (
    check_compatible,
    config_value,
    validate_config,
    write_run_record,
)
from acsf_torchrl.training.features import feature_scaler, weight_l1_for
from acsf_torchrl.training.loop_times import LoopTimes, crossed
from acsf_torchrl.training.relabel import relabelling
from acsf_torchrl.training.soft_update import FastSoftUpdate

__all__ = ["RUN_SETTINGS", "SETTING_DEFAULTS", "run", "train"]


# settings that change what a run does: a resume must not change them (checkpoint "settings")
RUN_SETTINGS = (
    "seed",
    "features_checkpoint",
    "features_online",
    "features_residual",
    WEIGHT_L1 := "feature_scaling.weight_l1",
    "env.max_episode_steps",
    "env.frame_skip",
    "env.num_envs",
    "env.tasks",
    "collector.frames_per_batch",
    "collector.init_random_frames",
    "collector.num_workers",
    "collector.backend",
    "replay_buffer.size",
    "replay_buffer.batches_per_call",
    "replay_buffer.relabel_from",
    "optim.batch_size",
    "optim.lr",
    "optim.tau",
    "optim.utd_ratio",
    "optim.actor_every",
    "optim.target_every",
    "optim.max_grad_norm",
    "optim.fused",
)
# what a setting added after a checkpoint was written had been in that run (else: off)
SETTING_DEFAULTS = {
    "collector.num_workers": 1,
    "collector.backend": "local",
    "optim.fused": False,
    "replay_buffer.batches_per_call": 1,
    "replay_buffer.relabel_from": "train_goals",
}


def train(
    cfg: DictConfig,
    agent: str,
    out: Path,
    setup: TaskSetup,
    *,
    start_if_missing: bool = False,
    record: DictConfig | None = None,
) -> LoopTimes:
    """Trains ``agent`` ("acsf" or "sac") on ``setup``; writes eval.csv, logs and checkpoints in ``out``.

    ``cfg.resume`` continues ``out``'s checkpoint, records cut back to its frame count; with
    ``start_if_missing`` an agent without a checkpoint starts fresh instead (``agent=both``
    interrupted before its second agent's first checkpoint). Once the checks pass, ``record``
    (default ``cfg``) is written as the run's config. Returns the wall time of each loop
    phase (:class:`LoopTimes`).
    """
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed)
    device = get_device(cfg.device)
    ckpt_dir = out / "checkpoint"
    found = run_state.find_checkpoint(ckpt_dir)
    if found is not None and not cfg.resume:
        raise FileExistsError(
            f"{out} already holds a checkpoint: pass resume=true to continue it, or another run_dir."
        )
    if cfg.resume and found is None and not start_if_missing:
        raise FileNotFoundError(f"resume=true but {ckpt_dir} holds no checkpoint.")
    workers, backend = cfg.collector.num_workers, cfg.collector.backend
    if found is not None and (workers > 1 or backend != "local"):
        raise ValueError(
            f"resume=true with collector.num_workers={workers}, collector.backend={backend}: a "
            "checkpoint keeps the RNG state of the env stepped in this process, not those of "
            "worker envs and processes, so a resume would not continue the interrupted run. "
            "Only runs with collector.num_workers=1 and collector.backend=local resume: start "
            "this one again in another run_dir."
        )
    out.mkdir(parents=True, exist_ok=True)

    # --- features (scaled for ACSF unless feature_scaling.method=none)
    phi, task_weights, feature_dim = setup.phi, setup.task_weights, setup.feature_dim
    scaling, scaler = cfg.feature_scaling, None
    saved = None if found is None else run_state.load_state(found)  # read once, checked below
    psi_head = cfg.network.get("psi_head", "plain") if agent == "acsf" else "plain"
    weight_l1 = scaling.get("weight_l1")
    if weight_l1 == "auto" and saved is not None:  # a resume: what auto gave the run it continues
        weight_l1 = (saved.get("settings") or {}).get(WEIGHT_L1)
    weight_l1 = weight_l1_for(
        weight_l1, setup, agent=agent, method=scaling.method, psi_head=psi_head
    )
    if agent == "acsf":
        scaler = feature_scaler(
            scaling.method,
            setup,
            frames=scaling.frames,
            seed=cfg.seed,
            checkpoint=found,
            weight_l1=weight_l1,
        )
    if scaler is not None:
        phi, task_weights = scaler.features(phi), scaler.task_weights(task_weights)
        feature_dim = scaler.feature_dim

    # --- env (phi attached at every step for ACSF), agent, loss, optimiser, buffer, logger
    env = setup.make_train_env()
    make_transform = functools.partial(
        train_transform, on_device(phi, env.device) if agent == "acsf" else None
    )
    train_env = TransformedEnv(env, make_transform())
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
        "entropy_loss": cfg.loss.entropy_loss,
        "layer_norm": cfg.network.layer_norm,
        "psi_baseline": psi_baseline_for(cfg.network.get("psi_baseline"), agent, cfg.features),
        "psi_head": psi_head,
        **setup.input_options(cfg.network),
        "alpha_init": cfg.loss.alpha_init,
        "gamma": cfg.optim.gamma,
    }
    actor, loss_module = make_agent_and_loss(
        agent,
        action_spec=train_env.action_spec,
        task_weights=task_weights,
        device=device,
        deactivate_vmap=cfg.loss.get("deactivate_vmap", False),  # speed only: not in `sizes`
        input_batch=setup.input_batch(cfg.network, seed=cfg.seed),  # its statistics: in the state
        **({"phi": setup.phi, "feature_scaler": scaler} if agent == "acsf" else {}),
        **agent_kwargs,
    )
    # the compiled wrapper shares loss_module's parameters; checkpoints keep using loss_module
    compiled = {"mode": cfg.compile.compile_mode, "backend": cfg.compile.backend}
    loss_fn = torch.compile(loss_module, **compiled) if cfg.compile.compile else loss_module
    target_updater = FastSoftUpdate(loss_module, tau=cfg.optim.tau)
    # fused: one kernel over every parameter instead of a loop of small ops per tensor
    fused = bool(cfg.optim.get("fused", False))
    optimizer = torch.optim.Adam(loss_module.parameters(), lr=cfg.optim.lr, fused=fused)
    online_phi = setup.online_phi if agent == "acsf" else None
    phi_optimizer, phi_loss = None, None
    if online_phi is not None:  # Figure 2's regression (eq. 11, w fixed), run beside RL
        phi_optimizer = torch.optim.Adam(online_phi.parameters(), lr=cfg.optim.lr, fused=fused)
        phi_loss = DecompositionLoss(LinearReward(online_phi, setup.task_weights), p=2.0)
    schedule = UpdateSchedule(
        actor_every=cfg.optim.actor_every, target_every=cfg.optim.target_every
    )
    # goal relabelling: of a fixed goal set (ACSF only), or with reached goals (HER, both)
    setting = "replay_buffer.relabel_from"
    source = config_value(cfg, setting) or SETTING_DEFAULTS[setting]
    relabel, relabel_transform, hindsight = relabelling(
        setup, agent, float(cfg.replay_buffer.relabel_goals), source, seed=cfg.seed
    )
    scratch_dir = out / "replay_memmap"
    if cfg.replay_buffer.storage == "memmap":
        # files of an earlier process of this run: a resume refills the buffer from its checkpoint
        shutil.rmtree(scratch_dir, ignore_errors=True)
    replay_buffer = make_replay_buffer(
        cfg.replay_buffer.size,
        cfg.optim.batch_size,
        device,
        transform=relabel_transform,
        storage=cfg.replay_buffer.storage,
        scratch_dir=scratch_dir,
        hindsight=hindsight,
    )
    # what a checkpoint must agree on to be resumed, and what rebuilds the agent from it
    sizes = {
        "agent": agent,
        "features": cfg.features,
        "feature_scaling": scaling.method if scaler is not None else "none",  # what the run does
        "relabel_goals": relabel,
        **agent_kwargs,
    }

    settings = {name: config_value(cfg, name) for name in RUN_SETTINGS}
    settings[WEIGHT_L1] = weight_l1  # what "auto" gave: checked on a resume
    allowed = list(cfg.resume_allow or [])
    if unknown := sorted(set(allowed) - set(RUN_SETTINGS)):
        raise ValueError(f"resume_allow names {unknown}: expected names in {list(RUN_SETTINGS)}.")
    setting_changes = []  # what resumes changed, with resume_allow: part of the run's record
    base_env = train_env.base_env  # its goal / pose RNG is saved when it offers one

    frames, updates, saved_logger = 0, 0, None
    if saved is not None:
        saved_settings = saved.get("settings")  # absent from checkpoints written before them
        if saved_settings is not None:  # first: a setting (features_online) changes sizes too
            fixed = [name for name in settings if name not in allowed]
            check_compatible(saved_settings, settings, fixed, defaults=SETTING_DEFAULTS)
        check_compatible(run_state.checkpoint_sizes(saved), sizes, sizes)
        if saved_settings is not None:
            setting_changes = list(saved.get("setting_changes", []))
            changed = {n: [saved_settings.get(n), settings[n]] for n in allowed}
            changed = {n: v for n, v in changed.items() if v[0] != v[1]}
            if changed:
                setting_changes.append({"frames": saved["frames"], "changed": changed})
                print(f"{out}: resumed at {saved['frames']} frames with changed {changed}")
        state = run_state.load_run(found, replay_buffer)
        loss_module.load_state_dict(state["loss"])
        optimizer.load_state_dict(state["optimizer"])
        if online_phi is not None:
            online_phi.load_state_dict(state["phi"])
            phi_optimizer.load_state_dict(state["phi_optimizer"])
        if "env_rng" in state and hasattr(base_env, "set_rng_state"):
            base_env.set_rng_state(state["env_rng"])
        frames, updates = state["frames"], state["updates"]
        saved_logger = state.get("logger")  # absent from checkpoints of runs without wandb
    # records past the checkpoint (or of a run that never wrote one) would repeat
    records.cut_records(out, frames if found is not None else None)
    write_run_record(cfg if record is None else record)
    if frames >= cfg.collector.total_frames:
        print(f"{out}: already trained for {frames} frames")
        return LoopTimes()
    logger = records.run_logger(cfg, out, agent, state=saved_logger)  # a resume continues it

    max_grad_norm = cfg.optim.max_grad_norm

    def update(batch: TensorDictBase, step: int) -> TensorDictBase:
        phi_fit = None
        if phi_loss is not None:  # phi regressed on this batch's rewards, then its features used
            phi_optimizer.zero_grad(set_to_none=True)
            phi_fit = phi_loss(batch)
            phi_fit["loss_reward"].backward()
            guards.check_update({"loss_phi": phi_fit["loss_reward"]}, online_phi, step=step)
            phi_optimizer.step()
            with torch.no_grad():
                online_phi(batch)
        loss_td = loss_fn(batch)
        optimizer.zero_grad(set_to_none=True)
        schedule.objective(loss_td, step).backward()
        guards.check_update(loss_td, loss_module, step=step)
        if max_grad_norm is not None:
            torch.nn.utils.clip_grad_norm_(loss_module.parameters(), max_grad_norm)
        optimizer.step()
        if schedule.update_target(step):
            target_updater.step()
        loss_td = loss_td.detach()
        if phi_fit is not None:  # logged as train/phi_loss, train/phi_r2 (before the phi step)
            loss_td.update({"phi_loss": phi_fit["loss_reward"].detach(), "phi_r2": phi_fit["r2"]})
        return loss_td

    def evaluate(frames: int) -> dict[str, float]:
        metrics = {}
        for split, result in setup.evaluate(actor).items():
            records.append_csv(out / "eval.csv", {"frames": frames, "split": split, **result})
            metrics.update({f"eval/{split}/{k}": v for k, v in result.items()})
        records.log_metrics(logger, metrics, frames)
        return metrics

    def checkpoint(frames: int, updates: int) -> None:
        # a non-finite network is never written over the last good checkpoint
        check_finite_state = [*loss_module.state_dict().items()]
        if online_phi is not None:
            check_finite_state += online_phi.state_dict().items()
        guards.check_finite(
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
        if (logged := records.logger_state(logger)) is not None:
            state["logger"] = logged
        run_state.save_run(ckpt_dir, state=state, replay_buffer=replay_buffer)

    # --- the loop: collect -> extend -> sample -> update -> log
    total = cfg.collector.total_frames
    collector = make_collector(
        train_env,
        collection_policy(actor, replay_buffer),
        make_env=setup.make_train_env,
        make_transform=make_transform,
        num_workers=cfg.collector.num_workers,
        seed=cfg.seed,
        frames_per_batch=cfg.collector.frames_per_batch,
        total_frames=max(total - frames, 1),
        init_random_frames=max(cfg.collector.init_random_frames - frames, 0),
        device=device,
        storing_device=replay_buffer.storage.device,  # memmap: CPU, whatever the device
        backend=cfg.collector.backend,
    )
    try:  # the workers' processes end with the run, however it ends
        pbar = tqdm.tqdm(total=total, initial=frames, desc=agent, unit="frames")
        times = LoopTimes()
        if frames == 0:
            with times.phase("evaluate", learning=False):
                last_eval = evaluate(frames)
        else:
            last_eval = {}
        start, start_frames = time.perf_counter(), frames
        batches = iter(collector)
        while frames < total:
            # timed as learning when updates follow the batch
            learning = frames + cfg.collector.frames_per_batch >= cfg.collector.init_random_frames
            with times.phase("collect", learning=learning):
                data = next(batches, None)
            if data is None:
                break
            with times.phase("extend", learning=learning):
                guards.check_transitions(data, frames=frames)
                replay_buffer.extend(data.reshape(-1))
            new_frames = data.numel()
            frames += new_frames
            metrics, losses = {}, []
            if frames >= cfg.collector.init_random_frames:
                count = max(1, int(new_frames * cfg.optim.utd_ratio))
                samples = sample_batches(
                    replay_buffer, count, per_call=cfg.replay_buffer.batches_per_call
                )
                for _ in range(count):
                    with times.phase("sample", learning=True):
                        batch = next(samples)
                    with times.phase("update", learning=True):
                        losses.append(update(batch, updates))
                    updates += 1
                    times.updates += 1
            with times.phase("log", learning=learning):
                if losses:
                    metrics.update(
                        {f"train/{k}": v.item() for k, v in torch.stack(losses).mean().items()}
                    )
                ended = data["next", keys.DONE].squeeze(-1)
                if ended.any():
                    metrics["train/episode_return"] = (
                        data["next", "episode_reward"][ended].mean().item()
                    )
                records.log_metrics(logger, metrics, frames)
            if learning:
                times.learning_frames += new_frames
            else:
                times.random_frames += new_frames
            if crossed(frames, new_frames, cfg.eval.every_frames) or frames >= total:
                with times.phase("evaluate", learning=learning):
                    last_eval = evaluate(frames)
            if crossed(frames, new_frames, cfg.checkpoint.every_frames) or frames >= total:
                with times.phase("checkpoint", learning=learning):
                    checkpoint(frames, updates)
            with times.phase("log", learning=learning):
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
    finally:
        collector.shutdown()
    return times


def run(cfg: DictConfig, make_setup: Callable[[DictConfig, torch.device], TaskSetup]) -> Path:
    """Trains the configured agent(s) into ``cfg.run_dir`` and plots their learning curves."""
    validate_config(cfg)
    torch.set_num_threads(cfg.threads)
    run_dir = Path(cfg.run_dir)
    agents = list(AGENTS) if cfg.agent == "both" else [cfg.agent]
    for i, agent in enumerate(agents):
        setup = make_setup(cfg, get_device(cfg.device))
        # a resumed agent=both starts an agent its interrupted run had not checkpointed yet
        train(cfg, agent, run_dir / agent, setup, start_if_missing=i > 0)
    plot = records.plot_learning_curves(run_dir, run_dir / "learning_curves.png")
    print(f"eval.csv, checkpoints and {plot.name} in {run_dir}")
    return run_dir
