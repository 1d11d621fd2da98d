"""recipes/metaworld_multitask.py on tiny budgets: joint and single-task, ACSF and SAC."""

from __future__ import annotations

from pathlib import Path

import pytest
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


@pytest.fixture(scope="module")
def joint_run(tmp_path_factory) -> Path:
    """ACSF and SAC trained jointly on both tasks (TINY); the transfer test fine-tunes its ACSF."""
    run_dir = tmp_path_factory.mktemp("metaworld") / "run"
    run_recipe(run_dir, "agent=both", *TINY, script="metaworld_multitask.py")
    return run_dir


class TestMetaWorldRecipe:
    def test_joint_acsf_and_sac(self, joint_run):
        run_dir = joint_run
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


class TestTransferMetaWorld:
    def test_each_agent_from_its_own_pretraining(self, tmp_path, joint_run):
        # ACSF and SAC pretrained in different folders with different settings, as the
        # learning benchmark leaves them; per_agent gives each arm its own pretraining's
        acsf, sac = joint_run, tmp_path / "sac_run"
        run_recipe(
            sac, "agent=sac", "network.layer_norm=false", *TINY, script="metaworld_multitask.py"
        )
        common = [
            *TINY,
            f"pretrained.acsf={acsf / 'acsf'}",
            f"pretrained.sac={sac / 'sac'}",
            "arms=[acsf_finetune,sac_finetune]",
            "finetune.frames=150",
            f"results={tmp_path / 'page' / 'transfer.md'}",
        ]
        refused = run_recipe(
            tmp_path / "xfer_bad", *common, script="transfer_metaworld.py", fails=True
        )
        assert "layer_norm" in refused.stderr
        run_dir = tmp_path / "xfer"
        run_recipe(
            run_dir,
            *common,
            "+per_agent.sac.network.layer_norm=false",
            script="transfer_metaworld.py",
        )
        for arm in ("acsf_finetune", "sac_finetune"):
            rows = read_rows(run_dir / arm / "eval.csv")
            assert {r["frames"] for r in rows} == {"300", "450"}  # zero-shot point, then 150 more
            assert {r["split"] for r in rows} == {"reach-wall-v3", "door-close-v3"}
        page = (tmp_path / "page" / "transfer.md").read_text()
        assert f"sac `{sac / 'sac'}` (features=reward, layer_norm=False)" in page
        assert "| sac_finetune | reach-wall-v3 | 0: " in page

    def test_a_bad_arm_is_refused_before_any_run(self, tmp_path):
        bad = run_recipe(
            tmp_path / "xfer", "arms=[acsf_retrain]", script="transfer_metaworld.py", fails=True
        )
        assert "arms ['acsf_retrain']: expected <acsf|sac>_<finetune|scratch>" in bad.stderr
        assert not list(tmp_path.rglob("eval.csv"))  # no arm started
