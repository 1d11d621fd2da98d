"""The reacher recipe's evaluation poses (``eval.episodes_per_goal``): more poses per goal add
episodes after the one-pose evaluation's and change nothing the run learns."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from recipe_runner import TINY, read_rows, run_recipe

from acsf_torchrl.envs import REACHER_TEST_GOALS, REACHER_TRAIN_GOALS
from acsf_torchrl.modules import make_actor
from acsf_torchrl.training.config import validate_config

ROOT = Path(__file__).resolve().parents[2]
SHORT = ("env.max_episode_steps=10",)


def _setup(tmp_path: Path, *overrides: str):
    import multigoal_reacher as recipe

    with initialize_config_dir(str(ROOT / "recipes"), version_base="1.3"):
        cfg = compose("multigoal_reacher", [f"run_dir={tmp_path}", *TINY, *SHORT, *overrides])
    return recipe.reacher_setup(cfg, torch.device("cpu"))


def _actor(setup):
    torch.manual_seed(0)  # an untrained actor: its deterministic actions still vary by state
    return make_actor(setup.observation_dim, setup.goal_dim, action_dim=2, num_cells=(16,))


class TestEvaluationPoses:
    def test_two_poses_are_the_one_pose_evaluation_and_the_next_seeds(self, tmp_path):
        actor = _actor(_setup(tmp_path))
        two = _setup(tmp_path, "eval.episodes_per_goal=2", "eval.seed=1000").evaluate(actor)
        for split, goals in (("train", REACHER_TRAIN_GOALS), ("test", REACHER_TEST_GOALS)):
            # pose j of goal i (of N) starts from seed + j N + i: pose 1 is the one-pose
            # evaluation seeded N later
            first = _setup(tmp_path, "eval.seed=1000").evaluate(actor)[split]
            second = _setup(tmp_path, f"eval.seed={1000 + len(goals)}").evaluate(actor)[split]
            assert first["return"] != second["return"]  # other start poses
            for metric in ("return", "success", "final_distance"):
                expected = (first[metric] + second[metric]) / 2
                assert two[split][metric] == pytest.approx(expected, rel=1e-12, abs=1e-12)

    @pytest.mark.parametrize("bad", [0, -1, 1.5, "two", True])
    def test_bad_pose_count_is_refused_by_name(self, tmp_path, bad):
        with initialize_config_dir(str(ROOT / "recipes"), version_base="1.3"):
            cfg = compose(
                "multigoal_reacher", [f"run_dir={tmp_path}", f"eval.episodes_per_goal={bad}"]
            )
        with pytest.raises(
            ValueError, match=r"^eval.episodes_per_goal=.*: expected an integer >= 1"
        ):
            validate_config(cfg)

    def test_more_poses_change_nothing_the_run_learns(self, tmp_path):
        logs = Path("acsf") / "logs" / "multigoal_reacher_acsf" / "scalars" / "train"
        losses, evals = {}, {}
        for poses in (1, 3):
            run_dir = tmp_path / f"poses{poses}"
            run_recipe(run_dir, *TINY, f"eval.episodes_per_goal={poses}")
            with (run_dir / logs / "loss_psi.csv").open() as f:
                losses[poses] = [row for row in csv.reader(f) if row]
            evals[poses] = read_rows(run_dir / "acsf" / "eval.csv")
        assert len(losses[1]) >= 2 and losses[3] == losses[1]
        assert [(r["frames"], r["split"]) for r in evals[3]] == [
            (r["frames"], r["split"]) for r in evals[1]
        ]
        assert [r["return"] for r in evals[3]] != [r["return"] for r in evals[1]]
