"""Runs a recipe script: its ``main`` in this process by default, or as a user would (a subprocess)."""

from __future__ import annotations

import csv
import subprocess
from pathlib import Path

from benchmarks import recipe_process

ROOT = recipe_process.ROOT
# the reacher recipe on tiny sizes: checkpoints at 200 and 400 fall between episodes (50 steps)
TINY = [
    "collector.total_frames=600",
    "collector.init_random_frames=200",
    "collector.frames_per_batch=100",
    "eval.every_frames=300",
    "checkpoint.every_frames=200",
    "network.num_cells=[32,32]",
    "optim.batch_size=32",
    "env.max_episode_steps=50",
    "logger.backend=csv",
    # the defaults' calibrations (standardised inputs, the constant feature dropped), made cheap
    "network.input_frames=100",
    "feature_scaling.frames=100",
]
# an in-run pretraining of learned phi / w small enough for a test
TINY_PRETRAIN = [
    "+pretrain.optim.steps=50",
    "+pretrain.data.episodes_per_task=2",
    "+pretrain.data.test_episodes_per_task=2",
    "+pretrain.env.max_episode_steps=20",
]


def run_recipe(
    run_dir: Path,
    *overrides: str,
    script: str = "multigoal_reacher.py",
    fails: bool = False,
    in_process: bool = True,
) -> subprocess.CompletedProcess:
    """Runs ``recipes/<script> run_dir=<run_dir> <overrides>``; asserts it succeeds (or fails).

    By default the script's ``main`` runs in this process, on the config its command line
    composes (:func:`benchmarks.recipe_process.run_recipe`): a fresh interpreter's imports cost
    ~5-9 s a run, most of the test suite's time, and the recipe seeds and sets up everything it
    uses from its config. ``stderr`` is then the traceback the script would die of.
    ``in_process=False`` starts the script as a user would, for what only a real process shows
    (a fresh interpreter's state, worker processes, the compiler's caches, the logger's files on
    exit); a harness script (an absolute path) always runs that way.
    """
    result = recipe_process.run_recipe(run_dir, overrides, script=script, in_process=in_process)
    assert (result.returncode != 0) == fails, result.stderr[-3000:]
    return result


def read_rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))
