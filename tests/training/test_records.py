"""training/records.py make_logger: wandb offline by default, CSV when wandb is missing."""

from __future__ import annotations

import importlib.util

import pytest
from torchrl.record.loggers import CSVLogger

from acsf_torchrl.training.records import make_logger

WANDB = {"project": "acsf_test", "entity": None, "group": "g", "mode": "offline"}


class TestMakeLogger:
    def test_wandb_runs_offline(self, tmp_path, monkeypatch):
        pytest.importorskip("wandb")
        monkeypatch.delenv("WANDB_MODE", raising=False)
        logger = make_logger("wandb", tmp_path, exp_name="t", config={"a": 1}, wandb=WANDB)
        logger.log_scalar("x", 1.0, step=0)
        logger.experiment.finish()
        assert list((tmp_path / "wandb").glob("offline-run-*"))

    def test_without_wandb_falls_back_on_csv(self, tmp_path, monkeypatch):
        real = importlib.util.find_spec
        monkeypatch.setattr(
            importlib.util,
            "find_spec",
            lambda name, *a: None if name == "wandb" else real(name, *a),
        )
        with pytest.warns(UserWarning, match="wandb is not installed"):
            logger = make_logger("wandb", tmp_path, exp_name="t", config={"a": 1}, wandb=WANDB)
        assert isinstance(logger, CSVLogger)
        logger.log_scalar("x", 2.0, step=3)
        assert (tmp_path / "logs" / "t" / "scalars" / "x.csv").read_text().strip() == "3,2.0"

    def test_no_backend(self, tmp_path):
        assert make_logger("", tmp_path, exp_name="t", config={}, wandb=WANDB) is None
