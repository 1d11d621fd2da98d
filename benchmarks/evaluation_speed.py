"""Batched vs one-by-one evaluation on the reacher: the same episodes, and their wall time.

    python benchmarks/evaluation_speed.py RUN_DIR   # measure RUN_DIR/acsf's checkpoint, rewrite the page
    python benchmarks/evaluation_speed.py --report-only

The reacher recipe evaluates each split's episodes (``eval.episodes_per_goal`` start poses per
goal, the goals tiled, episode ``i`` from ``eval.seed + i``) one after another
(``eval.batched=false``: every benchmark row) or all at once in one batched env whose env ``i``
is seeded as episode ``i`` (``eval.batched=true``, the default). This runs both on a trained
actor for 1, 3 and 10 poses per goal: their success must be equal and their returns equal up to
float rounding (the actor acts on a batch of states). Results are saved in
``docs/results/evaluation_speed.json`` (checkpoints are not committed); times are of one
process on a shared machine, so compare within a row.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from acsf_torchrl.envs import make_multigoal_reacher
from acsf_torchrl.evaluation import evaluate_reacher, reacher_evaluation_goals
from acsf_torchrl.modules import ReacherL2Features, ReacherL2TaskWeights
from acsf_torchrl.training.run_state import load_agent

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
POSES = (1, 3, 10)
EVAL_SEED, STEPS = 1000, 100  # the recipe's eval.seed and env.max_episode_steps


def measure(run_dir: Path) -> dict:
    """Both evaluations of ``run_dir``'s ACSF actor, per pose count and split."""
    spec = make_multigoal_reacher("train").action_spec
    actor, _, _ = load_agent(
        run_dir / "acsf" / "checkpoint",
        action_spec=spec,
        task_weights=ReacherL2TaskWeights(),
        phi=ReacherL2Features(),
    )
    out = {}
    for poses in POSES:
        for split, goals in reacher_evaluation_goals(poses).items():
            row = {"episodes": len(goals)}
            for mode, num_envs in (("one_by_one", None), ("batched", len(goals))):
                env = make_multigoal_reacher(split, num_envs=num_envs, max_episode_steps=STEPS)
                start = time.perf_counter()
                row[mode] = evaluate_reacher(env, actor, goals, max_steps=STEPS, seed=EVAL_SEED)
                row[mode]["seconds"] = time.perf_counter() - start
            out[f"{poses}/{split}"] = row
    return out


def report(results: dict) -> str:
    """The page: one row per run, pose count and split."""
    lines = [
        "# Batched vs one-by-one evaluation (the reacher recipe)",
        "",
        "Written by `benchmarks/evaluation_speed.py` from `evaluation_speed.json`. Each row",
        "evaluates a trained actor's split one episode after another (`eval.batched=false`)",
        "and all at once in one batched env (`eval.batched=true`), from the same seeded starts",
        "(episodes of 100 steps). Success is per episode, so it must agree exactly; returns",
        "differ by the float rounding of the actor acting on a batch of states.",
        "",
        "| run | poses / split | episodes | one by one (s) | batched (s) | speed-up | success"
        " (both) | return, one by one | abs return difference |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for run, rows in sorted(results.items()):
        for key, row in rows.items():
            one, batched = row["one_by_one"], row["batched"]
            success = (
                f"{one['success']:.3f}"
                if one["success"] == batched["success"]
                else f"**{one['success']:.3f} vs {batched['success']:.3f}**"
            )
            lines.append(
                f"| {run} | {key} | {row['episodes']} | {one['seconds']:.1f} |"
                f" {batched['seconds']:.1f} | {one['seconds'] / batched['seconds']:.1f}x |"
                f" {success} | {one['return']:.4f} |"
                f" {abs(one['return'] - batched['return']):.1e} |"
            )
    return "\n".join([*lines, ""])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="*", type=Path, help="reacher run folders with acsf/")
    parser.add_argument("--report-only", action="store_true", help="only rewrite the page")
    args = parser.parse_args()
    path = RESULTS / "evaluation_speed.json"
    results = json.loads(path.read_text()) if path.is_file() else {}
    if not args.report_only:
        torch.set_num_threads(1)  # as the recipe runs (threads=1)
        for run in args.runs:
            results[run.name] = measure(run)
        path.write_text(json.dumps(results, indent=1) + "\n")
    (RESULTS / "evaluation_speed.md").write_text(report(results))


if __name__ == "__main__":
    main()
