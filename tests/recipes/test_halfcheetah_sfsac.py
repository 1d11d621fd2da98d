"""recipes/halfcheetah_sfsac.py end to end on a tiny budget: SF-SAC over w, and a SAC specialist."""

from __future__ import annotations

import pytest
import torch
from recipe_runner import read_rows, run_recipe

from acsf_torchrl.training.run_state import find_checkpoint, load_state

pytest.importorskip("gymnasium")

TINY = (
    "collector.total_frames=200",
    "collector.frames_per_batch=100",
    "collector.init_random_frames=100",
    "network.num_cells=[16,16]",
    "optim.batch_size=16",
    "env.max_episode_steps=30",
    "eval.max_steps=10",
    "eval.every_frames=200",
    "gpi.num_samples=1",
)


class TestHalfCheetahRecipe:
    def test_sfsac_evaluates_every_w_zero_shot_and_with_gpi(self, tmp_path):
        run_dir = tmp_path / "sfsac"
        run_recipe(run_dir, *TINY, script="halfcheetah_sfsac.py")
        rows = read_rows(run_dir / "eval.csv")
        seen = {(r["policy"], float(r["w_forward"])) for r in rows}
        want = {(p, w) for p in ("conditioned", "gpi") for w in (1.0, -1.0, 0.75, -0.75)}
        assert seen == want and {r["frames"] for r in rows} == {"200"}
        assert all(r["agent"] == "sfsac" and float(r["w_ctrl"]) == 1.0 for r in rows)
        # a second run into the same folder would mix two runs' rows: refused
        result = run_recipe(run_dir, *TINY, script="halfcheetah_sfsac.py", fails=True)
        assert "eval.csv exists" in result.stderr

    def test_a_killed_run_resumes_as_the_run_it_continues(self, tmp_path):
        # episodes of 50 steps, checkpoints at 200 frames: between episodes
        sizes = [
            *TINY,
            "collector.total_frames=400",
            "env.max_episode_steps=50",
            "eval.every_frames=200",
            "checkpoint.every_frames=200",
        ]
        whole, cut = tmp_path / "whole", tmp_path / "cut"
        run_recipe(whole, *sizes, script="halfcheetah_sfsac.py")
        run_recipe(cut, *sizes, "stop_after_frames=300", script="halfcheetah_sfsac.py")
        assert {r["frames"] for r in read_rows(cut / "eval.csv")} == {"200"}
        refused = run_recipe(
            cut, *sizes, "optim.lr=0.1", "resume=true", fails=True, script="halfcheetah_sfsac.py"
        )
        assert "optim" in refused.stderr and "0.1" in refused.stderr
        run_recipe(cut, *sizes, "resume=true", script="halfcheetah_sfsac.py")
        assert read_rows(cut / "eval.csv") == read_rows(whole / "eval.csv")
        ends = [load_state(find_checkpoint(d / "checkpoint")) for d in (whole, cut)]
        assert ends[0]["frames"] == ends[1]["frames"] == 400
        assert ends[0]["updates"] == ends[1]["updates"] > 0
        for name, value in ends[0]["loss"].items():
            assert torch.equal(value, ends[1]["loss"][name]), name
        logged = [
            d / "logs" / "halfcheetah_sfsac" / "scalars" / "train" / "loss_qvalue.csv"
            for d in (whole, cut)
        ]
        assert logged[0].read_text() == logged[1].read_text()

    def test_sac_specialist_on_its_own_w(self, tmp_path):
        run_dir = tmp_path / "sac"
        run_recipe(run_dir, "agent=sac", "task=[-1.0,1.0]", *TINY, script="halfcheetah_sfsac.py")
        rows = read_rows(run_dir / "eval.csv")
        assert [(r["policy"], r["w_forward"], r["w_ctrl"]) for r in rows] == [
            ("sac", "-1.0", "1.0")
        ]
