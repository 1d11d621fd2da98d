"""Runs a recipe script in a subprocess, as a user would."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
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
    run_dir: Path, *overrides: str, script: str = "multigoal_reacher.py", fails: bool = False
) -> subprocess.CompletedProcess:
    """Runs ``recipes/<script> run_dir=<run_dir> <overrides>``; asserts it succeeds (or fails)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "disable", "WANDB_MODE": "offline"}
    # an absolute script (a test harness) is run as it is
    cmd = [sys.executable, str(ROOT / "recipes" / script), f"run_dir={run_dir}", *overrides]
    result = subprocess.run(
        cmd, cwd=run_dir.parent, env=env, capture_output=True, text=True, timeout=600
    )
    assert (result.returncode != 0) == fails, result.stderr[-3000:]
    return result


def read_rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))
