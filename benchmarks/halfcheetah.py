"""HalfCheetah benchmark: one SF-SAC agent over w, zero-shot, against SAC specialists on one w.

    python benchmarks/halfcheetah.py                 # run (or continue) every planned run, in order
    python benchmarks/halfcheetah.py --report-only   # only rewrite docs/results/halfcheetah.md
    python benchmarks/halfcheetah.py --list          # print the plan and what is done
    python benchmarks/halfcheetah.py --dry-run 300   # every run for 300 frames under benchmarks/runs_dry/
    python benchmarks/halfcheetah.py --gpi-scoring   # after the runs: GPI's candidates and score

Every run is ``recipes/halfcheetah_sfsac.py`` in its own subprocess, one at a time, in its own
folder under ``benchmarks/runs/halfcheetah/``: SF-SAC with ``w`` drawn per episode from the
recipe's ``train_weights`` (3 seeds), and SAC trained on ``w = (1, 1)`` (forwards, the env's own
reward) and on ``w = (-1, 1)`` (backwards) alone, one seed each, all with the same frames.
A run whose ``eval.csv`` has its final row is skipped; a run killed before its end continues
from its last checkpoint (``resume=true``, every 20k frames), or starts again when it wrote
none. The order puts the first SF-SAC seed and both specialists before the other seeds, so an
interrupted benchmark still compares something. After every run the report is regenerated from all ``eval.csv``
files: the return of each policy on each evaluated ``w`` at the final frame count (mean and
std over seeds), and the zero-shot SF-SAC return as a fraction of the specialist's.

``--gpi-scoring`` evaluates each finished SF-SAC seed's final checkpoint again under each of
``GPI_SCORINGS`` (which candidates GPI proposes, and whether ``psi_H`` is in the ``Q`` that scores
them), and the conditioned actor once more (its rows must equal the run's own: the check that the agent was
rebuilt right), into ``gpi_scoring.csv`` beside the runs; rows already there are kept.
"""

from __future__ import annotations

import csv
import importlib.util
import os
import shutil
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import hydra
import torch
from omegaconf import OmegaConf

# the command line shared with learning.py, beside this script (benchmarks/ is sys.path[0])
from plan_cli import plan_parser

from acsf_torchrl.training.records import append_csv, read_csv
from acsf_torchrl.training.run_state import find_checkpoint, load_state
from acsf_torchrl.transfer import evaluate_episodes

ROOT = Path(__file__).resolve().parents[1]
RECIPE = ROOT / "recipes" / "halfcheetah_sfsac.py"
PYTHON = sys.executable
FRAMES = 100_000
# the recipe's eval_weights: train set members and held-out ones
EVAL_W = [(1.0, 1.0), (-1.0, 1.0), (0.75, 1.0), (-0.75, 1.0)]
HELD_OUT = {(0.75, 1.0), (-0.75, 1.0)}
# GPI settings re-evaluated (--gpi-scoring), by the name of their rows: psi_H's weight in the Q
# that scores the candidates (0: psi[:D] . w alone, as the runs' own GPI rows were evaluated; 1:
# the soft Q), and with the library's mean actions as the only candidates (no sampled ones)
GPI_SCORINGS = {  # row name: (the report's column, the gpi.* settings)
    "gpi_entropy_weight=0": ("GPI, psi[:D] . w", {"entropy_weight": 0.0, "num_samples": 4}),
    "gpi_entropy_weight=1": ("GPI, soft Q", {"entropy_weight": 1.0, "num_samples": 4}),
    "gpi_means_entropy_weight=1": (
        "GPI, soft Q, mean actions only",
        {"entropy_weight": 1.0, "num_samples": 0},
    ),
}
# overrides every run gets (the benchmark's budget, not the recipe's smoke default); half an
# update per frame, as in the reacher and Meta-World recipes, so that the first SF-SAC seed and
# the backward specialist fit one session of this 2-core machine; Adam per parameter and GPI
# scoring 4 sampled actions per policy besides its mean by psi[:D] . w alone, as the runs were
# recorded (optim.fused and the recipe's GPI defaults came after them: --gpi-scoring measures them)
COMMON = [
    "threads=1",
    "eval.every_frames=20000",
    "eval.episodes=3",
    "optim.utd_ratio=0.5",
    "optim.fused=false",
    "gpi.entropy_weight=0",
    "gpi.num_samples=4",
]


@dataclass(frozen=True)
class Run:
    name: str
    seed: int
    frames: int
    overrides: tuple[str, ...] = field(default=())
    root: Path = ROOT / "benchmarks" / "runs" / "halfcheetah"

    @property
    def run_dir(self) -> Path:
        return self.root / f"{self.name}_s{self.seed}"


def plan(frames: int, root: Path) -> list[Run]:
    sfsac = ("agent=sfsac",)
    forward, backward = ("agent=sac", "task=[1.0,1.0]"), ("agent=sac", "task=[-1.0,1.0]")
    return [
        Run("sfsac", 0, frames, sfsac, root),
        Run("sac_backward", 0, frames, backward, root),  # the goal's reference: run it first
        Run("sac_forward", 0, frames, forward, root),
        Run("sfsac", 1, frames, sfsac, root),
        Run("sfsac", 2, frames, sfsac, root),
    ]


def _rows(path: Path) -> list[dict[str, str]]:
    return read_csv(path) if path.is_file() else []


def _w(row: dict[str, str]) -> tuple[float, float]:
    return float(row["w_forward"]), float(row["w_ctrl"])


def read_rows(run: Run) -> list[dict[str, str]]:
    return _rows(run.run_dir / "eval.csv")


def frames_done(run: Run) -> int:
    return max((int(r["frames"]) for r in read_rows(run)), default=0)


def execute(run: Run, extra: list[str], log) -> bool:
    """Runs ``run``, or continues its checkpoint; True when its final evaluation row exists afterwards."""
    resume = find_checkpoint(run.run_dir / "checkpoint") is not None
    if run.run_dir.exists() and not resume:
        shutil.rmtree(run.run_dir)  # killed before its first checkpoint: nothing to continue
    cmd = [
        PYTHON,
        str(RECIPE),
        f"run_dir={run.run_dir}",
        f"seed={run.seed}",
        f"collector.total_frames={run.frames}",
        *COMMON,
        *run.overrides,
        *extra,
        *(["resume=true"] if resume else []),
    ]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "disable", "WANDB_MODE": "offline"}
    print(f"[halfcheetah] {time.strftime('%H:%M:%S')} {' '.join(cmd)}", file=log, flush=True)
    start = time.perf_counter()
    result = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, env=env, check=False)
    wall = time.perf_counter() - start
    done = frames_done(run) >= run.frames
    print(
        f"[halfcheetah] rc={result.returncode} wall={wall:.0f}s done={done}", file=log, flush=True
    )
    with (run.root / "timings.csv").open("a", newline="") as f:
        csv.writer(f).writerow([run.name, run.seed, run.frames, f"{wall:.0f}", result.returncode])
    return done


# ------------------------------------------------------------------------------ GPI scoring
def recipe_module():
    """``recipes/halfcheetah_sfsac.py`` as a module (its ``make_env``, ``make_agent``, ...)."""
    spec = importlib.util.spec_from_file_location("halfcheetah_sfsac", RECIPE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_config(run: Run, extra: list[str]):
    """The recipe config ``run`` was trained with (its command line's overrides)."""
    with hydra.initialize_config_dir(config_dir=str(RECIPE.parent), version_base="1.3"):
        return hydra.compose(
            config_name=RECIPE.stem,
            overrides=[
                f"seed={run.seed}",
                f"collector.total_frames={run.frames}",
                *COMMON,
                *run.overrides,
                *extra,
            ],
        )


def gpi_scoring(runs: list[Run], extra: list[str], out: Path) -> None:
    """Appends to ``out`` the evaluations of the module docstring's ``--gpi-scoring``."""
    done = {(int(r["seed"]), r["policy"], *_w(r)) for r in _rows(out)}
    recipe = None
    for run in runs:
        found = find_checkpoint(run.run_dir / "checkpoint")
        if run.name != "sfsac" or frames_done(run) < run.frames or found is None:
            continue
        state = load_state(found)
        if state["frames"] != run.frames:
            continue  # not the final checkpoint: not the agent the run's table holds
        recipe = recipe or recipe_module()
        cfg = run_config(run, extra)
        torch.set_num_threads(cfg.threads)
        actor, loss = recipe.make_agent(cfg, recipe.make_env(cfg, list(cfg.train_weights), 0))
        loss.load_state_dict(state["loss"])
        for w in EVAL_W:
            eval_env = recipe.make_env(cfg, [list(w)], cfg.eval.seed)
            settings = {name: gpi for name, (_, gpi) in GPI_SCORINGS.items()}
            for name, gpi in {"conditioned": None, **settings}.items():
                if (run.seed, name, *w) in done:
                    continue
                scored = OmegaConf.merge(cfg, {"gpi": gpi or {}})
                policies = recipe.eval_policies(scored, actor, loss, torch.tensor(w))
                torch.manual_seed(cfg.eval.seed)  # the scorings draw the same candidates
                result = evaluate_episodes(
                    eval_env,
                    policies["conditioned" if gpi is None else "gpi"],
                    num_episodes=cfg.eval.episodes,
                    max_steps=cfg.eval.max_steps,
                    seed=cfg.eval.seed,
                )
                row = {"seed": run.seed, "frames": run.frames, "policy": name}
                append_csv(out, {**row, "w_forward": w[0], "w_ctrl": w[1], **result})
                print(f"[halfcheetah] s{run.seed} {name} w={w}: {result['return']:.0f}", flush=True)


# ------------------------------------------------------------------------------ report
def final_returns(runs: list[Run]) -> dict[tuple[str, tuple[float, float]], list[float]]:
    """``{(policy, w): [return per finished seed]}`` at each run's final frame count."""
    out: dict[tuple[str, tuple[float, float]], list[float]] = {}
    for run in runs:
        rows = read_rows(run)
        if not rows or frames_done(run) < run.frames:
            continue
        for row in rows:
            if int(row["frames"]) != run.frames:
                continue
            policy = row["policy"] if run.name == "sfsac" else run.name
            w = _w(row)
            out.setdefault((policy, w), []).append(float(row["return"]))
    return out


def _cell(values: list[float] | None) -> str:
    if not values:
        return "-"
    if len(values) == 1:
        return f"{values[0]:.0f} (n=1)"
    return f"{statistics.mean(values):.0f} ± {statistics.stdev(values):.0f} (n={len(values)})"


def gpi_scoring_lines(runs: list[Run], path: Path) -> list[str]:
    """The report's section on ``--gpi-scoring`` (none before it ran)."""
    rows = _rows(path)
    if not rows:
        return []
    by = {}  # (policy, w) -> {seed: return}
    for row in rows:
        by.setdefault((row["policy"], _w(row)), {})[int(row["seed"])] = float(row["return"])
    seeds = sorted({int(r["seed"]) for r in rows})
    # the conditioned actor evaluated again against its row in the run's eval.csv
    own = {
        (run.seed, _w(r)): float(r["return"])
        for run in runs
        if run.name == "sfsac"
        for r in read_rows(run)
        if int(r["frames"]) == run.frames and r["policy"] == "conditioned"
    }
    gaps = [
        abs(value - own[seed, w])
        for (policy, w), values in by.items()
        if policy == "conditioned"
        for seed, value in values.items()
        if (seed, w) in own
    ]
    unkept = [str(r.seed) for r in runs if r.name == "sfsac" and r.seed not in seeds]
    check = f" Seed {', '.join(unkept)}: its final checkpoint was not kept." if unkept else ""
    check += (
        f" The conditioned actor re-evaluated differs from its own row in the runs' `eval.csv` by"
        f" at most {max(gaps):.1f} over {len(gaps)} sets of episodes (the check that the agent"
        " was rebuilt right)."
        if gaps
        else ""
    )
    lines = [
        "",
        "## GPI's candidates and their score",
        "",
        f"The final checkpoints of SF-SAC seeds {', '.join(map(str, seeds))} evaluated again "
        "(`--gpi-scoring`, the same episodes): GPI over the trained `w` and `w` itself, each "
        "library policy proposing its mean action and `gpi.num_samples` = 4 sampled ones, each "
        "candidate scored by `psi[:D] . w` alone (`gpi.entropy_weight=0`, how the GPI column "
        "above was evaluated) or by the soft Q the critic was trained on "
        "(`gpi.entropy_weight=1`), and the soft Q over the mean actions alone "
        "(`gpi.num_samples=0`). The critic trains `psi_H` only in `psi . w + psi_H`, and "
        "`w_ctrl = 1` for every training `w`, so `psi_ctrl` and `psi_H` are free to drift "
        "together (as `psi_||mu||^2` on the reacher, `critic_accuracy.md`)." + check,
        "",
        "| w | conditioned | " + " | ".join(label for label, _ in GPI_SCORINGS.values()) + " |",
        "|---|---|" + "---|" * len(GPI_SCORINGS),
    ]
    for w in EVAL_W:
        cells = [list(by.get((name, w), {}).values()) for name in ("conditioned", *GPI_SCORINGS)]
        mark = "*" if w in HELD_OUT else ""
        lines.append(f"| ({w[0]:g}, {w[1]:g}){mark} | {' | '.join(_cell(c) for c in cells)} |")
    return lines


def write_report(runs: list[Run], out: Path) -> str:
    returns = final_returns(runs)
    frames = runs[0].frames
    specialist = {(1.0, 1.0): "sac_forward", (-1.0, 1.0): "sac_backward"}
    lines = [
        "# HalfCheetah-v5: one SF-SAC agent over w, zero-shot, vs SAC specialists",
        "",
        "Written by `benchmarks/halfcheetah.py` from the runs' `eval.csv` files. "
        "`phi = (reward_forward, reward_ctrl)`, `w = (w_forward, w_ctrl)`; the env's own reward is "
        "`w = (1, 1)`, running backwards `w = (-1, 1)`. SF-SAC (`recipes/halfcheetah_sfsac.py`) "
        "trains one actor `pi(a | s, w)` and critic `psi(s, a, w)` with `w` drawn per episode from "
        "`(1, 1), (-1, 1), (0.5, 1), (-0.5, 1)`; it is evaluated zero-shot with the actor given `w` "
        "(*conditioned*) and with GPI over the trained `w` and `w` itself (*GPI*). Each SAC "
        f"specialist is trained on its `w` alone. All runs: {frames} frames, overrides "
        f"`{' '.join(COMMON)}`, the recipe's defaults otherwise; returns are of 1000-step episodes (3 per seed, deterministic "
        "policy), mean ± std over seeds. Held-out `w` are marked *.",
        "",
        "| w | SF-SAC conditioned | SF-SAC GPI | SAC specialist | conditioned / specialist |",
        "|---|---|---|---|---|",
    ]
    for w in EVAL_W:
        cond, gpi = returns.get(("conditioned", w)), returns.get(("gpi", w))
        spec = returns.get((specialist.get(w, ""), w))
        ratio = "-"
        if cond and spec and statistics.mean(spec) > 0:  # a ratio of negative returns misleads
            ratio = f"{statistics.mean(cond) / statistics.mean(spec):.2f}"
        mark = "*" if w in HELD_OUT else ""
        lines.append(
            f"| ({w[0]:g}, {w[1]:g}){mark} | {_cell(cond)} | {_cell(gpi)} | {_cell(spec)} | {ratio} |"
        )
    pending = [f"{r.name} s{r.seed}" for r in runs if frames_done(r) < r.frames]
    lines += ["", f"Runs not finished yet: {', '.join(pending) if pending else 'none'}."]
    lines += gpi_scoring_lines(runs, runs[0].root / "gpi_scoring.csv")
    text = "\n".join(lines) + "\n"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return text


# ------------------------------------------------------------------------------ main
def main() -> None:
    parser = plan_parser(
        __doc__,
        dry_run="every run for FRAMES frames with tiny networks, under benchmarks/runs_dry/ (a smoke test)",
    )
    parser.add_argument("--frames", type=int, default=FRAMES, help="frames per run")
    parser.add_argument(
        "--gpi-scoring", action="store_true", help="after the runs, GPI_SCORINGS re-evaluated"
    )
    args = parser.parse_args()
    root, report, extra = ROOT / "benchmarks" / "runs" / "halfcheetah", None, []
    frames = args.frames
    if args.dry_run is not None:
        root = ROOT / "benchmarks" / "runs_dry" / "halfcheetah"
        if not (args.list or args.report_only):
            shutil.rmtree(root, ignore_errors=True)
        frames = args.dry_run
        extra = [
            f"collector.init_random_frames={frames // 2}",
            "collector.frames_per_batch=100",
            "network.num_cells=[16,16]",
            "optim.batch_size=16",
            "env.max_episode_steps=50",
            "eval.max_steps=20",
            "eval.episodes=1",
            "gpi.num_samples=1",
        ]
        report = root / "halfcheetah.md"
    report = report or ROOT / "docs" / "results" / "halfcheetah.md"
    runs = plan(frames, root)
    if args.list:
        for run in runs:
            print(f"{run.name:14s} s{run.seed} {run.frames:>7d}  done={frames_done(run):>7d}")
        return
    if not args.report_only:
        root.mkdir(parents=True, exist_ok=True)
        with (root / "halfcheetah.log").open("a") as log:
            for run in runs:
                if frames_done(run) < run.frames:
                    execute(run, extra, log)
                    write_report(runs, report)
        if args.gpi_scoring:
            gpi_scoring(runs, extra, root / "gpi_scoring.csv")
    print(write_report(runs, report))


if __name__ == "__main__":
    main()
