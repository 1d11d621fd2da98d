"""Success per reacher goal over many start poses: where a learning curve's misses are.

    python benchmarks/per_goal.py RUN_DIR..       # measure these runs' checkpoints, rewrite the page
    python benchmarks/per_goal.py --report-only   # only rewrite the page from the saved results

``learning.md`` evaluates one deterministic episode per goal at each point of a curve, so a
seed's held-out success moves in steps of 1/12 and the mean of 3 seeds in steps of 1/36. This
evaluates a trained checkpoint (``RUN_DIR/<agent>/checkpoint``, hand-crafted features or
SAC) on every train and held-out goal from ``POSES`` start poses each (episode ``i`` of a
goal after ``env.set_seed(EVAL_SEED + i)``: poses no learning-curve evaluation starts from),
with the deterministic policy, the run's episode length and the recipe's success rule and
final distance. Results are saved per run in ``docs/results/per_goal.json`` (checkpoints
are not committed: a run measured once stays on the page); the page groups them by method
(the run name without its ``_s<seed>``): per ring of goals the success rate over seeds and
poses, its standard error over seeds, the mean final distance, then every goal.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
from pathlib import Path

import torch

from acsf_torchrl import keys
from acsf_torchrl.envs import (
    REACHER_TEST_GOALS,
    REACHER_TRAIN_GOALS,
    make_multigoal_reacher,
    reacher_episode_success,
    reacher_final_distance,
)
from acsf_torchrl.evaluation import evaluate_episodes
from acsf_torchrl.modules import ReacherL2TaskWeights
from acsf_torchrl.training.run_state import find_checkpoint, load_agent, load_state

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results" / "per_goal.json"
PAGE = ROOT / "docs" / "results" / "per_goal.md"
POSES, EVAL_SEED = 10, 2000
SPLITS = {"train": REACHER_TRAIN_GOALS, "held-out": REACHER_TEST_GOALS}


def method_and_seed(run_name: str) -> tuple[str, int]:
    """``"acsf_metric_ln_s2"`` -> ``("acsf_metric_ln", 2)``, or a ``ValueError``.

    Examples:
        >>> method_and_seed("sac_ln_s0")
        ('sac_ln', 0)
    """
    method, sep, seed = run_name.rpartition("_s")
    if not (sep and method and seed.isdigit()):
        raise ValueError(f"run {run_name!r}: expected a learning-benchmark name <method>_s<seed>.")
    return method, int(seed)


@torch.no_grad()
def measure(run_dir: Path, *, poses: int = POSES) -> dict:
    """Per goal of each split: success rate and mean final distance over ``poses`` episodes."""
    method_and_seed(run_dir.name)  # refused before any rollout
    agent = "sac" if run_dir.name.startswith("sac") else "acsf"
    ckpt = run_dir / agent / "checkpoint"
    found = find_checkpoint(ckpt)
    if found is None:
        raise FileNotFoundError(f"no checkpoint in {ckpt}")
    state = load_state(found)
    features = state["sizes"]["features"]
    if agent == "acsf" and features != "handcrafted":
        raise ValueError(
            f"run {run_dir.name}: features={features!r}; expected handcrafted (or SAC)."
        )
    settings = state["settings"]
    steps = int(settings["env.max_episode_steps"])
    env = make_multigoal_reacher(
        max_episode_steps=steps, frame_skip=int(settings["env.frame_skip"])
    )
    w = ReacherL2TaskWeights() if agent == "acsf" else None
    actor, _, _ = load_agent(ckpt, action_spec=env.action_spec, task_weights=w)
    out = {"frames": state["frames"], "poses": poses, "seed": EVAL_SEED, "splits": {}}
    for split, goals in SPLITS.items():
        rows = []
        for goal in goals:
            m = evaluate_episodes(
                env,
                actor,
                goal=goal,
                num_episodes=poses,
                max_steps=steps,
                seed=EVAL_SEED,
                success_fn=lambda r: reacher_episode_success(r["next", keys.SUCCESS]),
                distance_fn=reacher_final_distance,
            )
            rows.append({"goal": goal.tolist(), **m})
        out["splits"][split] = rows
    return out


def ring(goal: list[float]) -> float:
    return round(math.hypot(*goal), 2)


def summarise(runs: dict[str, dict]) -> dict[str, dict]:
    """Per method: per (split, ring) and per split the success over seeds and poses, its
    standard error over seeds (None with one seed) and the mean final distance."""
    by_method: dict[str, list[dict]] = {}
    for name, result in sorted(runs.items(), key=lambda item: method_and_seed(item[0])):
        by_method.setdefault(method_and_seed(name)[0], []).append(result)
    table = {}
    for method, results in by_method.items():
        cells = {}
        for split in SPLITS:
            groups = {(split, "all"): lambda row: True}
            for r in sorted({ring(row["goal"]) for row in results[0]["splits"][split]}):
                groups[(split, r)] = lambda row, r=r: ring(row["goal"]) == r
            for key, keep in groups.items():
                per_seed = [[row for row in res["splits"][split] if keep(row)] for res in results]
                success = [statistics.mean(row["success"] for row in rows) for rows in per_seed]
                cells[key] = {
                    "success": statistics.mean(success),
                    "stderr": statistics.stdev(success) / math.sqrt(len(success))
                    if len(success) > 1
                    else None,
                    "final_distance": statistics.mean(
                        row["final_distance"] for rows in per_seed for row in rows
                    ),
                }
        first = results[0]
        if bad := [
            r
            for r in results
            if (r["frames"], r["poses"], r["seed"])
            != (first["frames"], first["poses"], first["seed"])
        ]:
            raise ValueError(
                f"method {method!r}: its seeds were measured at different frames, poses or "
                f"evaluation seeds ({[(r['frames'], r['poses'], r['seed']) for r in [first, *bad]]}); "
                "expected one setting per method."
            )
        table[method] = {
            "seeds": len(results),
            **{k: first[k] for k in ("frames", "poses", "seed")},
            "cells": cells,
        }
    return table


def write_page(runs: dict[str, dict], out: Path = PAGE) -> None:
    table = summarise(runs)
    methods = list(table)
    keys_ = list(next(iter(table.values()))["cells"]) if table else []
    lines = [
        "# Success per goal",
        "",
        "Written by `benchmarks/per_goal.py` (its docstring has the method): trained checkpoints",
        "of the learning benchmark's runs, `poses` start poses per goal (seeds from `seed` on),",
        "deterministic policy. A cell is the success rate over seeds and poses, ± its standard",
        "error over seeds where there are several, then the mean final distance to the goal",
        "(success: within 0.05 over the last 10 steps).",
        "",
        "| method | seeds | frames | poses | seed |",
        "|---|---|---|---|---|",
        *(
            f"| {m} | {t['seeds']} | {t['frames'] / 1000:g}k | {t['poses']} | {t['seed']} |"
            for m, t in table.items()
        ),
        "",
        "| split | ring (radius) | " + " | ".join(methods) + " |",
        "|---|---|" + "---|" * len(methods),
    ]
    for split, r in keys_:
        cells = []
        for m in methods:
            c = table[m]["cells"].get((split, r))
            if c is None:
                cells.append("–")
                continue
            err = "" if c["stderr"] is None else f" ± {c['stderr']:.2f}"
            cells.append(f"{c['success']:.2f}{err}, d {c['final_distance']:.3f}")
        lines.append(f"| {split} | {r} | " + " | ".join(cells) + " |")
    lines += ["", "## Every goal", "", "| run | split | goal (x, y) | success | final distance |"]
    lines.append("|---|---|---|---|---|")
    for name, result in sorted(runs.items(), key=lambda item: method_and_seed(item[0])):
        for split, rows in result["splits"].items():
            for row in rows:
                x, y = (round(v, 3) + 0.0 for v in row["goal"])  # no "-0.000"
                lines.append(
                    f"| {name} | {split} | ({x:.3f}, {y:.3f}) | {row['success']:.2f} | "
                    f"{row['final_distance']:.3f} |"
                )
    out.write_text("\n".join(lines) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="*", type=Path, help="run folders with a checkpoint")
    parser.add_argument("--report-only", action="store_true", help="only rewrite the page")
    args = parser.parse_args()
    if args.report_only == bool(args.runs):
        parser.error("pass run folders, or --report-only alone.")
    torch.set_num_threads(1)
    saved = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    for run_dir in args.runs:
        saved[run_dir.name] = measure(run_dir)
        RESULTS.write_text(json.dumps(saved, indent=1) + "\n")  # each run kept as it finishes
        print(f"measured {run_dir.name}", flush=True)
    write_page(saved)
    print(f"wrote {PAGE}")


if __name__ == "__main__":
    main()
