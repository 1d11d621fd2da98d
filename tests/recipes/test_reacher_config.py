"""The reacher recipe's config checks: every bad value is named before anything runs."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from recipe_runner import TINY, run_recipe

from acsf_torchrl.training.config import validate_config
from acsf_torchrl.training.features import pretrain_features

ROOT = Path(__file__).resolve().parents[2]


def _config(run_dir: Path, *overrides: str):
    with initialize_config_dir(str(ROOT / "recipes"), version_base="1.3"):
        return compose("multigoal_reacher", [f"run_dir={run_dir}", *TINY, *overrides])


class TestConfigChecks:
    @pytest.mark.parametrize(
        "override, message",
        [
            ("eval.every_frames=0", "eval.every_frames=0: expected an integer >= 1"),
            ("checkpoint.every_frames=0", "checkpoint.every_frames=0: expected an integer >= 1"),
            ("collector.frames_per_batch=0", "frames_per_batch=0: expected an integer >= 1"),
            ("collector.total_frames=0", "total_frames=0: expected an integer >= 1"),
            ("collector.total_frames=-5", "total_frames=-5: expected an integer >= 1"),
            ("collector.num_workers=0", "collector.num_workers=0: expected an integer >= 1"),
            ("collector.num_workers=1.5", "collector.num_workers=1.5: expected an integer >= 1"),
            ("collector.num_workers=3", "frames_per_batch=100 is not a multiple of collector.num"),
            (
                "collector.backend=dask",
                r"collector.backend='dask': expected one of \('local', 'ray'\)",
            ),
            ("replay_buffer.size=0", "replay_buffer.size=0: expected an integer >= 1"),
            (
                "replay_buffer.storage=disk",
                r"storage='disk': expected one of \('memory', 'memmap'\)",
            ),
            ("optim.batch_size=200000", "batch_size=200000 is larger than replay_buffer.size"),
            ("optim.gamma=1.5", r"optim.gamma=1.5: expected a discount in \[0, 1\)"),
            ("optim.tau=2", r"optim.tau=2: expected a soft-update rate in \(0, 1\]"),
            ("optim.tau=0", r"optim.tau=0: expected a soft-update rate in \(0, 1\]"),
            ("loss.alpha_init=0", "loss.alpha_init=0: expected a number > 0"),
            ("loss.deactivate_vmap=1", "loss.deactivate_vmap=1: expected true or false"),
            ("optim.lr=nan", "optim.lr=nan: expected a finite number > 0"),
            ("env.max_episode_steps=2.5", "max_episode_steps=2.5: expected an integer >= 1"),
            ("logger.exp_name=../..", r"logger.exp_name='../..': expected a plain name"),
            ("logger.exp_name=a/b", r"logger.exp_name='a/b': expected a plain name"),
        ],
    )
    def test_bad_values_are_named(self, tmp_path, override, message):
        with pytest.raises(ValueError, match=message):
            validate_config(_config(tmp_path / "run", override))

    @pytest.mark.parametrize(
        "name, overrides",
        [
            ("multigoal_reacher", []),
            ("multigoal_reacher", ["preset=paper", "loss=paper"]),
            ("metaworld_multitask", []),
            ("transfer_metaworld", []),
        ],
    )
    def test_shipped_configs_pass(self, name, overrides):
        with initialize_config_dir(str(ROOT / "recipes"), version_base="1.3"):
            validate_config(compose(name, overrides))

    def test_recipe_refuses_before_running(self, tmp_path):
        bad = run_recipe(
            tmp_path / "run", *TINY, "collector.frames_per_batch=0", fails=True, in_process=False
        )
        assert "collector.frames_per_batch=0: expected an integer >= 1" in bad.stderr
        assert "ZeroDivisionError" not in bad.stderr
        assert not (tmp_path / "run" / ".hydra").exists()  # nothing started, nothing recorded

    def test_a_typo_under_pretrain_is_refused(self, tmp_path):
        with pytest.raises(ValueError, match=r"'optim.stepz' is not a field"):
            pretrain_features(
                tmp_path / "features.pt",
                script=ROOT / "recipes" / "pretrain_features.py",
                env_name="reacher",
                feature_dim=4,
                seed=0,
                overrides={"optim": {"stepz": 5}},
            )
