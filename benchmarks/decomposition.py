"""Reward-decomposition benchmark (paper Figure 5): every method on seen and unseen goals.

Runs ``recipes/pretrain_features.py`` (in process, one training at a time) for each
env x method x seed and writes ``docs/results/decomposition.md`` after every run. Raw
numbers go to ``docs/results/decomposition.json``; a run already there is skipped, so
an interrupted benchmark resumes where it stopped. Datasets are collected once per
env and seed and cached under ``--work``.

    python benchmarks/decomposition.py                      # reacher, and Meta-World if installed
    python benchmarks/decomposition.py --envs reacher --seeds 0 1 2 --steps 8000
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import statistics
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

from hydra import compose, initialize_config_dir

ROOT = Path(__file__).resolve().parents[1]
RECIPES = ROOT / "recipes"
METHODS = {
    "reacher": ("joint", "fixed_phi", "fixed_w", "stagewise", "mlp_goal", "mlp_no_goal"),
    "metaworld": ("joint", "stagewise", "mlp_goal", "mlp_no_goal"),
}
LABELS = {
    "joint": "joint phi(s,a,s') . w(g), eq. 11 (ACSF)",
    "fixed_phi": "hand-crafted phi (eq. 8) + regressed w(g)",
    "fixed_w": "hand-crafted w (eq. 8) + regressed phi",
    "stagewise": "stage-wise multi-head (Barreto et al. 2020)",
    "mlp_goal": "joint-head MLP on (s,a,s',g)",
    "mlp_no_goal": "joint-head MLP on (s,a,s'), no goal",
}


def load_recipe():
    spec = importlib.util.spec_from_file_location("pretrain_features", RECIPES / "pretrain_features.py")  # fmt: skip
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def env_overrides(env: str, args: argparse.Namespace) -> list[str]:
    if env == "reacher":
        return ["env.name=reacher", f"model.feature_dim={args.reacher_dim}"]
    return ["env.name=metaworld", f"model.feature_dim={args.metaworld_dim}"]


def stats(values: list[float], fmt: str = ".4f") -> str:
    values = [v for v in values if v == v]  # drop NaN
    if not values:
        return "n/a"
    if len(values) == 1:
        return f"{values[0]:{fmt}}"
    return f"{statistics.mean(values):{fmt}} ± {statistics.stdev(values):{fmt}}"


def write_table(results: dict, args: argparse.Namespace, path: Path) -> None:
    lines = [
        "# Reward decomposition: R^2 of the predicted reward on seen and unseen goals",
        "",
        "Written by `benchmarks/decomposition.py` (do not edit by hand). Each method is trained",
        "by `recipes/pretrain_features.py` on an expert / random mixture "
        f"(expert share {args.expert_share}, action noise 0.1 on the random part),",
        f"{args.steps} Adam steps of batch 256, lr 1e-3; mean ± std over the seeds listed.",
        "",
        "- **seen**: held-out episodes (20%) of the training goals / tasks.",
        "- **unseen, zero-shot**: episodes of held-out goals, `w(g)` from the goal alone. The",
        "  stage-wise model has no goal input: it uses the head of the nearest training goal.",
        "  The MLP without goal predicts the same reward for every goal.",
        "- **unseen, eq. 9 refit**: `w` of each unseen goal fitted by least squares (eq. 9) on half",
        "  of its episodes with the learned phi, scored on the other half (the same episodes as",
        "  zero-shot). Few-shot, needs rewards of the new goal; n/a without a phi.",
        "",
        "Reacher: 8 training goals, 12 held-out goals (`REACHER_TRAIN_GOALS` / `REACHER_TEST_GOALS`),",
        f"{args.episodes} episodes per training goal, {args.test_episodes} per held-out goal, 100 steps each,",
        f"D = {args.reacher_dim}. Meta-World: reach-v3 + door-close-v3 jointly (goal = task one-hot + goal xyz),",
        "one fixed goal per task per env seed: seen goals from env seeds 0-3, unseen from 100-101,",
        f"same episode counts, 100 steps each, D = {args.metaworld_dim}. Train transitions: after",
        "holding out the seen-goal episodes.",
        "",
        "| env | method | seeds | train transitions | seen R^2 | unseen R^2 (zero-shot) | unseen R^2 (eq. 9 refit) | seen MSE | unseen MSE (zero-shot) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for env, methods in METHODS.items():
        for method in methods:
            runs = [r for k, r in results.items() if k.startswith(f"{env}/{method}/")]
            if not runs:
                continue
            seeds = ",".join(str(r["seed"]) for r in runs)

            def get(name: str, runs: list = runs) -> list[float]:
                return [r.get(name, float("nan")) for r in runs]

            lines.append(
                f"| {env} | {LABELS[method]} | {seeds} | {int(runs[0]['train_transitions'])} "
                f"| {stats(get('seen_r2'))} | {stats(get('unseen_r2'))} | {stats(get('unseen_refit_r2'))} "
                f"| {stats(get('seen_mse'), '.2e')} | {stats(get('unseen_mse'), '.2e')} |"
            )
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", nargs="+", default=["reacher", "metaworld"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    parser.add_argument(
        "--methods", nargs="+", default=None, help="subset of methods (default: all)"
    )
    parser.add_argument("--steps", type=int, default=4000, help="gradient steps per run")
    parser.add_argument("--episodes", type=int, default=20, help="episodes per training goal")
    parser.add_argument("--test-episodes", type=int, default=6, help="episodes per unseen goal")
    parser.add_argument("--expert-share", type=float, default=0.8)
    parser.add_argument("--reacher-dim", type=int, default=4)
    parser.add_argument("--metaworld-dim", type=int, default=8)
    parser.add_argument("--work", type=Path, default=ROOT / "benchmarks" / "runs" / "decomposition")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "results" / "decomposition.md")
    args = parser.parse_args()

    results_path = args.out.with_suffix(".json")
    results = json.loads(results_path.read_text()) if results_path.is_file() else {}
    recipe = load_recipe()
    for env in args.envs:
        if env == "metaworld" and importlib.util.find_spec("acsf_torchrl.envs.metaworld") is None:
            print("Meta-World env not available: skipping it")
            continue
        for seed in args.seeds:
            for method in METHODS[env]:
                if args.methods is not None and method not in args.methods:
                    continue
                key = f"{env}/{method}/s{seed}"
                if key in results:
                    continue
                overrides = [
                    *env_overrides(env, args),
                    f"method={method}",
                    f"seed={seed}",
                    f"optim.steps={args.steps}",
                    f"data.episodes_per_task={args.episodes}",
                    f"data.test_episodes_per_task={args.test_episodes}",
                    f"data.expert_share={args.expert_share}",
                    f"data.path={args.work / f'data_{env}_e{args.episodes}x{args.test_episodes}_s{seed}'}",
                    f"checkpoint={args.work / args.out.stem / f'{env}_{method}_s{seed}.pt'}",
                    "data.progress=false",
                    "log_every=0",
                    "threads=1",
                ]
                with initialize_config_dir(config_dir=str(RECIPES), version_base=None):
                    cfg = compose("pretrain_features", overrides)
                print(f"== {key}", flush=True)
                start = time.time()
                metrics = recipe.run(cfg)
                results[key] = metrics | {"seed": seed, "seconds": time.time() - start}
                results_path.parent.mkdir(parents=True, exist_ok=True)
                results_path.write_text(json.dumps(results, indent=1))
                write_table(results, args, args.out)
    write_table(results, args, args.out)


if __name__ == "__main__":
    main()
