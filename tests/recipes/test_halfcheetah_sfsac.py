"""recipes/halfcheetah_sfsac.py end to end on a tiny budget: SF-SAC over w, and a SAC specialist."""

from __future__ import annotations

import pytest
from recipe_runner import read_rows, run_recipe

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

    def test_sac_specialist_on_its_own_w(self, tmp_path):
        run_dir = tmp_path / "sac"
        run_recipe(run_dir, "agent=sac", "task=[-1.0,1.0]", *TINY, script="halfcheetah_sfsac.py")
        rows = read_rows(run_dir / "eval.csv")
        assert [(r["policy"], r["w_forward"], r["w_ctrl"]) for r in rows] == [
            ("sac", "-1.0", "1.0")
        ]
