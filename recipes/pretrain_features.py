"""Pretrain phi and w from rewards on an expert / random data mixture (paper 3.2.2-3.2.3, Fig. 5).

    python recipes/pretrain_features.py                      # joint decomposition (eq. 11), reacher
    python recipes/pretrain_features.py method=stagewise     # Barreto et al. 2020 baseline
    python recipes/pretrain_features.py env.name=metaworld model.feature_dim=16

Steps: collect (or load) the mixture data on the training goals and on held-out goals,
train the chosen reward model with :class:`~acsf_torchrl.objectives.DecompositionLoss`,
report the reward MSE and R^2 on held-out episodes of the **seen** goals and on the
**unseen** goals, and save a checkpoint of phi and w.

Unseen goals are scored two ways: ``unseen`` is zero-shot (``w(g)`` from the goal; the
stage-wise model, which has no goal input, borrows the head of the nearest training
goal), ``unseen_refit`` infers each unseen goal's ``w`` by eq. 9 from its first episodes
with the learned phi (few-shot) and scores the remaining episodes.

Checkpoint (``checkpoint=`` path; format in :mod:`acsf_torchrl.checkpoint.features`):
a dict with ``feature_dim``, ``phi_class`` / ``phi_args`` / ``phi_kwargs`` / ``phi`` (state
dict), the same four ``w_*`` entries (None for methods without a ``w(g)`` network),
``heads`` (stage-wise only), ``method`` and ``metrics``. The RL recipes rebuild phi with
``FeatureNet(*ckpt["phi_args"], **ckpt["phi_kwargs"])`` or call
:func:`acsf_torchrl.objectives.load_decomposition`. The MLP baselines have no phi and
save no checkpoint.
"""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

import hydra
import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDict, TensorDictBase

from acsf_torchrl import keys
from acsf_torchrl.checkpoint.features import build_module
from acsf_torchrl.data import (
    cat_datasets,
    collect_mixture,
    load_dataset,
    save_dataset,
    split_episodes,
)
from acsf_torchrl.envs import (
    REACHER_TEST_GOALS,
    REACHER_TRAIN_GOALS,
    ReacherExpert,
    make_multigoal_reacher,
)
from acsf_torchrl.modules import REACHER_L2_DIM
from acsf_torchrl.objectives import (
    DecompositionLoss,
    JointRewardMLP,
    LinearReward,
    MultiHeadReward,
    fit_task_weights,
    reward_metrics,
    save_decomposition,
)
from acsf_torchrl.training.agent import get_device

METHODS = ("joint", "stagewise", "mlp_goal", "mlp_no_goal", "fixed_phi", "fixed_w")


# ------------------------------------------------------------------------------ data
def make_sources(cfg: DictConfig, split: str) -> list[tuple]:
    """(env, expert, reset tensordicts) per env instance of the split's goals / tasks."""
    e = cfg.env
    if e.name == "reacher":
        goals = REACHER_TRAIN_GOALS if split == "train" else REACHER_TEST_GOALS
        env = make_multigoal_reacher(
            split, max_episode_steps=e.max_episode_steps, frame_skip=e.frame_skip
        )
        return [(env, ReacherExpert(), [TensorDict(goal=g) for g in goals])]
    if e.name == "metaworld":
        from acsf_torchrl.envs.metaworld import make_metaworld
        from acsf_torchrl.envs.metaworld_experts import MetaWorldExpert

        tasks = tuple(e.metaworld_tasks)
        seeds = e.metaworld_train_seeds if split == "train" else e.metaworld_test_seeds
        resets = [TensorDict(task_id=torch.tensor([i])) for i in range(len(tasks))]
        return [
            (
                make_metaworld(
                    tasks, randomize_goals=False, seed=s, max_episode_steps=e.max_episode_steps
                ),
                MetaWorldExpert(tasks),
                resets,
            )
            for s in seeds
        ]
    raise ValueError(f"unknown env.name {e.name!r}: expected 'reacher' or 'metaworld'.")


def collect(cfg: DictConfig, split: str, episodes: int, seed: int) -> TensorDict:
    d = cfg.data
    parts = [
        collect_mixture(
            env,
            expert,
            tasks,
            episodes_per_task=episodes,
            max_steps=cfg.env.max_episode_steps,
            expert_share=d.expert_share,
            action_noise=d.action_noise,
            expert_noise=d.expert_noise,
            seed=seed + 7919 * i,
            progress=d.progress,
        )
        for i, (env, expert, tasks) in enumerate(make_sources(cfg, split))
    ]
    return cat_datasets(parts)


def get_data(cfg: DictConfig) -> tuple[TensorDict, TensorDict]:
    """Train-goal and unseen-goal datasets: loaded from ``data.path`` if there, else collected."""
    path = None if cfg.data.path is None else Path(cfg.data.path)
    if path is not None and (path / "test").is_dir():
        return load_dataset(path / "train")[0], load_dataset(path / "test")[0]
    train = collect(cfg, "train", cfg.data.episodes_per_task, cfg.seed)
    test = collect(cfg, "test", cfg.data.test_episodes_per_task, cfg.seed + 1)
    if path is not None:
        meta = OmegaConf.to_container(cfg.data, resolve=True) | {"env": cfg.env.name}
        save_dataset(train, path / "train", metadata=meta)
        save_dataset(test, path / "test", metadata=meta)
    return train, test


# ------------------------------------------------------------------------------ model
def make_model(cfg: DictConfig, obs_dim: int, act_dim: int, goal_dim: int, num_tasks: int):
    """The reward model of ``cfg.method`` and the specs of its phi / w (for the checkpoint)."""
    m, dim = cfg.model, cfg.model.feature_dim
    phi_kwargs = {"num_cells": list(m.phi_cells)}
    phi_spec = {"class": "FeatureNet", "args": [obs_dim, act_dim, dim], "kwargs": phi_kwargs}
    w_kwargs = {"num_cells": list(m.w_cells), "weight_norm": m.w_weight_norm}
    w_spec = {"class": "TaskWeightNet", "args": [goal_dim, dim], "kwargs": w_kwargs}
    if cfg.method not in METHODS:
        raise ValueError(f"unknown method {cfg.method!r}: expected one of {METHODS}.")
    if cfg.method in ("fixed_phi", "fixed_w"):
        if cfg.env.name != "reacher" or dim != REACHER_L2_DIM:
            raise ValueError(
                f"method={cfg.method} uses eq. 8's hand-crafted reacher phi / w: it needs "
                f"env.name=reacher and model.feature_dim={REACHER_L2_DIM} (got {cfg.env.name}, {dim})."
            )
        if cfg.method == "fixed_phi":
            phi_spec = {"class": "ReacherL2Features", "args": [], "kwargs": {}}
        else:
            w_spec = {"class": "ReacherL2TaskWeights", "args": [], "kwargs": {}}
    if cfg.method in ("joint", "fixed_phi", "fixed_w"):
        return LinearReward(build_module(phi_spec), build_module(w_spec)), phi_spec, w_spec
    if cfg.method == "stagewise":
        return MultiHeadReward(build_module(phi_spec), num_tasks), phi_spec, None
    goal = goal_dim if cfg.method == "mlp_goal" else 0
    return JointRewardMLP(obs_dim, act_dim, goal, num_cells=list(m.mlp_cells)), None, None


# ------------------------------------------------------------------------------ evaluation
@torch.no_grad()
def predict(model, data: TensorDictBase) -> torch.Tensor:
    return model(data.select(*model.in_keys, strict=False).copy()).get(keys.PREDICTED_REWARD)


def _metrics(prefix: str, prediction: torch.Tensor, data: TensorDictBase) -> dict[str, float]:
    metrics = reward_metrics(prediction, data.get(keys.NEXT_REWARD))
    return {f"{prefix}_{k}": v for k, v in metrics.items()}


@torch.no_grad()
def evaluate(cfg: DictConfig, model, seen: TensorDict, unseen: TensorDict, train: TensorDict):
    """Reward metrics on seen goals, unseen goals (zero-shot) and unseen goals after an eq. 9 refit.

    Both unseen scores use the same episodes: those left after taking ``eval.fit_fraction``
    of each unseen goal's episodes to fit its ``w`` by eq. 9.
    """
    out = _metrics("seen", predict(model, seen), seen)
    fit, held = split_episodes(unseen, holdout_fraction=1.0 - cfg.eval.fit_fraction, seed=cfg.seed)
    zero_shot = held
    if isinstance(model, MultiHeadReward):  # no goal input: borrow the nearest training goal's head
        task, goal = train.get(keys.TASK_INDEX), train.get(keys.GOAL)
        head_goals = torch.stack([goal[task == i][0] for i in range(model.num_tasks)])
        nearest = torch.cdist(held.get(keys.GOAL), head_goals).argmin(-1)
        zero_shot = held.clone().set(keys.TASK_INDEX, nearest)
    out |= _metrics("unseen", predict(model, zero_shot), held)
    phi = getattr(model, "phi", None)
    if phi is not None:  # few-shot: w of each unseen goal by eq. 9 on its fit episodes
        first = int(unseen.get(keys.TASK_INDEX).min())

        def features(d: TensorDictBase) -> torch.Tensor:
            return phi(d.select(*phi.in_keys).copy()).get(phi.out_keys[0]).double()

        w = fit_task_weights(
            features(fit),
            fit.get(keys.NEXT_REWARD).double(),
            fit.get(keys.TASK_INDEX) - first,
            l2=cfg.eval.refit_l2,
        )
        w_held = w[held.get(keys.TASK_INDEX) - first]
        pred = (features(held) * w_held).sum(-1, keepdim=True).float()
        out |= _metrics("unseen_refit", pred, held)
    return out


# ------------------------------------------------------------------------------ main
def run(cfg: DictConfig) -> dict[str, float]:
    """Collect / load data, train, evaluate, save; returns the metrics."""
    torch.manual_seed(cfg.seed)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    device = get_device(cfg.device)
    train_all, unseen = get_data(cfg)
    train, seen = split_episodes(
        train_all, holdout_fraction=cfg.data.holdout_fraction, seed=cfg.seed
    )
    print(f"data: {len(train)} train, {len(seen)} seen held-out, {len(unseen)} unseen transitions")
    obs_dim, act_dim = train[keys.OBSERVATION].shape[-1], train[keys.ACTION].shape[-1]
    goal_dim, num_tasks = train[keys.GOAL].shape[-1], int(train[keys.TASK_INDEX].max()) + 1
    model, phi_spec, w_spec = make_model(cfg, obs_dim, act_dim, goal_dim, num_tasks)
    model = model.to(device)
    loss_fn = DecompositionLoss(
        model, p=cfg.loss.p, feature_reg=cfg.loss.feature_reg, weight_reg=cfg.loss.weight_reg
    )
    optim = torch.optim.Adam(loss_fn.parameters(), lr=cfg.optim.lr)
    train, seen, unseen = train.to(device), seen.to(device), unseen.to(device)
    generator = torch.Generator(device=device).manual_seed(cfg.seed)

    # One visible loop: sample -> loss -> step -> log.
    for step in range(1, cfg.optim.steps + 1):
        idx = torch.randint(len(train), (cfg.optim.batch_size,), generator=generator, device=device)
        losses = loss_fn(train[idx])
        objective = sum(v for k, v in losses.items() if k.startswith("loss_"))
        optim.zero_grad()
        objective.backward()
        optim.step()
        if cfg.log_every and (step % cfg.log_every == 0 or step == cfg.optim.steps):
            seen_r2 = reward_metrics(predict(model, seen), seen[keys.NEXT_REWARD])["r2"]
            print(f"step {step:6d}  loss {objective.item():.3e}  seen R^2 {seen_r2:.4f}")

    if isinstance(model, MultiHeadReward):  # stage 2: fresh heads on the frozen phi, by eq. 9
        model.fit_heads(train, l2=cfg.optim.stage2_l2)
    metrics = evaluate(cfg, model, seen, unseen, train)
    metrics |= {"train_transitions": len(train), "unseen_transitions": len(unseen)}
    print("  ".join(f"{k} {v:.4g}" for k, v in metrics.items()))
    if cfg.checkpoint and phi_spec is not None:
        path = save_decomposition(
            cfg.checkpoint,
            method=cfg.method,
            phi_spec=phi_spec,
            phi=model.phi,
            task_weights_spec=w_spec,
            task_weights=getattr(model, "task_weights", None),
            heads=getattr(model, "heads", None),
            metrics=metrics,
        )
        print(f"saved phi / w to {path}")
    return metrics


@hydra.main(config_path=".", config_name="pretrain_features", version_base=None)
def main(cfg: DictConfig) -> None:
    run(cfg)


if __name__ == "__main__":
    main()
