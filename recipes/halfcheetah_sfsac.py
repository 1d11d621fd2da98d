"""HalfCheetah-v5: one SF-SAC agent conditioned on w runs forwards, backwards, and in between.

    python recipes/halfcheetah_sfsac.py                        # SF-SAC, w drawn per episode
    python recipes/halfcheetah_sfsac.py agent=sac task=[-1.0,1.0]   # SAC trained on one w alone

TorchRL's SAC recipe (``sota-implementations/sac``) in shape -- ``make_env``, ``make_agent``,
``make_loss_module``, a collector, a replay buffer, one loop collect -> extend -> sample ->
update -> log -- with ``SFSACLoss`` where ``SACLoss`` stands (``docs/sacloss_migration.md``).
HalfCheetah's reward is ``reward_forward + reward_ctrl``: ``phi = (reward_forward,
reward_ctrl)`` (``RewardTermsTransform`` on the info dict) and ``w = (1, 1)``. ``agent=sfsac``
draws ``w`` per episode from ``train_weights`` (``TaskWeightsTransform``), the reward is
``phi . w``, and the actor and psi read ``w``: a new ``w'`` is served zero-shot by the actor
conditioned on ``w'``, and by GPI over ``train_weights`` and ``w'``. ``agent=sac`` is TorchRL's
``SACLoss`` trained on ``task`` alone, the specialist baseline. Each evaluation appends rows
``(frames, agent, policy, w, return)`` to ``run_dir/eval.csv``. A checkpoint every
``checkpoint.every_frames`` (``run_dir/checkpoint``: networks, optimiser, replay buffer, RNG
states, those of the episode draws included) lets ``resume=true`` continue a killed run as the
run it continues. Config: ``halfcheetah_sfsac.yaml``.
"""

from __future__ import annotations

import time
from pathlib import Path

import gymnasium
import hydra
import torch
import tqdm
from omegaconf import DictConfig
from tensordict import TensorDictBase
from torchrl.collectors import Collector
from torchrl.envs import Compose, DoubleToFloat, EnvBase, GymWrapper, RewardSum, TransformedEnv
from torchrl.envs.gym_like import default_info_dict_reader
from torchrl.objectives import LossModule, SACLoss, SoftUpdate

from acsf_torchrl import keys
from acsf_torchrl.envs import (
    EpisodeRNGTransform,
    FeatureRewardTransform,
    GoalRelabel,
    RewardTermsTransform,
    TaskWeightsTransform,
)
from acsf_torchrl.modules import SuccessorFeatureNet, make_actor
from acsf_torchrl.objectives import SFSACLoss
from acsf_torchrl.training.agent import get_device, make_replay_buffer
from acsf_torchrl.training.collection import collection_policy
from acsf_torchrl.training.config import check_compatible, config_value
from acsf_torchrl.training.loop_times import crossed
from acsf_torchrl.training.records import (
    append_csv,
    cut_records,
    log_metrics,
    logger_state,
    run_logger,
)
from acsf_torchrl.training.run_state import find_checkpoint, load_run, save_run
from acsf_torchrl.transfer import GPIPolicy, TwinSuccessorFeatures, evaluate_episodes

# what a resume must not change (the rest: evaluation, logging, total_frames, threads)
RUN_SETTINGS = (
    "agent",
    "train_weights",
    "task",
    "seed",
    "env",
    "collector.frames_per_batch",
    "collector.init_random_frames",
    "replay_buffer",
    "optim",
    "network",
    "loss",
)


def make_env(cfg: DictConfig, weights: list, seed: int) -> TransformedEnv:
    """The gym env with ``phi`` from its reward terms, ``w`` drawn from ``weights``, ``r = phi . w``.

    Its last transform, an :class:`EpisodeRNGTransform`, holds the RNG states of the episode
    draws (gymnasium's initial state, ``w``) for a checkpoint.
    """
    gym_env = gymnasium.make(cfg.env.name, max_episode_steps=cfg.env.max_episode_steps)
    base = GymWrapper(gym_env)
    base.set_info_dict_reader(default_info_dict_reader(list(cfg.env.terms)))
    draws = torch.Generator().manual_seed(seed)
    env = TransformedEnv(
        base,
        Compose(
            DoubleToFloat(),  # MuJoCo's float64 observations
            RewardTermsTransform(list(cfg.env.terms)),
            TaskWeightsTransform(weights, generator=draws),
            FeatureRewardTransform(),
            RewardSum(),
            EpisodeRNGTransform({"env": lambda: gym_env.unwrapped.np_random, "w": draws}),
        ),
    )
    env.set_seed(seed)
    return env


def make_agent(cfg: DictConfig, env: EnvBase) -> tuple[torch.nn.Module, LossModule]:
    """The actor and its loss: ``SFSACLoss`` over ``psi(s, a, w)``, or ``SACLoss`` on one ``w``."""
    obs_dim = env.observation_spec[keys.OBSERVATION].shape[-1]
    action_spec = env.action_spec_unbatched
    d = len(cfg.env.terms)
    cells = list(cfg.network.num_cells)
    common = {  # what TorchRL's SAC recipe passes to SACLoss
        "num_qvalue_nets": 2,
        "loss_function": "l2",
        "delay_actor": False,
        "delay_qvalue": True,
        "alpha_init": cfg.loss.alpha_init,
    }
    if cfg.agent == "sfsac":  # actor and psi read w as a goal
        actor = make_actor(
            obs_dim, d, action_spec=action_spec, num_cells=cells, goal_key=keys.TASK_WEIGHTS
        )
        psi = SuccessorFeatureNet(
            obs_dim,
            action_spec.shape[-1],
            d,
            d,
            num_cells=cells,
            entropy_component=True,  # the temperature stays alpha whatever sum(w) is
            layer_norm=cfg.network.layer_norm,
            goal_key=keys.TASK_WEIGHTS,
        )
        loss = SFSACLoss(
            actor,
            qvalue_network=psi,
            entropy_in="separate",
            twin_rule=cfg.loss.twin_rule,
            psi_loss=cfg.loss.psi_loss,
            critic_loss_key="loss_qvalue",
            **common,
        )
    elif cfg.agent == "sac":
        actor = make_actor(obs_dim, 0, action_spec=action_spec, num_cells=cells)
        q = SuccessorFeatureNet(
            obs_dim,
            action_spec.shape[-1],
            0,
            1,
            num_cells=cells,
            layer_norm=cfg.network.layer_norm,
            out_key="state_action_value",
        )
        loss = SACLoss(actor, q, **common)
    else:
        raise ValueError(f"agent must be sfsac or sac, got {cfg.agent!r}.")
    loss.make_value_estimator(gamma=cfg.optim.gamma)
    return actor, loss


def eval_policies(cfg: DictConfig, actor, loss: LossModule, w: torch.Tensor) -> dict:
    """The policies evaluated on ``w``: sfsac's actor given ``w`` and GPI; sac's own actor."""
    if cfg.agent == "sac":
        return {"sac": actor}
    library = torch.cat([torch.tensor(cfg.train_weights, dtype=torch.float32), w[None]])
    gpi = GPIPolicy(
        actor,
        TwinSuccessorFeatures.from_loss(loss),
        library,  # the actor conditioned on each trained w, and on w itself
        task_weights=w,
        num_samples=cfg.gpi.num_samples,
        entropy_weight=cfg.gpi.entropy_weight,
        goal_key=keys.TASK_WEIGHTS,
    )
    return {"conditioned": actor, "gpi": gpi}


def open_run(cfg: DictConfig) -> Path | None:
    """``run_dir``'s checkpoint to continue (``resume=true``), or None for a fresh run."""
    out = Path(cfg.run_dir)
    found = find_checkpoint(out / "checkpoint")
    if cfg.resume and found is None:
        raise FileNotFoundError(f"resume=true but {out / 'checkpoint'} holds no checkpoint.")
    if not cfg.resume and (out / "eval.csv").exists():
        raise FileExistsError(
            f"{out / 'eval.csv'} exists: pass resume=true to continue its checkpoint, or another "
            "run_dir."
        )
    if not cfg.resume and found is not None:
        raise FileExistsError(f"{out} holds a checkpoint: pass resume=true, or another run_dir.")
    return found


def train(cfg: DictConfig) -> Path:
    torch.manual_seed(cfg.seed)
    device = get_device(cfg.device)
    out = Path(cfg.run_dir)
    found = open_run(cfg)
    out.mkdir(parents=True, exist_ok=True)
    weights = list(cfg.train_weights) if cfg.agent == "sfsac" else [list(cfg.task)]
    env = make_env(cfg, weights, cfg.seed)
    actor, loss = make_agent(cfg, env)
    actor, loss = actor.to(device), loss.to(device)
    updater = SoftUpdate(loss, tau=cfg.optim.tau)
    optimizer = torch.optim.Adam(loss.parameters(), lr=cfg.optim.lr, fused=cfg.optim.fused)
    relabel = GoalRelabel(
        torch.tensor(weights), fraction=cfg.replay_buffer.relabel, goal_key=keys.TASK_WEIGHTS
    )
    buffer = make_replay_buffer(
        cfg.replay_buffer.size,
        cfg.optim.batch_size,
        device,
        transform=relabel if cfg.agent == "sfsac" and cfg.replay_buffer.relabel else None,
    )
    settings = {name: config_value(cfg, name) for name in RUN_SETTINGS}
    frames, updates, saved_logger = 0, 0, None
    if found is not None:  # after everything that draws random numbers: load_run restores them
        state = load_run(found, buffer)
        check_compatible(state["settings"], settings, RUN_SETTINGS)
        loss.load_state_dict(state["loss"])
        optimizer.load_state_dict(state["optimizer"])
        env.transform[-1].set_rng_state(state["env_rng"])  # the next reset redraws its episode
        frames, updates, saved_logger = state["frames"], state["updates"], state.get("logger")
    cut_records(out, frames if found is not None else None)  # rows past the checkpoint repeat
    total = cfg.collector.total_frames
    if frames >= total:
        print(f"{out}: already trained for {frames} frames")
        return out
    logger = run_logger(cfg, out, cfg.agent, state=saved_logger)  # a resume continues its run
    eval_weights = [list(cfg.task)] if cfg.agent == "sac" else list(cfg.eval_weights)
    eval_envs = [make_env(cfg, [w], cfg.eval.seed) for w in eval_weights]

    def update(batch: TensorDictBase) -> TensorDictBase:
        loss_td = loss(batch)
        objective = loss_td["loss_actor"] + loss_td["loss_qvalue"] + loss_td["loss_alpha"]
        optimizer.zero_grad(set_to_none=True)
        objective.backward()
        optimizer.step()
        updater.step()
        return loss_td.detach()

    def evaluate(frames: int) -> dict[str, float]:
        metrics = {}
        for w, eval_env in zip(eval_weights, eval_envs, strict=True):
            w_t = torch.tensor(w, dtype=torch.float32, device=device)
            for name, policy in eval_policies(cfg, actor, loss, w_t).items():
                result = evaluate_episodes(
                    eval_env,
                    policy,
                    num_episodes=cfg.eval.episodes,
                    max_steps=cfg.eval.max_steps,
                    seed=cfg.eval.seed,
                )
                row = {"frames": frames, "agent": cfg.agent, "policy": name}
                row.update(w_forward=w[0], w_ctrl=w[1], **result)
                append_csv(out / "eval.csv", row)
                metrics[f"eval/{name}/w={w[0]:g},{w[1]:g}/return"] = result["return"]
        log_metrics(logger, metrics, frames)
        return metrics

    def checkpoint(frames: int, updates: int) -> None:
        state = {
            "frames": frames,
            "updates": updates,
            "settings": settings,
            "loss": loss.state_dict(),
            "optimizer": optimizer.state_dict(),
            "env_rng": env.transform[-1].get_rng_state(),
        }
        if (logged := logger_state(logger)) is not None:
            state["logger"] = logged
        save_run(out / "checkpoint", state=state, replay_buffer=buffer)

    # --- the loop: collect -> extend -> sample -> update -> log (-> evaluate, checkpoint)
    collector = Collector(
        env,
        collection_policy(actor, buffer),  # the actor's random actions, drawn directly
        frames_per_batch=cfg.collector.frames_per_batch,
        total_frames=total - frames,
        init_random_frames=max(cfg.collector.init_random_frames - frames, 0),
        device=device,
        auto_register_policy_transforms=False,
    )
    pbar = tqdm.tqdm(total=total, initial=frames, desc=cfg.agent, unit="frames")
    start, start_frames = time.perf_counter(), frames
    for data in collector:
        buffer.extend(data.reshape(-1))
        new_frames = data.numel()
        frames += new_frames
        metrics = {}
        if frames >= cfg.collector.init_random_frames:
            losses = [update(buffer.sample()) for _ in range(int(new_frames * cfg.optim.utd_ratio))]
            updates += len(losses)
            if losses:
                mean = torch.stack(losses).mean()
                metrics.update({f"train/{k}": v.item() for k, v in mean.items()})
        ended = data["next", keys.DONE].squeeze(-1)
        if ended.any():
            metrics["train/episode_return"] = data["next", "episode_reward"][ended].mean().item()
        log_metrics(logger, metrics, frames)
        if crossed(frames, new_frames, cfg.eval.every_frames) or frames >= total:
            evaluate(frames)
        if crossed(frames, new_frames, cfg.checkpoint.every_frames) or frames >= total:
            checkpoint(frames, updates)
        pbar.update(new_frames)
        pbar.set_postfix(fps=f"{(frames - start_frames) / (time.perf_counter() - start):.0f}")
        if cfg.stop_after_frames is not None and frames >= cfg.stop_after_frames:
            break  # as if interrupted: no final checkpoint
    pbar.close()
    collector.shutdown()
    print(f"eval.csv, logs and checkpoint in {out}")
    return out


@hydra.main(version_base="1.3", config_path=".", config_name="halfcheetah_sfsac")
def main(cfg: DictConfig) -> None:
    torch.set_num_threads(cfg.threads)
    train(cfg)


if __name__ == "__main__":
    main()
