"""Runs a recipe as its command line would: in a fresh Python process, or its ``main`` in this one.

The one home of "run ``recipes/<script> run_dir=... <overrides>`` and report how it ended",
for the robustness catalogue (``robustness_actions.py``) and the tests
(``tests/recipes/recipe_runner.py``). A subprocess is what a user runs; in this process the
script's ``main`` gets the config its command line composes (Hydra ``compose``), which skips a
fresh interpreter's ~5-9 s of imports. Either way the result is a
:class:`subprocess.CompletedProcess`: exit status, and in this process ``stderr`` holds the
traceback the script would die of (what prints to the console is not captured).
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import subprocess
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path

from hydra import compose, initialize_config_dir

ROOT = Path(__file__).resolve().parents[1]
RECIPES = ROOT / "recipes"

__all__ = ["RECIPES", "ROOT", "run_recipe"]


def run_recipe(
    run_dir: Path,
    overrides: Sequence[str] = (),
    *,
    script: str | Path = "multigoal_reacher.py",
    in_process: bool = False,
) -> subprocess.CompletedProcess:
    """``python <script> run_dir=<run_dir> <overrides>`` from the run's parent folder.

    ``script`` is a recipe's file name (in ``recipes/``) or a path (a harness that wraps one).
    ``in_process`` calls a recipe's ``main`` here instead; a harness always runs as a process.
    """
    script = Path(script) if Path(script).is_absolute() else RECIPES / script
    run_dir = Path(run_dir)
    run_dir.parent.mkdir(parents=True, exist_ok=True)
    args = [f"run_dir={run_dir}", *overrides]
    if in_process and script.parent == RECIPES:
        return _in_process(run_dir, script, args)
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])),
        "MUJOCO_GL": "disable",
        "WANDB_MODE": "offline",
        "OMP_NUM_THREADS": "1",
    }
    return subprocess.run(
        [sys.executable, str(script), *args],
        cwd=run_dir.parent,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


def _recipe_module(script: Path):
    loaded = sys.modules.get(script.stem)
    if loaded is not None and Path(getattr(loaded, "__file__", "")).resolve() == script:
        return loaded
    spec = importlib.util.spec_from_file_location(script.stem, script)
    module = importlib.util.module_from_spec(spec)
    sys.modules[script.stem] = module
    spec.loader.exec_module(module)
    return module


def _in_process(run_dir: Path, script: Path, args: list[str]) -> subprocess.CompletedProcess:
    stderr, returncode = "", 0
    with contextlib.chdir(run_dir.parent), initialize_config_dir(str(RECIPES), version_base="1.3"):
        try:  # a config Hydra refuses fails here, as the command line would
            _recipe_module(script).main(compose(script.stem, args))
        except Exception as error:  # what the script would die of, as its traceback
            stderr, returncode = "".join(traceback.format_exception(error)), 1
    return subprocess.CompletedProcess(["in-process", script.name, *args], returncode, "", stderr)
