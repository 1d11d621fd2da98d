"""recipes/transfer_reacher.py end to end on a tiny trained agent."""

from __future__ import annotations

import shutil

from recipe_runner import run_recipe


class TestTransferReacherRecipe:
    def test_zero_shot_table_from_tiny_agents(self, tmp_path):
        # ACSF and SAC trained in separate run folders, as the learning benchmark does
        run_dir, sac_dir = tmp_path / "acsf_agent", tmp_path / "sac_agent"
        for folder, agent, seed in ((run_dir, "acsf", 0), (sac_dir, "sac", 5)):
            run_recipe(
                folder,
                f"agent={agent}",
                f"seed={seed}",
                "collector.total_frames=200",
                "collector.init_random_frames=100",
                "collector.frames_per_batch=100",
                "network.num_cells=[16,16]",
                "optim.batch_size=16",
                "env.max_episode_steps=20",
                "eval.every_frames=200",
            )
        # an agent copied without its run record: the seed comes from its checkpoint
        shutil.rmtree(sac_dir / ".hydra")
        results = tmp_path / "transfer.md"
        run_recipe(
            run_dir,
            f"sac_run_dir={sac_dir}",
            f"results={results}",
            "inference.num_transitions=[10]",
            "gpi.cover_goals=2",
            "gpi.num_samples=1",
            "gpi.uniform.num_uniform=4",
            "eval.episodes_per_goal=1",
            "nongoal.episodes=1",
            "nongoal.num_transitions=10",
            "env.max_episode_steps=20",
            script="transfer_reacher.py",
        )
        text = results.read_text()
        assert "| GPI, train goals (8) | 10 |" in text
        assert "| SAC actor, true goal |" in text
        assert "| GPI, train goals + inferred goal (9) | 10 |" in text
        assert "| ACSF actor, inferred goal | 10 |" in text
        assert "| best single train-goal policy (hindsight) | - |" in text
        assert "| held-out goals |" in text
        assert "| GPI, train goals (8), 4 samples + mean of the top 4 | 10 |" in text
        row = "| GPI, train goals (8), 4 samples + mean of the top 4 + 4 uniform actions | 10 |"
        assert row in text
        assert "hidden [16, 16],\ntraining seed 0); SAC from" in text
        assert "(the same sizes, relu in Q,\ntraining seed 5). Transfer seed 0" in text
        assert (run_dir / "transfer.csv").stat().st_size > 0
