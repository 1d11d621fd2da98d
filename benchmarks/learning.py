"""Learning benchmark: ACSF vs goal-conditioned SAC on the multi-goal reacher (and Meta-World).

    python benchmarks/learning.py                 # run (or resume) every planned run, in order
    python benchmarks/learning.py --report-only   # only rewrite docs/results/learning.md + PNGs
    python benchmarks/learning.py --list          # print the plan and what is done

Every run is the recipe (``recipes/multigoal_reacher.py``) in its own subprocess, one at a
time (the machine has 2 cores), with its own ``run_dir`` under ``benchmarks/runs/``. A run
whose final evaluation row exists is skipped; a run with a checkpoint but no final row is
resumed (``resume=true``); so the whole benchmark can be killed at any point and continued
in a later session by starting it again. Extending a budget (a later stage, e.g. 30k -> 100k
frames) resumes the same run from its last checkpoint with a larger ``collector.total_frames``.
After every run the report (tables of return and success on train and held-out goals at
fixed frame counts, mean and std over seeds, and learning-curve PNGs) is regenerated from
all ``eval.csv`` files found.

The run order is chosen so that an interrupted benchmark still compares something: every
method gets seed 0 before any gets seed 1, the main comparison comes before the ablations
(except one twin-rule run placed early, see ``plan``), and short budgets come before long
ones. ``--list`` prints the order.
"""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
import time

# the plan and the report live beside this script (benchmarks/ is sys.path[0] when it runs)
import learning_plan
from learning_order import plan
from learning_plan import (
    ABLATIONS,
    ACSF,
    ACSF_LEARNED,
    FEATURE_DIM,
    FEATURES,
    MW_METHODS,
    PRETRAIN_RECIPE,
    ROOT,
    SAC,
    Run,
    features_ckpt,
)
from learning_report import write_report
from learning_results import FAILED_PRETRAIN, frames_done, unavailable
from plan_cli import plan_parser

PYTHON = sys.executable
# extra Hydra overrides given to every recipe run (the smoke test shrinks the schedule with them)
EXTRA_OVERRIDES: list[str] = []
PRETRAIN_OVERRIDES: list[str] = []


# ------------------------------------------------------------------------------ running
def pretrain_features(family: str, log) -> bool:
    """Writes ``features_ckpt(family)`` with ``recipes/pretrain_features.py``; True if it exists."""
    ckpt = features_ckpt(family)
    if ckpt.is_file():
        return True
    if family in FAILED_PRETRAIN or not PRETRAIN_RECIPE.is_file():
        FAILED_PRETRAIN.add(family)
        return False
    ckpt.parent.mkdir(parents=True, exist_ok=True)
    cmd = [
        PYTHON,
        str(PRETRAIN_RECIPE),
        "method=joint",
        "seed=0",
        "data.progress=false",
        f"checkpoint={ckpt}",
        f"hydra.run.dir={ckpt.parent / ('hydra_' + family)}",
        *FEATURES[family],
        *PRETRAIN_OVERRIDES,
    ]
    print(f"[learning] pretraining features: {' '.join(cmd)}", file=log, flush=True)
    result = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, env=_env(), check=False)
    if result.returncode != 0 or not ckpt.is_file():
        FAILED_PRETRAIN.add(family)
        return False
    return True


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env.setdefault("MUJOCO_GL", "disable")
    env.setdefault("WANDB_MODE", "offline")
    return env


def command(run: Run, *, resume: bool) -> list[str]:
    # every recorded run vectorised the twin critics (vmap, or since the batched pass: the same
    # numbers, tests/recipes/test_learning_pinned.py), stepped Adam parameter by parameter and
    # drew a replay sample per update: kept so that rows compare (the recipe's defaults fused
    # Adam and 64 batches per sample: the *_fused and *_fastloop rows measure them), with raw
    # network inputs and features (the recipe's default standardises the inputs: the *_stdin
    # rows; eq. 8 rescaled: the *_wl02 rows), tau 0.005, psi without a baseline and no goal
    # relabelling, whatever the recipe's default (the *_tau, *_base and *_relabel / *_her rows;
    # every ACSF row names its psi_loss), and evaluated one episode after another
    recorded = [
        f"{name}={value}"
        for name, value in (
            ("loss.deactivate_vmap", "false"),
            ("optim.fused", "false"),
            ("replay_buffer.batches_per_call", "1"),
            ("network.standardize_inputs", "false"),
            ("feature_scaling.method", "none"),
            ("feature_scaling.weight_l1", "null"),
            ("eval.batched", "false"),
            ("optim.tau", "0.005"),
            ("network.psi_baseline", "none"),
            ("replay_buffer.relabel_goals", "0"),
            ("replay_buffer.relabel_from", "train_goals"),
        )
        if not any(o.startswith(f"{name}=") for o in run.method.overrides)
    ]
    return [
        PYTHON,
        str(run.method.recipe),
        f"run_dir={run.run_dir}",
        f"agent={run.method.agent}",
        f"seed={run.seed}",
        f"collector.total_frames={run.frames}",
        f"resume={str(resume).lower()}",
        "threads=1",  # more threads are slower on this 2-core machine (oversubscription)
        *run.method.overrides,
        *(
            [
                f"features_checkpoint={features_ckpt(run.method.learned)}",
                f"feature_dim={FEATURE_DIM[run.method.learned]}",
            ]
            if run.method.learned
            else []
        ),
        *recorded,
        *EXTRA_OVERRIDES,
    ]


def execute(run: Run, log, *, max_frames: int | None) -> bool:
    """Runs (or resumes) one run to ``run.frames``; True when its final row exists afterwards."""
    if max_frames is not None and run.frames > max_frames:
        return False
    resume = (run.checkpoint / "state.pt").is_file() or (
        run.checkpoint.with_name("checkpoint.old") / "state.pt"
    ).is_file()
    if not resume and run.run_dir.exists():
        shutil.rmtree(run.run_dir)  # died before its first checkpoint: nothing to keep
    cmd = command(run, resume=resume)
    print(f"[learning] {time.strftime('%H:%M:%S')} {' '.join(cmd)}", file=log, flush=True)
    start = time.perf_counter()
    result = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, env=_env(), check=False)
    wall = time.perf_counter() - start
    done = frames_done(run) >= run.frames
    _append_timing(run, resume=resume, wall=wall, rc=result.returncode, done=done)
    print(f"[learning] rc={result.returncode} wall={wall:.0f}s done={done}", file=log, flush=True)
    return done


def _append_timing(run: Run, *, resume: bool, wall: float, rc: int, done: bool) -> None:
    path = learning_plan.RUNS / "timings.csv"
    new = not path.exists()
    with path.open("a", newline="") as f:
        writer = csv.writer(f)
        if new:
            writer.writerow(["method", "seed", "frames", "resumed", "wall_s", "rc", "done", "at"])
        row = [run.method.name, run.seed, run.frames, resume, f"{wall:.0f}", rc, done]
        writer.writerow([*row, time.strftime("%Y-%m-%d %H:%M")])


# ------------------------------------------------------------------------------ main
def main() -> None:
    parser = plan_parser(
        __doc__,
        dry_run="run each method once for FRAMES frames under benchmarks/runs_dry/ (a smoke test)",
    )
    parser.add_argument(
        "--only",
        nargs="+",
        default=None,
        help="run only methods whose name starts with one of these (e.g. mw_)",
    )
    parser.add_argument(
        "--seeds", type=int, nargs="+", default=None, help="run only these seeds (e.g. 1 2)"
    )
    parser.add_argument("--max-frames", type=int, default=None, help="skip runs longer than this")
    args = parser.parse_args()
    runs = plan()
    if args.dry_run is not None:
        # the plan and the report read these at call time: all of them follow
        learning_plan.RUNS = ROOT / "benchmarks" / "runs_dry"
        learning_plan.RESULTS = ROOT / "benchmarks" / "runs_dry" / "results"
        shutil.rmtree(learning_plan.RUNS, ignore_errors=True)
        n = args.dry_run
        EXTRA_OVERRIDES.extend(
            [
                f"eval.every_frames={n // 2}",
                f"checkpoint.every_frames={n // 2}",
                f"collector.init_random_frames={n // 3}",
                "collector.frames_per_batch=100",
            ]
        )
        PRETRAIN_OVERRIDES.extend(
            ["optim.steps=50", "data.episodes_per_task=1", "data.test_episodes_per_task=2"]
        )
        runs = [Run(m, 0, n) for m in (ACSF, SAC, ACSF_LEARNED, ABLATIONS[0], *MW_METHODS)]
    planned = runs  # the page always reports the whole plan; the filters pick what runs
    if args.only:
        runs = [r for r in runs if r.method.name.startswith(tuple(args.only))]
    if args.seeds is not None:
        runs = [r for r in runs if r.seed in args.seeds]
    if args.list:
        for run in runs:
            print(
                f"{run.method.name:32s} s{run.seed} {run.frames:>7d}  done={frames_done(run):>7d}  {unavailable(run) or ''}"
            )
        return
    notes: list[str] = []
    if args.report_only:
        print(write_report(planned, notes))
        return
    runs_dir = learning_plan.RUNS
    runs_dir.mkdir(parents=True, exist_ok=True)
    log = (runs_dir / "learning.log").open("a")
    for run in runs:
        if frames_done(run) >= run.frames:
            continue
        if run.method.learned is not None:
            pretrain_features(run.method.learned, log)  # once per family, when first needed
        why = unavailable(run)
        if why is not None:
            print(f"[learning] skip {run.method.name} s{run.seed}: {why}", file=log, flush=True)
            continue
        if execute(run, log, max_frames=args.max_frames) and not run.method.name.startswith("mw_"):
            # needs the checkpoint, which is not committed: measure while it is here
            cmd = [PYTHON, str(ROOT / "benchmarks" / "critic_accuracy.py"), str(run.run_dir)]
            cmd += ["--runs-root", str(learning_plan.RUNS)]  # --dry-run: its own folders
            cmd += ["--out", str(learning_plan.RESULTS / "critic_accuracy.md")]
            subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, env=_env(), check=False)
        write_report(planned, notes)
    print(write_report(planned, notes))


if __name__ == "__main__":
    main()
