from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from acsf_torchrl.objectives import load_decomposition

RECIPES = Path(__file__).resolve().parents[2] / "recipes"
_spec = importlib.util.spec_from_file_location(
    "pretrain_features", RECIPES / "pretrain_features.py"
)
recipe = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(recipe)

TINY = [
    "data.episodes_per_task=3",
    "data.test_episodes_per_task=2",
    "env.max_episode_steps=10",
    "data.progress=false",
    "optim.steps=20",
    "optim.batch_size=32",
    "model.phi_cells=[16]",
    "model.w_cells=[8]",
    "model.mlp_cells=[16]",
    "log_every=10",
    "threads=1",
]


def config(tmp_path: Path, *overrides: str):
    with initialize_config_dir(config_dir=str(RECIPES), version_base=None):
        return compose(
            "pretrain_features",
            [*TINY, f"data.path={tmp_path / 'data'}", f"checkpoint={tmp_path / 'phi_w.pt'}", *overrides],
        )  # fmt: skip


class TestPretrainFeaturesRecipe:
    def test_joint_end_to_end_and_checkpoint(self, tmp_path):
        metrics = recipe.run(config(tmp_path))
        for key in ("seen_r2", "seen_mse", "unseen_r2", "unseen_refit_r2"):
            assert key in metrics
        assert metrics["train_transitions"] > 0
        _, w, ckpt = load_decomposition(tmp_path / "phi_w.pt", feature_dim=4)
        assert ckpt["method"] == "joint" and w is not None
        assert ckpt["metrics"]["seen_r2"] == metrics["seen_r2"]
        with pytest.raises(ValueError, match="expects feature_dim=8"):
            load_decomposition(tmp_path / "phi_w.pt", feature_dim=8)
        # the second run loads the saved data instead of collecting it again
        assert (tmp_path / "data" / "test").is_dir()
        again = recipe.run(config(tmp_path, "method=stagewise"))
        assert again["train_transitions"] == metrics["train_transitions"]
        _, w, ckpt = load_decomposition(tmp_path / "phi_w.pt", feature_dim=4)
        assert w is None and ckpt["heads"].shape == (8, 4)  # one head per training goal

    def test_hand_crafted_phi_needs_its_dimension(self, tmp_path):
        with pytest.raises(ValueError, match=r"model\.feature_dim=4"):
            recipe.run(config(tmp_path, "method=fixed_phi", "model.feature_dim=8"))
