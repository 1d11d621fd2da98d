"""recipes/metaworld_multitask.py on tiny budgets: joint and single-task, ACSF and SAC."""

from __future__ import annotations

from recipe_runner import read_rows, run_recipe

from acsf_torchrl.checkpoint import load_checkpoint

TINY = [
    "collector.total_frames=300",
    "collector.init_random_frames=150",
    "collector.frames_per_batch=150",
    "eval.every_frames=300",
    "eval.episodes_per_task=1",
    "checkpoint.every_frames=300",
    "env.max_episode_steps=50",
    "network.num_cells=[32,32]",
    "optim.batch_size=32",
]


class TestMetaWorldRecipe:
    def test_joint_acsf_and_sac(self, tmp_path):
        run_dir = tmp_path / "run"
        run_recipe(run_dir, "agent=both", *TINY, script="metaworld_multitask.py")
        assert (run_dir / "learning_curves.png").stat().st_size > 0
        for agent in ("acsf", "sac"):
            rows = read_rows(run_dir / agent / "eval.csv")
            assert {r["split"] for r in rows} == {"reach-v3", "door-close-v3"}
            assert {r["frames"] for r in rows} == {"0", "300"}
            state = load_checkpoint(run_dir / agent / "checkpoint" / "state.pt")
            assert state["frames"] == 300
            assert state["sizes"]["goal_dim"] == 2 + 3 and state["sizes"]["observation_dim"] == 36

    def test_one_task_alone(self, tmp_path):
        run_dir = tmp_path / "run"
        run_recipe(run_dir, "env.tasks=[door-close-v3]", *TINY, script="metaworld_multitask.py")
        rows = read_rows(run_dir / "acsf" / "eval.csv")
        assert {r["split"] for r in rows} == {"door-close-v3"}
        assert (
            load_checkpoint(run_dir / "acsf" / "checkpoint" / "state.pt")["sizes"]["goal_dim"]
            == 1 + 3
        )
