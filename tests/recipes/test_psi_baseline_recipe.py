"""``network.psi_baseline`` in the reacher recipe: saved, resumed, rebuilt, refused where it
cannot be built."""

from __future__ import annotations

import pytest
import torch
from omegaconf import OmegaConf
from recipe_runner import TINY, run_recipe

from acsf_torchrl.checkpoint import load_checkpoint
from acsf_torchrl.envs import make_multigoal_reacher
from acsf_torchrl.modules import FeatureStandardizer, ReacherL2Features, ReacherL2TaskWeights
from acsf_torchrl.modules.psi_baseline import BaselinedMLP
from acsf_torchrl.training.agent import psi_baseline_for
from acsf_torchrl.training.config import validate_config
from acsf_torchrl.training.run_state import load_agent

BASELINE = "network.psi_baseline=auto"  # the goal's, for hand-crafted features


class TestPsiBaselineRecipe:
    def test_saved_resumed_and_rebuilt_with_its_baseline(self, tmp_path):
        run_dir = tmp_path / "run"
        run_recipe(run_dir, "agent=both", *TINY, BASELINE, "stop_after_frames=300")
        state = load_checkpoint(run_dir / "acsf" / "checkpoint" / "state.pt")
        assert state["sizes"]["psi_baseline"] == "goal" and state["updates"] > 0
        # SAC has no features: it has no baseline
        assert (
            load_checkpoint(run_dir / "sac" / "checkpoint" / "state.pt")["sizes"]["psi_baseline"]
            == "none"
        )
        # a resume without it would train another psi: refused by name
        none = "network.psi_baseline=none"
        bad = run_recipe(run_dir, *TINY, "agent=acsf", none, "resume=true", fails=True)
        assert "psi_baseline='goal'" in bad.stderr
        run_recipe(run_dir, *TINY, "agent=acsf", BASELINE, "resume=true")
        last = load_checkpoint(run_dir / "acsf" / "checkpoint" / "state.pt")
        assert last["frames"] == 600
        # rebuilt from the checkpoint with the run's phi: the same psi, baseline included
        spec = make_multigoal_reacher("train").action_spec
        ckpt = run_dir / "acsf" / "checkpoint"
        _, loss, _ = load_agent(
            ckpt, action_spec=spec, task_weights=ReacherL2TaskWeights(), phi=ReacherL2Features()
        )
        assert isinstance(loss.psi_network.module, BaselinedMLP)
        for name, value in last["loss"].items():
            assert torch.equal(loss.state_dict()[name], value), name
        weight = loss.psi_network_params.get(("module", "baseline", "weight"))[0]
        # eq. 8's features (the constant kept) times the default's one factor (weight_l1=auto):
        # 1 / (1 - 0.99) / scale each, psi_H's 0
        scale = FeatureStandardizer.from_state_dict(last["feature_scaler"]).scale
        # one factor for all four, phi scaled up (||w||_1 1.35 -> 0.2)
        assert torch.allclose(scale, scale[0].expand(4)) and scale[0] < 1
        assert weight.shape == (4, 5)
        torch.testing.assert_close(weight[:, :4].diag(), 100.0 / scale)
        assert weight[:, 4].abs().max() == 0

    def test_refused_for_features_it_cannot_read(self, tmp_path):
        goal = "network.psi_baseline=goal"
        bad = run_recipe(tmp_path / "run", *TINY, goal, "features=learned", fails=True)
        assert "psi_baseline=goal computes phi of the state" in bad.stderr
        assert "features in ('handcrafted',), got features='learned'" in bad.stderr
        assert not (tmp_path / "run" / ".hydra").exists()  # refused before anything ran

    def test_auto_builds_none_for_learned_features(self, tmp_path):
        cfg = {"network": {"psi_baseline": "auto"}, "features": "learned"}
        validate_config(OmegaConf.create(cfg))  # auto: no baseline where none can be built
        with pytest.raises(ValueError, match=r"network\.psi_baseline='goals': expected one of"):
            validate_config(OmegaConf.create({"network": {"psi_baseline": "goals"}}))
        assert psi_baseline_for("auto", "acsf", "learned") == "none"
        assert psi_baseline_for("goal", "sac", "handcrafted") == "none"  # SAC has no psi
