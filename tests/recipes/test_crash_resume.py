"""The crash test: real recipe runs SIGKILLed at several moments, resumed, and compared.

Each killed run is continued (``resume=true``, or a fresh start when it died before its
first checkpoint) and must end exactly where an uninterrupted run of the same seed ends:
the same frames, replay contents, networks, evaluation rows and logger rows, none repeated.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from recipe_runner import read_rows, run_recipe

from acsf_torchrl.training.agent import make_replay_buffer
from acsf_torchrl.training.run_state import load_run
from benchmarks.robustness_actions import TINY_SIZES  # the robustness catalogue's tiny run

CRASH = str(Path(__file__).with_name("crash_runner.py"))
# checkpoints every 200 frames fall between episodes (50 steps): resumes replay exactly
SMALL = ["collector.total_frames=600", "eval.every_frames=200", *TINY_SIZES]


def _final(run_dir: Path) -> tuple[dict, dict]:
    rb = make_replay_buffer(1000, 16, torch.device("cpu"))
    state = load_run(run_dir / "acsf" / "checkpoint", rb)
    return state, rb.storage[: len(rb)].to_dict()


def _logs(run_dir: Path) -> dict[str, str]:
    scalars = run_dir / "acsf" / "logs"
    return {str(p.relative_to(scalars)): p.read_text() for p in scalars.glob("*/scalars/**/*.csv")}


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> Path:
    run_dir = tmp_path_factory.mktemp("crash") / "whole"
    run_recipe(run_dir, *SMALL)
    return run_dir


def _assert_same_run(run_dir: Path, reference: Path) -> None:
    rows, expected = (
        read_rows(run_dir / "acsf" / "eval.csv"),
        read_rows(reference / "acsf" / "eval.csv"),
    )
    assert [(r["frames"], r["split"]) for r in rows] == [
        (str(f), s) for f in (0, 200, 400, 600) for s in ("train", "test")
    ]
    assert rows == expected  # the same numbers, no row twice
    logs, expected_logs = _logs(run_dir), _logs(reference)
    assert logs.keys() == expected_logs.keys() and len(logs) > 3
    for name, text in expected_logs.items():
        assert logs[name] == text, name
    (state, replay), (ref_state, ref_replay) = _final(run_dir), _final(reference)
    assert (state["frames"], state["updates"]) == (ref_state["frames"], ref_state["updates"])
    assert state["frames"] == 600 and len(replay) > 0
    flat = lambda d: {k: v for k, v in torch.utils._pytree.tree_flatten_with_path(d)[0]}  # noqa: E731
    assert flat(replay).keys() == flat(ref_replay).keys()
    for key, value in flat(ref_replay).items():
        assert torch.equal(flat(replay)[key], value), key
    for name, value in ref_state["loss"].items():
        assert torch.equal(state["loss"][name], value), name


class TestCrashAndResume:
    def test_killed_between_an_eval_and_its_checkpoint_then_during_a_write(
        self, tmp_path, uninterrupted
    ):
        run_dir = tmp_path / "run"
        # killed after the eval rows at 400, before the checkpoint at 400: resumes from 200
        run_recipe(run_dir, *SMALL, "kill_at=eval:400", script=CRASH, fails=True)
        assert read_rows(run_dir / "acsf" / "eval.csv")[-1]["frames"] == "400"
        # resumed, then killed inside the last checkpoint write: resumes from 400
        run_recipe(
            run_dir, *SMALL, "resume=true", "kill_at=checkpoint:600", script=CRASH, fails=True
        )
        assert (run_dir / "acsf" / "checkpoint.tmp" / "state.pt").is_file()
        run_recipe(run_dir, *SMALL, "resume=true")
        _assert_same_run(run_dir, uninterrupted)

    def test_killed_before_the_first_checkpoint_then_restarted(self, tmp_path, uninterrupted):
        run_dir = tmp_path / "run"
        run_recipe(run_dir, *SMALL, "kill_at=first_checkpoint:200", script=CRASH, fails=True)
        assert read_rows(run_dir / "acsf" / "eval.csv")  # the rows at 0 and 200 exist
        refused = run_recipe(run_dir, *SMALL, "resume=true", fails=True)
        assert "holds no checkpoint" in refused.stderr
        # a fresh start in the same folder neither appends to its records nor repeats them
        run_recipe(run_dir, *SMALL)
        _assert_same_run(run_dir, uninterrupted)
