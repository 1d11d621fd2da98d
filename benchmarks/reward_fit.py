"""How well learned ``phi . w(g)`` fits the true reward where the agents actually go.

    python benchmarks/reward_fit.py            # after benchmarks/learning.py; writes docs/results/reward_fit.md

``pretrain_features.py`` scores its reward model on held-out episodes of its own expert /
random mixture. An actor that maximises ``phi . w`` goes elsewhere: this scores each learned
feature checkpoint of the learning benchmark on the replay buffers of its 100k-frame runs
(the transitions each agent collected, with the env's true reward), in windows of frames, and
close to the goal, where success is decided. The replay is read through the checkpoint
format's own reader (``acsf_torchrl.checkpoint.load_replay``: verified, never unpickled).
"""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

import learning_plan
import torch
from learning_plan import FEATURE_DIM, features_ckpt
from tensordict import TensorDict

from acsf_torchrl.checkpoint import find_run_checkpoint, load_replay
from acsf_torchrl.objectives import load_decomposition

FAMILIES = ("reacher", "reacher_large")
RUNS = ("acsf_learned_metric_ln_s0", "acsf_learned_large_metric_ln_s0", "acsf_metric_ln_s0")
# Meta-World: (run, agent) replays scored with both pretrainings, per task
MW_FAMILIES = ("metaworld", "metaworld_large")
MW_RUNS = (("mw_acsf_learned_metric_ln_s0", "acsf"), ("mw_sac_ln_s0", "sac"))
MW_TASKS = learning_plan.MW_SPLITS  # the goal's first entries are the task one-hot, in this order
TOP = 0.1  # Meta-World's "where success is decided": the top tenth of each task's rewards
WINDOWS = ((0, 20_000), (20_000, 50_000), (50_000, 100_000))
NEAR = 0.1  # "close to the goal": twice the success radius
KEYS = (("observation",), ("action",), ("goal",), ("next", "observation"), ("next", "reward"))


def read_replay(ckpt_dir: Path) -> TensorDict | None:
    """The replay's transitions (the keys phi and w read, and the reward), or None without one."""
    found = find_run_checkpoint(ckpt_dir, allow_unverified=True)
    if found is None:
        return None
    replay = load_replay(found, allow_unverified=True)
    return replay.select(*KEYS) if len(replay) else None


@torch.no_grad()
def predict(family: str, replay: TensorDict) -> tuple[torch.Tensor, torch.Tensor]:
    """``phi . w(g)`` of ``family``'s checkpoint on every transition, and the true reward."""
    phi, w, _ = load_decomposition(features_ckpt(family), feature_dim=FEATURE_DIM[family])
    td = w(phi(replay.clone()))
    predicted = (td["next", "features"] * td["task_weights"]).sum(-1)
    return predicted, replay["next", "reward"].squeeze(-1)


def r2(predicted: torch.Tensor, reward: torch.Tensor) -> float:
    return float(1 - ((predicted - reward) ** 2).mean() / reward.var())


def corr(predicted: torch.Tensor, reward: torch.Tensor) -> float:
    return float(torch.corrcoef(torch.stack([predicted, reward]))[0, 1])


def fit(family: str, replay: TensorDict) -> list[dict]:
    predicted, reward = predict(family, replay)
    distance = (-reward).clamp(min=0).sqrt()  # the reacher's reward is -||finger - goal||^2
    rows = []
    for lo, hi in WINDOWS:
        p, r, d = predicted[lo:hi], reward[lo:hi], distance[lo:hi]
        near = d < NEAR
        rows.append(
            {
                "frames": f"{lo // 1000}k-{hi // 1000}k",
                "r2": r2(p, r),
                "near_corr": corr(p[near], r[near]),
            }
        )
    return rows


def fit_metaworld(family: str, replay: TensorDict) -> list[dict]:
    """Per window and task: R^2, and the correlation over the task's top ``TOP`` rewards."""
    predicted, reward = predict(family, replay)
    task = replay["goal"][:, : len(MW_TASKS)].argmax(-1)
    rows = []
    for lo, hi in WINDOWS:
        for i, name in enumerate(MW_TASKS):
            mine = task[lo:hi] == i
            p, r = predicted[lo:hi][mine], reward[lo:hi][mine]
            if len(r) < 10:
                continue
            top = r >= r.quantile(1 - TOP)
            rows.append(
                {
                    "frames": f"{lo // 1000}k-{hi // 1000}k",
                    "task": name,
                    "r2": r2(p, r),
                    "top_corr": corr(p[top], r[top]),
                }
            )
    return rows


def metaworld_lines() -> list[str]:
    lines = [
        "",
        "## Meta-World reach + door-close",
        "",
        "The same for the Meta-World pretrainings (`metaworld` = 20 episodes per train goal and",
        "task, 5000 steps; `metaworld_large` = the pretraining recipe's defaults, 50 episodes,",
        "10000 steps; both D = 16) on the replays of the 100k-frame Meta-World runs, per task",
        f"(the goal's task one-hot); the correlation is over the top {TOP:.0%} of each task's",
        "rewards in the window, where success is decided.",
        "",
        "| replay of | features | frames | task | R^2 | corr top rewards |",
        "|---|---|---|---|---|---|",
    ]
    found = False
    for run, agent in MW_RUNS:
        replay = read_replay(learning_plan.RUNS / run / agent / "checkpoint")
        if replay is None:
            print(f"skipped {run}: no replay")
            continue
        for family in MW_FAMILIES:
            if not features_ckpt(family).is_file():
                continue
            for row in fit_metaworld(family, replay):
                found = True
                lines.append(
                    f"| `{run}` | `{family}` | {row['frames']} | {row['task']} | "
                    f"{row['r2']:.3f} | {row['top_corr']:.2f} |"
                )
    return lines if found else []


def main() -> None:
    torch.set_num_threads(1)
    lines = [
        "# Learned reward on the agents' own transitions",
        "",
        "Written by `benchmarks/reward_fit.py` (do not edit by hand). For each learned feature",
        "checkpoint of the learning benchmark (`benchmarks/learning_plan.py` `FEATURES`: `reacher` =",
        "20 episodes per train goal, 5000 steps, D = 4; `reacher_large` = 50 episodes, 10000 steps,",
        "D = 8; both the joint decomposition of eq. 11, seed 0) and each run's replay buffer (100k",
        "transitions collected by that agent, true reward `-||finger - goal||^2`): R^2 of",
        "`phi . w(g)` against the reward, its correlation with the reward within",
        f"{NEAR} of the goal (twice the success radius), where success is decided.",
        "",
        "| replay of | features | frames | R^2 | corr near goal |",
        "|---|---|---|---|---|",
    ]
    for run in RUNS:
        folder = learning_plan.RUNS / run / "acsf" / "checkpoint"
        replay = read_replay(folder)
        if replay is None:
            print(f"skipped {run}: no replay in {folder}")
            continue
        for family in FAMILIES:
            if not features_ckpt(family).is_file():
                continue
            for row in fit(family, replay):
                lines.append(
                    f"| `{run}` | `{family}` | {row['frames']} | {row['r2']:.3f} | "
                    f"{row['near_corr']:.2f} |"
                )
    lines += metaworld_lines()
    out = learning_plan.RESULTS / "reward_fit.md"
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
