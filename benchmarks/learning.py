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

import argparse
import csv
import math
import os
import shutil
import statistics
import subprocess
import sys
import time
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RUNS = ROOT / "benchmarks" / "runs"
RESULTS = ROOT / "docs" / "results"
PYTHON = sys.executable
REACHER_RECIPE = ROOT / "recipes" / "multigoal_reacher.py"
METAWORLD_RECIPE = ROOT / "recipes" / "metaworld_multitask.py"
PRETRAIN_RECIPE = ROOT / "recipes" / "pretrain_features.py"
# extra Hydra overrides given to every recipe run (the smoke test shrinks the schedule with them)
EXTRA_OVERRIDES: list[str] = []
PRETRAIN_OVERRIDES: list[str] = []


# pretrain_features.py overrides per env family (joint decomposition, eq. 11, seed 0);
# Meta-World uses D = 16 (the recipe docstring's example)
FEATURES = {
    "reacher": ("env.name=reacher", "model.feature_dim=4"),
    "metaworld": ("env.name=metaworld", "model.feature_dim=16"),
}
FEATURE_DIM = {"reacher": 4, "metaworld": 16}


def features_ckpt(family: str) -> Path:
    """Where the learned phi / w checkpoint of ``family`` is written and read."""
    return RUNS / "features" / f"{family}_joint_s0.pt"


# frame counts at which the tables report (those reached by at least one run are shown)
REPORT_FRAMES = (10_000, 20_000, 30_000, 50_000, 100_000)


@dataclass(frozen=True)
class Method:
    """One configuration compared in the benchmark (seeds vary, nothing else does).

    Attributes:
        name: label in tables and plots (also the run folder prefix).
        recipe: the recipe script.
        agent: the recipe's ``agent`` (the subfolder the recipe writes ``eval.csv`` into).
        overrides: extra Hydra overrides.
        group: ``main`` (paper comparison), ``ablation`` (twin rule x entropy) or ``metaworld``.
        learned: the env family (``reacher`` / ``metaworld``) whose pretrained features it uses.
    """

    name: str
    recipe: Path
    agent: str
    overrides: tuple[str, ...] = ()
    group: str = "main"
    learned: str | None = None  # env family whose pretrained phi / w the run loads


@dataclass(frozen=True)
class Run:
    """One method, one seed, trained up to ``frames`` frames."""

    method: Method
    seed: int
    frames: int

    @property
    def run_dir(self) -> Path:
        return RUNS / f"{self.method.name}_s{self.seed}"

    @property
    def eval_csv(self) -> Path:
        return self.run_dir / self.method.agent / "eval.csv"

    @property
    def checkpoint(self) -> Path:
        return self.run_dir / self.method.agent / "checkpoint"


ACSF = Method("acsf_handcrafted", REACHER_RECIPE, "acsf", ("features=handcrafted",))
SAC = Method("sac", REACHER_RECIPE, "sac")
ACSF_LEARNED = Method(
    "acsf_learned",
    REACHER_RECIPE,
    "acsf",
    ("features=learned",),  # features_checkpoint= and feature_dim= are added by command()
    learned="reacher",
)
# twin rule x entropy placement; (feature_mean, separate) is the recipe default, i.e. ACSF above
ABLATIONS = tuple(
    Method(
        f"acsf_{twin}_{entropy}",
        REACHER_RECIPE,
        "acsf",
        ("features=handcrafted", f"loss.twin_rule={twin}", f"loss.entropy_in={entropy}"),
        group="ablation",
    )
    for twin, entropy in (
        ("feature_mean", "features"),  # the paper's exact setting (eq. 5)
        ("q", "separate"),
        ("elementwise", "separate"),
        ("q", "features"),
        ("elementwise", "features"),
    )
)
MW_ACSF = Method(
    "mw_acsf_learned", METAWORLD_RECIPE, "acsf", ("features=learned",), "metaworld", "metaworld"
)
MW_SAC = Method("mw_sac", METAWORLD_RECIPE, "sac", group="metaworld")
# phi = r, w = 1 (D = 1): the ACSF code path with SAC's information, a sanity baseline
MW_ACSF_REWARD = Method(
    "mw_acsf_reward", METAWORLD_RECIPE, "acsf", ("features=reward",), "metaworld"
)
MW_METHODS = (MW_ACSF, MW_SAC, MW_ACSF_REWARD)
MW_SPLITS = ("reach-v3", "door-close-v3")  # the Meta-World recipe's eval.csv "split" column
REACHER_SPLITS = ("train", "test")


def plan() -> list[Run]:
    """Every run, in the order it runs; a run listed again with more frames extends it."""
    main = [ACSF, SAC, ACSF_LEARNED]
    q_rule = next(m for m in ABLATIONS if m.name == "acsf_q_separate")
    runs: list[Run] = []
    # stage 1: the paper's comparison at 30k frames, seeds interleaved across methods. The
    # twin rule "q" comes early: with eq. 8's signed w (-1 on ||mu||^2) the paper's
    # feature-mean rule need not pick the pessimistic twin (seed 0's value estimate was far
    # above what rewards <= 0 allow, and its success decayed after 10k frames)
    runs += [Run(m, 0, 30_000) for m in main]
    runs += [Run(q_rule, 0, 30_000)]
    for seed in (1, 2):
        runs += [Run(m, seed, 30_000) for m in main]
    runs += [Run(q_rule, seed, 30_000) for seed in (1, 2)]
    # stage 2: Meta-World reach + door-close at the recipe's default budget, one seed
    runs += [Run(m, 0, 30_000) for m in (MW_ACSF, MW_SAC)]
    # stage 3: the rest of twin rule x entropy placement, one seed, same budget
    runs += [Run(m, 0, 30_000) for m in ABLATIONS]
    runs += [Run(MW_ACSF_REWARD, 0, 30_000)]
    # stage 4: the budget (SAC converged on train goals): the main comparison at
    # 100k, 3 seeds, with the q rule's seed 0; then every twin rule x entropy placement at
    # 100k on seed 0 (the same budget); then the q rule's other seeds
    runs += [Run(m, 0, 100_000) for m in (*main, q_rule)]
    runs += [Run(m, seed, 100_000) for seed in (1, 2) for m in main]
    runs += [Run(m, 0, 100_000) for m in ABLATIONS]
    runs += [Run(q_rule, seed, 100_000) for seed in (1, 2)]
    # stage 5: a second ablation seed, then more Meta-World seeds
    runs += [Run(m, 1, 30_000) for m in ABLATIONS]
    runs += [Run(m, 1, 100_000) for m in ABLATIONS]
    runs += [Run(m, seed, 30_000) for seed in (1, 2) for m in MW_METHODS]
    runs += [Run(m, seed, 100_000) for seed in (0, 1, 2) for m in MW_METHODS]
    return list(dict.fromkeys(runs))  # a run listed twice runs at its first place


# ------------------------------------------------------------------------------ reading results
def _snap(frames: int) -> int:
    """An evaluation just past a reported frame count counts as at it (Meta-World's batches of
    300 frames evaluate at 10200, 20100, ... instead of 10000, 20000)."""
    return next((f for f in REPORT_FRAMES if f <= frames < f + 500), frames)


def read_eval(path: Path) -> dict[tuple[int, str], dict[str, float]]:
    """``(frames, split) -> metrics``; a later row wins (a resumed run re-evaluates the same frames)."""
    if not path.is_file():
        return {}
    rows = {}
    with path.open() as f:
        for row in csv.DictReader(f):
            metrics = {k: float(v) for k, v in row.items() if k not in ("frames", "split") and v}
            rows[(_snap(int(row["frames"])), row["split"])] = metrics
    return rows


def frames_done(run: Run) -> int:
    """The largest frame count evaluated on every split of the run (0 when none)."""
    rows = read_eval(run.eval_csv)
    splits = MW_SPLITS if run.method.group == "metaworld" else REACHER_SPLITS
    every = [f for (f, s) in rows if s == splits[0] and all((f, sp) in rows for sp in splits)]
    return max(every, default=0)


def unavailable(run: Run) -> str | None:
    """Why ``run`` cannot run now (a missing recipe or features checkpoint), else None."""
    if not run.method.recipe.is_file():
        return f"{run.method.recipe.relative_to(ROOT)} does not exist yet"
    family = run.method.learned
    if family is not None and not features_ckpt(family).is_file() and family in FAILED_PRETRAIN:
        return f"pretrain_features.py failed for {family} (see benchmarks/runs/learning.log)"
    return None


# ------------------------------------------------------------------------------ running
FAILED_PRETRAIN: set[str] = set()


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
    path = RUNS / "timings.csv"
    new = not path.exists()
    with path.open("a", newline="") as f:
        writer = csv.writer(f)
        if new:
            writer.writerow(["method", "seed", "frames", "resumed", "wall_s", "rc", "done", "at"])
        row = [run.method.name, run.seed, run.frames, resume, f"{wall:.0f}", rc, done]
        writer.writerow([*row, time.strftime("%Y-%m-%d %H:%M")])


# ------------------------------------------------------------------------------ report
def _last_scalar(run_dir: Path, name: str, *, frames: int, window: int = 2000) -> float | None:
    """Mean of a logged training scalar over the last ``window`` frames up to ``frames``."""
    paths = sorted(run_dir.glob(f"logs/*/scalars/train/{name}.csv"))
    if not paths:
        return None
    with paths[0].open() as f:
        rows = [(int(float(r[0])), float(r[1])) for r in csv.reader(f) if r]
    tail = [v for step, v in rows if frames - window < step <= frames]
    return sum(tail) / len(tail) if tail else None


def _features_note() -> list[str]:
    """The learned features' reward fit (R^2) as pretrain_features.py measured it."""
    ckpt = features_ckpt("reacher")
    if not ckpt.is_file():
        return []
    try:
        import torch

        metrics = torch.load(ckpt, weights_only=False).get("metrics") or {}
    except Exception:  # the note is optional; a checkpoint it cannot read is reported elsewhere
        return []
    return [
        f"Learned reacher features (D = 4, seed 0): reward R^2 {metrics.get('seen_r2', float('nan')):.3f}"
        f" on held-out episodes of the train goals, {metrics.get('unseen_r2', float('nan')):.3f} on"
        " unseen goals (zero-shot w(g))."
    ]


def critic_values(names: list[str], frames: int) -> dict[str, dict[str, list[float]]]:
    """Per method, one entry per seed: the critic's value estimate ``-loss_actor``, alpha,
    entropy and the bound ``alpha * H / (1 - gamma)``, averaged over the last 2k frames
    before ``frames`` (from the recipe's CSV logs)."""
    methods = {m.name: m for m in (ACSF, SAC, ACSF_LEARNED, *ABLATIONS)}
    out: dict[str, dict[str, list[float]]] = {}
    for name in names:
        vals: dict[str, list[float]] = defaultdict(list)
        for run_dir in sorted(RUNS.glob(f"{name}_s*")):
            if not run_dir.name.rsplit("_s", 1)[-1].isdigit():
                continue
            agent_dir = run_dir / methods[name].agent
            got = {
                k: _last_scalar(agent_dir, k, frames=frames)
                for k in ("loss_actor", "alpha", "entropy")
            }
            if all(v is not None for v in got.values()):
                vals["q"].append(-got["loss_actor"])
                vals["alpha"].append(got["alpha"])
                vals["entropy"].append(got["entropy"])
                vals["bound"].append(got["alpha"] * got["entropy"] / (1 - 0.99))
        if vals:
            out[name] = dict(vals)
    return out


def critic_diagnostics(values: dict[str, dict[str, list[float]]]) -> list[str]:
    """The critic's own value estimate at the end, against what rewards <= 0 allow.

    ``-loss_actor = Q(s, pi(s)) - alpha * log pi`` is logged by both losses; rewards are
    ``-||finger - goal||^2 <= 0``, so the soft Q is at most the entropy bonus
    ``alpha * H / (1 - gamma)``: an estimate far above that is overestimation.
    """
    if not values:
        return []
    lines = [
        "| method | n | -loss_actor (≈ Q + alpha H) | alpha | entropy H | bound alpha H / (1 - gamma) |",
        "|---|---|---|---|---|---|",
    ]
    for name, v in values.items():
        lines.append(
            f"| {name} | {len(v['q'])} | {_cell(v['q'], 2)} | {_cell(v['alpha'], 4)} | "
            f"{_cell(v['entropy'], 2)} | {_cell(v['bound'], 2)} |"
        )
    return lines


def _overestimation_note(values: dict[str, dict[str, list[float]]]) -> list[str]:
    """Names the methods whose critics sit far above the bound (by more than 0.5 on average)."""

    def excess(v: dict[str, list[float]]) -> float:
        return sum(q - b for q, b in zip(v["q"], v["bound"], strict=True)) / len(v["q"])

    over = [n for n, v in values.items() if excess(v) > 0.5]
    if not over:
        return []
    fine = [n for n in values if n not in over]
    return [
        "Overestimation: the value estimates of "
        + ", ".join(f"`{n}` (n={len(values[n]['q'])})" for n in over)
        + " lie far above what rewards `<= 0` allow, while "
        + (", ".join(f"`{n}`" for n in fine) or "no method")
        + " stay near the bound.",
        "A likely cause: the paper's twin rule (`twin_rule=feature_mean`) picks the twin with the",
        "lower *mean* of psi: the lower-Q twin for sure only when w weighs all features alike.",
        "Eq. 8's `w = (-||g||^2, 2g, -1)` puts -1 on `psi_||mu||^2` (learned `w` have mixed signs",
        "too), so the twin with the lower mean can be the one with the *higher* Q, and the target",
        "turns optimistic. The `q` rule picks the lower `psi . w` and has no such problem; what",
        "it changes in return and success is in the twin rule table above (`acsf_q_separate`).",
        "",
    ]


def collect_results() -> dict[str, dict[int, dict[int, dict[tuple[int, str], dict[str, float]]]]]:
    """``method name -> seed -> eval rows`` for every run folder with an ``eval.csv``."""
    methods = {m.name: m for m in (ACSF, SAC, ACSF_LEARNED, *ABLATIONS, *MW_METHODS)}
    results: dict = defaultdict(dict)
    for name, method in methods.items():
        for run_dir in sorted(RUNS.glob(f"{name}_s*")):
            seed = run_dir.name.rsplit("_s", 1)[-1]
            if not seed.isdigit():
                continue
            rows = read_eval(run_dir / method.agent / "eval.csv")
            if rows:
                results[name][int(seed)] = rows
    return results


def _stats(values: list[float]) -> tuple[float, float]:
    mean = sum(values) / len(values)
    var = sum((v - mean) ** 2 for v in values) / (len(values) - 1) if len(values) > 1 else 0.0
    return mean, math.sqrt(var)


def _cell(values: list[float], digits: int) -> str:
    if not values:
        return "–"
    mean, std = _stats(values)
    return f"{mean:.{digits}f} ± {std:.{digits}f}" if len(values) > 1 else f"{mean:.{digits}f}"


SPLIT_LABEL = {"train": "train", "test": "held-out"}


def table(
    results, names: list[str], frames: int, splits: tuple[str, ...] = REACHER_SPLITS
) -> list[str]:
    """Markdown rows: return and success per split at ``frames`` (mean ± std over seeds, n)."""
    heads = [f"{SPLIT_LABEL.get(sp, sp)} {m}" for sp in splits for m in ("return", "success")]
    lines = [
        "| method | n (seeds) | " + " | ".join(heads) + " |",
        "|---|---|" + "---|" * len(heads),
    ]
    for name in names:
        seeds = [
            s
            for s, rows in results.get(name, {}).items()
            if all((frames, sp) in rows for sp in splits)
        ]
        if not seeds:
            continue
        rows = results[name]
        cells = [
            _cell([rows[s][(frames, split)][metric] for s in seeds], digits)
            for split in splits
            for metric, digits in (("return", 1), ("success", 2))
        ]
        lines.append(
            f"| {name} | {len(seeds)} ({','.join(map(str, sorted(seeds)))}) | "
            + " | ".join(cells)
            + " |"
        )
    return lines if len(lines) > 2 else []


def _tables(
    results, names: list[str], report_frames: list[int], splits: tuple[str, ...] = REACHER_SPLITS
) -> list[str]:
    lines = []
    for frames in report_frames:
        rows = table(results, names, frames, splits)
        if rows:
            lines += [f"### {frames / 1000:g}k frames", "", *rows, ""]
    return lines


def plot(
    results, names: list[str], out: Path, title: str, splits: tuple[str, ...] = REACHER_SPLITS
) -> Path | None:
    """Mean (line) and min-max over seeds (band) of return and success, one column per split."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for n in names if results.get(n)]
    if not names:
        return None
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    for col, split in enumerate(splits):
        for row, metric in enumerate(("return", "success")):
            ax = axes[row][col]
            for name in names:
                seeds = results[name]
                frames = sorted({f for rows in seeds.values() for (f, s) in rows if s == split})
                xs, means, lows, highs, ns = [], [], [], [], []
                for f in frames:
                    vals = [
                        rows[(f, split)][metric] for rows in seeds.values() if (f, split) in rows
                    ]
                    xs.append(f)
                    means.append(sum(vals) / len(vals))
                    lows.append(min(vals))
                    highs.append(max(vals))
                    ns.append(len(vals))
                (line,) = ax.plot(xs, means, marker=".", label=f"{name} (n≤{max(ns)})")
                ax.fill_between(xs, lows, highs, color=line.get_color(), alpha=0.2)
            ax.set_title(f"{SPLIT_LABEL.get(split, split)}: {metric}")
            ax.grid(alpha=0.3)
            if row == 1:
                ax.set_xlabel("frames")
    axes[0][0].legend(fontsize=8)
    fig.suptitle(f"{title} (line: mean over seeds, band: min-max)")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def _agreement(
    results,
    frames: int,
    split: str,
    *,
    wants: str,
    names: tuple[str, str] = ("acsf_handcrafted", "sac"),
) -> list[str]:
    """A claim of the paper on ``split`` checked on the runs of ``names`` (ACSF, SAC) at ``frames``.

    ``wants="equal"``: ACSF should match SAC; ``"better"``: ACSF should beat it. A difference
    counts only when it exceeds the larger of the two spreads over seeds (and at least 0.05
    success or 0.1 return): with 3 seeds a rough screen, not a significance test.
    """

    def stats(name: str, metric: str) -> tuple[float, float, int] | None:
        vals = [
            r[(frames, split)][metric]
            for r in results.get(name, {}).values()
            if (frames, split) in r
        ]
        return (*_stats(vals), len(vals)) if vals else None

    parts, verdicts, ns = [], [], []
    for metric, floor, digits in (("success", 0.05, 2), ("return", 0.1, 1)):
        a, s = stats(names[0], metric), stats(names[1], metric)
        if a is None or s is None:
            continue
        diff, tol = a[0] - s[0], max(a[1], s[1], floor)
        verdict = "no resolvable difference"
        if abs(diff) > tol:
            verdict = "ACSF better" if diff > 0 else "SAC better"
        verdicts.append(verdict)
        ns += [a[2], s[2]]
        parts.append(
            f"{metric} ACSF {a[0]:.{digits}f} ± {a[1]:.{digits}f} (n={a[2]}) vs SAC "
            f"{s[0]:.{digits}f} ± {s[1]:.{digits}f} (n={s[2]}): {verdict}"
        )
    if not parts:
        return []
    differences = sorted(set(verdicts) - {"no resolvable difference"})
    if wants == "equal":
        summary = "agrees" if not differences else f"differs ({', '.join(differences)})"
    elif all(v == "ACSF better" for v in verdicts):
        summary = "agrees"
    elif "ACSF better" in verdicts:
        summary = "partly agrees"
    elif "SAC better" in verdicts:
        summary = "disagrees (SAC better)"
    else:
        summary = "not confirmed (no resolvable difference)"
    if min(ns) < 2:
        summary += ", single seed: no spread to judge by"
    where = "" if split in REACHER_SPLITS else f" {split}"
    return [f"  - {frames / 1000:g}k frames{where}: **{summary}**; " + "; ".join(parts) + "."]


def write_report(plan_runs: list[Run], notes: list[str]) -> Path:
    results = collect_results()
    RESULTS.mkdir(parents=True, exist_ok=True)
    main_names = [ACSF.name, SAC.name, ACSF_LEARNED.name]
    ablation_names = [ACSF.name, *(m.name for m in ABLATIONS)]
    mw_names = [m.name for m in MW_METHODS]
    reached = sorted(
        {f for seeds in results.values() for rows in seeds.values() for (f, _) in rows}
    )
    # a smoke test's budget is not among REPORT_FRAMES: show its last frame count then
    report_frames = [f for f in REPORT_FRAMES if f in reached] or reached[-1:]
    figures = {
        "main": plot(results, main_names, RESULTS / "learning_reacher.png", "Multi-goal reacher"),
        "ablation": plot(
            results,
            ablation_names,
            RESULTS / "learning_reacher_ablation.png",
            "Twin rule x entropy placement",
        ),
        "metaworld": plot(
            results,
            mw_names,
            RESULTS / "learning_metaworld.png",
            "Meta-World reach + door-close",
            MW_SPLITS,
        ),
    }
    lines = [
        "# Learning benchmark",
        "",
        "Written by `benchmarks/learning.py` (do not edit by hand: rerun it, `--report-only` to only",
        "rewrite this page). Every run is `recipes/multigoal_reacher.py` with its default config",
        "(hidden 256x256, batch 256, lr 3e-4, UTD 0.5, 2000 random frames, `threads=1`) unless",
        "the method says otherwise; evaluation is one deterministic episode per goal, 100 steps, on",
        "the fixed train goals and the fixed held-out goals (`REACHER_TRAIN_GOALS` / `REACHER_TEST_GOALS`).",
        "Cells are mean ± std over seeds (sample std; a single seed shows its value), n = number of seeds.",
        "",
        "Methods: `acsf_handcrafted` = ACSF with the hand-crafted features of eq. 8 (twin rule",
        "`feature_mean`, entropy in a separate `psi_H` component: the recipe default);",
        "`sac` = TorchRL's `SACLoss` on the true reward with the goal in the input (same sizes);",
        "`acsf_learned` = ACSF with phi / w pretrained by `recipes/pretrain_features.py` (joint, eq. 11);",
        "`acsf_<twin>_<entropy>` = the ablation of the twin rule and the entropy placement.",
        "Goals: 8 train goals on rings of radius 0.10 and 0.18, 12 held-out goals between, beyond",
        "and inside them; an episode succeeds when the finger stays within 0.05 of the goal over",
        "its last 10 steps.",
        *_features_note(),
        "",
        "## Status",
        "",
    ]
    lines += _status_lines(plan_runs) + notes + [""]
    lines += ["## Multi-goal reacher: ACSF vs SAC", ""]
    if figures["main"]:
        lines += ["![reacher learning curves](learning_reacher.png)", ""]
    lines += _tables(results, main_names, report_frames)
    lines += ["## Twin rule x entropy placement (hand-crafted features)", ""]
    if figures["ablation"]:
        lines += ["![ablation learning curves](learning_reacher_ablation.png)", ""]
    lines += _tables(results, ablation_names, report_frames)
    lines += [
        "## Meta-World reach-v3 + door-close-v3 (jointly)",
        "",
        "`recipes/metaworld_multitask.py` (150-step episodes, task one-hot in the goal); evaluation:",
        "5 seeded episodes per task, success = solved at any step (Meta-World's convention).",
        "`mw_acsf_learned` = ACSF on phi / w pretrained on Meta-World expert / random data (D = 16);",
        "`mw_acsf_reward` = ACSF with phi = r, w = 1 (D = 1, a sanity baseline of the ACSF code path);",
        "`mw_sac` = goal-conditioned SAC.",
        "",
    ]
    if figures["metaworld"]:
        lines += ["![Meta-World learning curves](learning_metaworld.png)", ""]
    lines += _tables(results, mw_names, report_frames, MW_SPLITS) or [
        "Not run yet (see Status).",
        "",
    ]
    diag_frames = max((f for f in report_frames if f <= 30_000), default=None)
    values = critic_values([*main_names, *ablation_names[1:]], diag_frames) if diag_frames else {}
    diag = critic_diagnostics(values)
    if diag:
        lines += [
            f"## Critic diagnostics (last 2k frames before {diag_frames / 1000:g}k)",
            "",
            "Mean over seeds of what the critic believes at the end, from the training logs. All",
            "rewards are `<= 0`, so the true soft Q is at most `alpha H / (1 - gamma)` (gamma 0.99);",
            "a value estimate well above that bound is overestimation.",
            "",
            *diag,
            "",
            *_overestimation_note(values),
        ]
    lines += ["## The paper's claims vs ours", ""]
    common = [f for f in report_frames if len(table(results, [ACSF.name, SAC.name], f)) == 4]
    for split, claim in (
        ("train", "ACSF matches SAC on the train goals (Fig. 6a)"),
        ("test", "ACSF beats SAC on the held-out goals (Fig. 6b)"),
    ):
        lines.append(f"- {claim}:" + ("" if common else " not measured yet."))
        for frames in common:
            lines += _agreement(
                results, frames, split, wants="equal" if split == "train" else "better"
            )
    mw_pair = (MW_ACSF.name, MW_SAC.name)
    mw_common = [f for f in report_frames if len(table(results, list(mw_pair), f, MW_SPLITS)) == 4]
    lines.append(
        "- Meta-World: ACSF (learned features) on par with SAC (Fig. 7c, tasks jointly):"
        + ("" if mw_common else " not measured yet.")
    )
    for frames in mw_common:
        for split in MW_SPLITS:
            lines += _agreement(results, frames, split, wants="equal", names=mw_pair)
    lines += ["", *CLAIMS_NOTE]
    out = RESULTS / "learning.md"
    out.write_text("\n".join(lines) + "\n")
    return out


# filled in by hand-free logic above; the interpretation below is the author's, kept short
CLAIMS_NOTE = [
    "Why they may differ: (1) with eq. 8's features `w(g)` is exact for every goal, held-out",
    "goals included, so only `psi` must generalise, and ACSF learns from a dense, structured",
    "target: it may also learn *faster* on the train goals, a difference the paper's curves,",
    "at its longer budget, need not show; (2) with the paper's twin rule ACSF's value estimate",
    "drifts above what the rewards allow (critic diagnostics), which can erase an early",
    "advantage: compare `acsf_q_separate`; (3) on Meta-World ACSF relies on phi / w fitted",
    "once on expert / random data, not on the states its own policy visits later; (4) the paper",
    "uses its Table 1 sizes (hidden 1024, lr 1e-4) and a training length its text does not",
    "state, we use hidden 256 and the budgets above, so early learning weighs more here.",
    "",
    "Caveats: few seeds (see n); one deterministic evaluation episode per goal; a difference",
    "smaller than the spread over seeds is not evidence either way.",
]


def _status_lines(plan_runs: list[Run]) -> list[str]:
    """A table of the plan in run order: per method and budget, the seeds done and to do."""
    stages: dict[tuple[str, int], dict[str, list[str]]] = {}
    for run in plan_runs:
        entry = stages.setdefault(
            (run.method.name, run.frames), {"done": [], "todo": [], "why": []}
        )
        reached = frames_done(run)
        if reached >= run.frames:
            entry["done"].append(str(run.seed))
            continue
        entry["todo"].append(str(run.seed) + (f" ({reached / 1000:g}k so far)" if reached else ""))
        why = unavailable(run)
        if why and why not in entry["why"]:
            entry["why"].append(why)
    lines = [
        "| method | budget (frames) | seeds done | seeds to do | note |",
        "|---|---|---|---|---|",
    ]
    for (name, frames), e in stages.items():
        lines.append(
            f"| {name} | {frames / 1000:g}k | {', '.join(e['done']) or '–'} | "
            f"{', '.join(e['todo']) or '–'} | {'; '.join(e['why'])} |"
        )
    timings = RUNS / "timings.csv"
    walls = []
    if timings.is_file():
        with timings.open() as f:
            walls = [
                float(r["wall_s"])
                for r in csv.DictReader(f)
                if r["done"] == "True" and r["resumed"] == "False" and r["frames"] == "30000"
            ]
    lines.append("")
    if walls:
        lines.append(
            f"- Wall time of a fresh 30k-frame run on this machine (2 cores shared with other jobs): "
            f"median {statistics.median(walls) / 60:.1f} min over {len(walls)} runs."
        )
    lines.append(
        "- Resume: `python benchmarks/learning.py` (runs the rows above top to bottom, skips what"
        " is done, resumes what has a checkpoint; a larger budget extends the same run)."
    )
    return lines


# ------------------------------------------------------------------------------ main
def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--report-only", action="store_true", help="only rewrite the report")
    parser.add_argument("--list", action="store_true", help="print the plan and progress")
    parser.add_argument("--max-frames", type=int, default=None, help="skip runs longer than this")
    parser.add_argument(
        "--dry-run",
        type=int,
        default=None,
        metavar="FRAMES",
        help="run each method once for FRAMES frames under benchmarks/runs_dry/ (a smoke test)",
    )
    parser.add_argument(
        "--only", default=None, help="run only methods whose name starts with this (e.g. mw_)"
    )
    args = parser.parse_args()
    runs = plan()
    if args.dry_run is not None:
        global RUNS, RESULTS
        RUNS, RESULTS = (
            ROOT / "benchmarks" / "runs_dry",
            ROOT / "benchmarks" / "runs_dry" / "results",
        )
        shutil.rmtree(RUNS, ignore_errors=True)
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
    if args.only:
        runs = [r for r in runs if r.method.name.startswith(args.only)]
    if args.list:
        for run in runs:
            print(
                f"{run.method.name:32s} s{run.seed} {run.frames:>7d}  done={frames_done(run):>7d}  {unavailable(run) or ''}"
            )
        return
    notes: list[str] = []
    if args.report_only:
        print(write_report(runs, notes))
        return
    RUNS.mkdir(parents=True, exist_ok=True)
    log = (RUNS / "learning.log").open("a")
    for run in runs:
        if frames_done(run) >= run.frames:
            continue
        if run.method.learned is not None:
            pretrain_features(run.method.learned, log)  # once per family, when first needed
        why = unavailable(run)
        if why is not None:
            print(f"[learning] skip {run.method.name} s{run.seed}: {why}", file=log, flush=True)
            continue
        execute(run, log, max_frames=args.max_frames)
        write_report(runs, notes)
    print(write_report(runs, notes))


if __name__ == "__main__":
    main()
