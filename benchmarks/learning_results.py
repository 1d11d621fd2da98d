"""What the learning benchmark's runs have produced so far: their ``eval.csv`` rows, how far each
run got, and why a run cannot start (``learning.py`` runs, ``learning_report.py`` reports).

``learning_plan.RUNS`` is read at call time: ``learning.py --dry-run`` points it elsewhere.
"""

from __future__ import annotations

import csv
import re
from collections import defaultdict
from pathlib import Path

import learning_plan
from learning_plan import METHODS, MW_SPLITS, REACHER_SPLITS, REPORT_FRAMES, Run, features_ckpt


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


# families whose pretraining failed in this process (``learning.pretrain_features`` adds them)
FAILED_PRETRAIN: set[str] = set()


def unavailable(run: Run) -> str | None:
    """Why ``run`` cannot run now (a missing recipe or features checkpoint), else None."""
    if not run.method.recipe.is_file():
        return f"{run.method.recipe.relative_to(learning_plan.ROOT)} does not exist yet"
    family = run.method.learned
    if family is not None and not features_ckpt(family).is_file() and family in FAILED_PRETRAIN:
        return f"pretrain_features.py failed for {family} (see benchmarks/runs/learning.log)"
    return None


def seed_dirs(name: str) -> list[tuple[int, Path]]:
    """``(seed, folder)`` of every run of method ``name``: exactly ``<name>_s<digits>``, so that
    ``acsf_metric_ln`` does not take ``acsf_metric_ln_std_s0`` for one of its seeds."""
    pattern = re.compile(rf"{re.escape(name)}_s(\d+)")
    found = (
        (pattern.fullmatch(p.name), p) for p in learning_plan.RUNS.glob(f"{name}_s*") if p.is_dir()
    )
    return sorted((int(m.group(1)), p) for m, p in found if m)


def collect_results() -> dict[str, dict[int, dict[int, dict[tuple[int, str], dict[str, float]]]]]:
    """``method name -> seed -> eval rows`` for every run folder with an ``eval.csv``."""
    results: dict = defaultdict(dict)
    for name, method in METHODS.items():
        for seed, run_dir in seed_dirs(name):
            rows = read_eval(run_dir / method.agent / "eval.csv")
            if rows:
                results[name][seed] = rows
    return results
