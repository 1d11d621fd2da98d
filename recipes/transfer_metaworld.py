"""Few-shot transfer to Meta-World reach-wall-v3: fine-tuning a reach + door-close agent vs scratch.

    python recipes/metaworld_multitask.py agent=both            # pretrain ACSF and SAC first
    python recipes/transfer_metaworld.py pretrained_dir=<that run_dir>

The paper's appendix A.3 found fine-tuning to the reacher-with-a-wall unstable. For each arm
(``acsf`` / ``sac`` x ``finetune`` / ``scratch``) this trains ``finetune.frames`` env steps on
reach-wall with the shared loop (:func:`acsf_torchrl.training.loop.train`) and evaluates reach-wall and
door-close (forgetting) as it goes. reach-wall takes the one-hot slot of ``new_task_slot``
(reach), so the pretrained networks' input sizes fit. A fine-tuned arm starts from the
pretrained checkpoint (``finetune.keep_replay`` keeps or drops its replay buffer; the random
warm-up is skipped, the policy acts from the first step) and is evaluated once before training:
the zero-shot point of its curve. Config: ``transfer_metaworld.yaml`` beside this file.

Agents pretrained in separate folders with different settings (the learning benchmark's) take
``pretrained.<agent>=`` and ``per_agent.<agent>`` (merged into that agent's arms); the page
``docs/results/transfer_metaworld.md`` comes from the default critic on learned features with
the reward's residual as one more feature and standardised inputs (the learning benchmark's
``mw_acsf_residual_metric_ln_stdin``), against SAC with the same layer norm and inputs, 100k
frames each, then 15k on the new task (a fine-tuned arm resumes its checkpoint: its settings,
the learning benchmark's pins among them, must be the ones it was written with, and
``features_checkpoint`` the path its pretraining recorded)::

    python recipes/transfer_metaworld.py run_dir=benchmarks/runs/transfer_metaworld_stdin_s0 \
        pretrained.acsf=benchmarks/runs/mw_acsf_residual_metric_ln_stdin_s0/acsf \
        pretrained.sac=benchmarks/runs/mw_sac_ln_stdin_s0/sac finetune.frames=15000 \
        features=learned features_residual=true feature_dim=16 \
        features_checkpoint=<the absolute path learning.py gave>/metaworld_large_joint_s0.pt \
        +per_agent.sac.features=reward +per_agent.sac.features_residual=false \
        +per_agent.sac.feature_dim=8 +per_agent.sac.features_checkpoint=null threads=1 \
        optim.fused=false replay_buffer.batches_per_call=1 loss.deactivate_vmap=false \
        optim.tau=0.005  # after learning.py
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig, OmegaConf

from acsf_torchrl.checkpoint import save_run_checkpoint
from acsf_torchrl.envs import make_metaworld
from acsf_torchrl.training.agent import TaskSetup, get_device
from acsf_torchrl.training.config import validate_config
from acsf_torchrl.training.loop import train
from acsf_torchrl.training.metaworld import metaworld_setup
from acsf_torchrl.training.records import append_csv, read_csv
from acsf_torchrl.training.run_state import find_checkpoint, load_agent, load_state


def new_task_setup(cfg: DictConfig, device: torch.device) -> tuple[TaskSetup, tuple]:
    """metaworld_multitask's setup with the new task in its slot, training on the new task only."""
    tasks = list(cfg.env.tasks)
    tasks[cfg.new_task_slot] = cfg.new_task
    cfg = OmegaConf.merge(cfg, {"env": {"tasks": tasks}})
    setup = metaworld_setup(cfg, device, recipes=Path(__file__).parent)

    def make_train_env():
        return make_metaworld(
            tuple(tasks),
            task=cfg.new_task,
            seed=cfg.seed,
            device="cpu",  # as metaworld_setup's: the collector moves its data to the device
            max_episode_steps=cfg.env.max_episode_steps,
        )

    return dataclasses.replace(setup, make_train_env=make_train_env), tuple(tasks)


def start_from_pretrained(src: Path, dst: Path, *, keep_replay: bool) -> int:
    """Copies a pretrained checkpoint to ``dst`` (optionally without its replay); returns its frames."""
    found = find_checkpoint(src)
    if found is None:
        raise FileNotFoundError(
            f"no pretrained checkpoint in {src}: run metaworld_multitask.py first."
        )
    if keep_replay:
        shutil.copytree(found, dst)  # the manifest comes along and still verifies
        return int(load_state(dst)["frames"])
    state = load_state(found)
    save_run_checkpoint(dst, state)  # no replay buffer: an empty one on resume
    return int(state["frames"])


def curve(path: Path, task: str, offset: int) -> list[tuple[int, float]]:
    rows = [r for r in read_csv(path) if r["split"] == task] if path.exists() else []
    return [(int(r["frames"]) - offset, float(r["success"])) for r in rows]


def agent_config(cfg: DictConfig, agent: str) -> DictConfig:
    """``cfg`` with ``per_agent[agent]`` merged in: the settings that agent's pretraining ran with."""
    if agent not in cfg.pretrained:
        raise ValueError(f"agent {agent!r}: expected one of {sorted(cfg.pretrained)}.")
    merged = OmegaConf.merge(cfg, cfg.per_agent.get(agent) or {})
    validate_config(merged)
    return merged


@hydra.main(version_base="1.3", config_path=".", config_name="transfer_metaworld")
def main(cfg: DictConfig) -> None:
    validate_config(cfg)
    torch.set_num_threads(cfg.threads)
    device = get_device(cfg.device)
    run_dir = Path(cfg.run_dir)
    arms = [arm.split("_") for arm in cfg.arms]
    if bad := [
        arm
        for arm, parts in zip(cfg.arms, arms, strict=True)
        if len(parts) != 2 or parts[1] not in ("finetune", "scratch")
    ]:
        raise ValueError(f"arms {bad}: expected <acsf|sac>_<finetune|scratch>.")
    configs = {agent: agent_config(cfg, agent) for agent, _ in arms}  # all refused before any run
    curves: dict[str, dict[str, list]] = {}
    tasks = ()
    for arm, (agent, mode) in zip(cfg.arms, arms, strict=True):
        agent_cfg = configs[agent]
        setup, tasks = new_task_setup(agent_cfg, device)
        out = run_dir / arm
        offset, arm_cfg = 0, OmegaConf.merge(agent_cfg, {"resume": False})
        if mode == "finetune":
            offset = start_from_pretrained(
                Path(agent_cfg.pretrained[agent]) / "checkpoint",
                out / "checkpoint",
                keep_replay=cfg.finetune.keep_replay,
            )
            actor, _, _ = load_agent(
                out / "checkpoint",
                action_spec=setup.make_train_env().action_spec,
                task_weights=setup.task_weights,
                device=device,
            )
            for split, result in setup.evaluate(actor).items():  # the zero-shot point
                append_csv(out / "eval.csv", {"frames": offset, "split": split, **result})
            arm_cfg = OmegaConf.merge(agent_cfg, {"resume": True})
        arm_cfg.collector.total_frames = offset + cfg.finetune.frames
        train(arm_cfg, agent, out, setup, record=agent_cfg)
        curves[arm] = {task: curve(out / "eval.csv", task, offset) for task in tasks}
    write_results(cfg, configs, curves, tasks, run_dir)


def write_results(
    cfg: DictConfig, configs: dict[str, DictConfig], curves: dict, tasks: tuple, run_dir: Path
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(tasks), figsize=(5 * len(tasks), 3.5), squeeze=False)
    for ax, task in zip(axes[0], tasks, strict=True):
        for arm, per_task in curves.items():
            points = per_task[task]
            ax.plot([f for f, _ in points], [s for _, s in points], marker="o", label=arm)
        ax.set(title=task, xlabel="frames on the new task", ylabel="success")
        ax.grid(alpha=0.3)
        ax.legend()
    out = Path(cfg.results)
    out.parent.mkdir(parents=True, exist_ok=True)
    plot = out.with_suffix(".png")
    fig.tight_layout()
    fig.savefig(plot, dpi=100)
    plt.close(fig)
    lines = [
        "# Few-shot transfer to Meta-World reach-wall-v3",
        "",
        f"Written by `recipes/transfer_metaworld.py`. Pretrained on {list(cfg.env.tasks)}: "
        + "; ".join(
            f"{agent} `{c.pretrained[agent]}` (features={c.features}"
            + (f", features_online={c.features_online}" if agent == "acsf" else "")
            + (f", features_residual={c.features_residual}" if agent == "acsf" else "")
            + (f", psi_loss={c.loss.psi_loss}" if agent == "acsf" else "")
            + f", layer_norm={c.network.layer_norm})"
            for agent, c in configs.items()
        )
        + f". {cfg.finetune.frames} frames on {cfg.new_task} (in slot {cfg.new_task_slot}); "
        f"keep_replay={cfg.finetune.keep_replay}; seed {cfg.seed}; "
        f"{cfg.eval.episodes_per_task} evaluation episodes per task and point.",
        "",
        f"![curves]({plot.name})",
        "",
        "| arm | task | success at frames (on the new task) |",
        "|---|---|---|",
    ]
    for arm, per_task in curves.items():
        for task, points in per_task.items():
            cells = ", ".join(f"{f}: {s:.2f}" for f, s in points)
            lines.append(f"| {arm} | {task} | {cells} |")
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out} and {plot} (runs in {run_dir})")


if __name__ == "__main__":
    main()
