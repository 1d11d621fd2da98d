"""``network.psi_head`` in the reacher recipe: saved, rebuilt, kept on resume, refused where the
loss's ``w`` is not eq. 8's closed form."""

from __future__ import annotations

import pytest
import torch
from omegaconf import OmegaConf
from recipe_runner import TINY, run_recipe

from acsf_torchrl.checkpoint import load_checkpoint
from acsf_torchrl.envs import make_multigoal_reacher
from acsf_torchrl.modules import (
    GoalCentredHead,
    QAlignedHead,
    ReacherL2Features,
    ReacherL2TaskWeights,
)
from acsf_torchrl.training.config import validate_config
from acsf_torchrl.training.run_state import load_agent


class TestPsiHeadRecipe:
    @pytest.mark.parametrize(
        ("name", "head_class"), [("q_aligned", QAlignedHead), ("goal_centred", GoalCentredHead)]
    )
    def test_saved_rebuilt_and_kept_on_resume(self, tmp_path, name, head_class):
        run_dir = tmp_path / "run"
        head = f"network.psi_head={name}"
        run_recipe(run_dir, "agent=acsf", *TINY, head, "stop_after_frames=300")
        ckpt = run_dir / "acsf" / "checkpoint"
        state = load_checkpoint(ckpt / "state.pt")
        assert state["sizes"]["psi_head"] == name and state["updates"] > 0
        # a resume with the plain head would train another psi: refused by name
        bad = run_recipe(run_dir, *TINY, "agent=acsf", "resume=true", fails=True)
        assert f"psi_head='{name}'" in bad.stderr
        spec = make_multigoal_reacher("train").action_spec
        _, loss, _ = load_agent(
            ckpt, action_spec=spec, task_weights=ReacherL2TaskWeights(), phi=ReacherL2Features()
        )
        assert isinstance(loss.psi_network.module.head, head_class)
        for name, value in state["loss"].items():
            assert torch.equal(loss.state_dict()[name], value), name

    @pytest.mark.parametrize(
        ("overrides", "message"),
        [
            ({"network": {"psi_head": "aligned"}}, r"network\.psi_head='aligned': expected one of"),
            (
                {"network": {"psi_head": "q_aligned"}, "features": "learned"},
                r"features in \('handcrafted',\).*got features='learned'",
            ),
            (
                {
                    "network": {"psi_head": "q_aligned"},
                    "features": "handcrafted",
                    "feature_scaling": {"method": "standardize"},
                },
                r"feature_scaling\.method=none.*'standardize'",
            ),
            (
                {
                    "network": {"psi_head": "goal_centred"},
                    "features": "handcrafted",
                    "feature_scaling": {"method": "none", "weight_l1": 0.2},
                },
                r"feature_scaling\.weight_l1=null.*feature_scaling\.weight_l1=0\.2",
            ),
        ],
    )
    def test_refused_where_it_cannot_read_w(self, overrides, message):
        with pytest.raises(ValueError, match=message):
            validate_config(OmegaConf.create(overrides))
