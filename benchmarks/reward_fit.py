"""How well learned ``phi . w(g)`` fits the true reward where the agents actually go.

    python benchmarks/reward_fit.py            # after benchmarks/learning.py; writes docs/results/reward_fit.md

``pretrain_features.py`` scores its reward model on held-out episodes of its own expert /
random mixture. An actor that maximises ``phi . w`` goes elsewhere: this scores each learned
feature checkpoint of the learning benchmark on the replay buffers of its 100k-frame runs
(the transitions each agent collected, with the env's true reward), in windows of frames, and
close to the goal, where success is decided. The replay is read through the checkpoint
format's own reader (``acsf_torchrl.checkpoint.load_replay``: verified, never unpickled).
Checkpoints are not committed: each run's rows are saved beside it as ``reward_fit.json``
(committed), and the page is built from those files, so a later checkout keeps them.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

import learning_plan
import torch
from learning_plan import FEATURE_DIM, features_ckpt
from tensordict import TensorDict

from acsf_torchrl.checkpoint import find_run_checkpoint, load_replay, load_run_checkpoint
from acsf_torchrl.objectives import load_decomposition

FAMILIES = ("reacher", "reacher_large")
RUNS = (
    "acsf_learned_metric_ln_s0",
    "acsf_learned_large_metric_ln_s0",
    "acsf_learned_large_online_metric_ln_s0",
    "acsf_learned_large_residual_metric_ln_s0",
    "acsf_metric_ln_s0",
)
# Meta-World: (run, agent) replays scored with both pretrainings, per task
MW_FAMILIES = ("metaworld", "metaworld_large", "metaworld_goals", "metaworld_noisy")
MW_RUNS = (
    ("mw_acsf_learned_metric_ln_s0", "acsf"),
    ("mw_acsf_noisy_metric_ln_s0", "acsf"),
    ("mw_acsf_online_metric_ln_s0", "acsf"),
    ("mw_acsf_online_metric_ln_s1", "acsf"),
    ("mw_acsf_residual_metric_ln_s0", "acsf"),
    ("mw_acsf_residual_metric_ln_s1", "acsf"),
    ("mw_sac_ln_s0", "sac"),
    ("mw_sac_ln_s1", "sac"),
)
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


ONLINE = "online phi, final"  # a features_online run's own phi, as its checkpoint saved it


@torch.no_grad()
def predict(family: str, replay: TensorDict, phi_state=None) -> tuple[torch.Tensor, torch.Tensor]:
    """``phi . w(g)`` of ``family``'s checkpoint on every transition (with ``phi_state``: that
    phi's weights instead, e.g. a ``features_online`` run's), and the true reward."""
    phi, w, _ = load_decomposition(features_ckpt(family), feature_dim=FEATURE_DIM[family])
    if phi_state is not None:
        phi.load_state_dict(phi_state)
    td = w(phi(replay.clone()))
    predicted = (td["next", "features"] * td["task_weights"]).sum(-1)
    return predicted, replay["next", "reward"].squeeze(-1)


def r2(predicted: torch.Tensor, reward: torch.Tensor) -> float:
    return float(1 - ((predicted - reward) ** 2).mean() / reward.var())


def corr(predicted: torch.Tensor, reward: torch.Tensor) -> float:
    return float(torch.corrcoef(torch.stack([predicted, reward]))[0, 1])


def fit(family: str, replay: TensorDict, phi_state=None) -> list[dict]:
    predicted, reward = predict(family, replay, phi_state)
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


def fit_metaworld(family: str, replay: TensorDict, phi_state=None) -> list[dict]:
    """Per window and task: R^2, and the correlation over the task's top ``TOP`` rewards."""
    predicted, reward = predict(family, replay, phi_state)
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
                    "mean_predicted": float(p.mean()),
                    "mean_reward": float(r.mean()),
                }
            )
    return rows


def _num(value: float) -> str:
    return "–" if math.isnan(value) else f"{value:.2f}"


def measure(run: str, agent: str, families: tuple[str, ...], fit_fn) -> list[dict] | None:
    """Rows of ``fit_fn`` per family on ``run``'s replay, saved as ``reward_fit.json``; the
    saved rows when the replay is gone; None when neither is there."""
    saved = learning_plan.RUNS / run / "reward_fit.json"
    replay = read_replay(learning_plan.RUNS / run / agent / "checkpoint")
    if replay is None:
        return json.loads(saved.read_text()) if saved.is_file() else None
    rows = []
    for family in families:
        if features_ckpt(family).is_file():
            rows += [{"features": family, **row} for row in fit_fn(family, replay)]
    state = load_run_checkpoint(
        find_run_checkpoint(learning_plan.RUNS / run / agent / "checkpoint"), allow_unverified=True
    )
    method = learning_plan.METHODS[run.rsplit("_s", 1)[0]]
    if "phi" in state and method.learned is not None:  # features_online: phi trained in the run
        rows += [
            {"features": ONLINE, **row}
            for row in fit_fn(method.learned, replay, phi_state=state["phi"])
        ]
    saved.write_text(json.dumps(rows, indent=1) + "\n")
    return rows


def metaworld_lines() -> list[str]:
    lines = [
        "",
        "## Meta-World reach + door-close",
        "",
        "The same for the Meta-World pretrainings (`learning_plan.FEATURES`, all D = 16, 80 %",
        "expert episodes unless said: `metaworld` = 4 goals per task, 20 episodes each, 5000",
        "steps; `metaworld_large` = the pretraining recipe's defaults, 4 goals, 50 episodes,",
        "10000 steps; `metaworld_goals` = 40 goals, 10 episodes each; `metaworld_noisy` = the",
        "same with 50 % expert episodes, action noise 0.3 on both policies and 150-step",
        "episodes) on the replays of the 100k-frame Meta-World runs, and, for the",
        f"`features_online` run, its own phi as trained (`{ONLINE}`), per task (the goal's",
        "task one-hot); the correlation is over the",
        f"top {TOP:.0%} of each task's rewards in the window, where success is decided (–:",
        "those rewards are all equal).",
        "",
        "| replay of | features | frames | task | R^2 | corr top rewards | mean phi . w | mean r |",
        "|---|---|---|---|---|---|---|---|",
    ]
    found = False
    for run, agent in MW_RUNS:
        for row in measure(run, agent, MW_FAMILIES, fit_metaworld) or []:
            found = True
            lines.append(
                f"| `{run}` | `{row['features']}` | {row['frames']} | {row['task']} | "
                f"{row['r2']:.3f} | {_num(row['top_corr'])} | {row['mean_predicted']:.2f} | "
                f"{row['mean_reward']:.2f} |"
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
        for row in measure(run, "acsf", FAMILIES, fit) or []:
            lines.append(
                f"| `{run}` | `{row['features']}` | {row['frames']} | {row['r2']:.3f} | "
                f"{_num(row['near_corr'])} |"
            )
    lines += metaworld_lines()
    out = learning_plan.RESULTS / "reward_fit.md"
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
