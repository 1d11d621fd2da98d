"""Every example the site includes (``docs/examples/*.py``) runs, and does what its page says."""

from __future__ import annotations

import re
import runpy
from pathlib import Path

import torch

from acsf_torchrl.modules import BaselinedMLP

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
TESTED = {"docs/examples/own_agent.py", "docs/examples/reacher_loop.py"}


def included_files() -> set[str]:
    pages = "\n".join(p.read_text() for p in DOCS.rglob("*.md"))
    return set(re.findall(r'--8<-- "(docs/examples/[^":]+)', pages))


class TestIncludedExamples:
    def test_every_included_example_is_run_here(self) -> None:
        assert included_files() == TESTED
        assert {f"docs/examples/{p.name}" for p in (DOCS / "examples").glob("*.py")} == TESTED

    def test_own_agent_trains_on_pendulum_with_phi_dot_w_its_reward(self) -> None:
        example = runpy.run_path(str(DOCS / "examples" / "own_agent.py"))
        losses, data = example["train"](total_frames=200)
        assert sorted(k for k in losses.keys() if k.startswith("loss_")) == [
            "loss_actor",
            "loss_alpha",
            "loss_psi",
        ]
        assert all(torch.isfinite(v).all() for v in losses.values())
        w = torch.tensor([-1.0, -0.1, -0.001])
        reward = (data["next", "features"] * w).sum(-1, keepdim=True)
        torch.testing.assert_close(reward, data["next", "reward"], atol=1e-4, rtol=1e-5)

    def test_reacher_loop_trains(self) -> None:
        namespace = runpy.run_path(str(DOCS / "examples" / "reacher_loop.py"))
        losses, buffer = namespace["losses"], namespace["buffer"]
        assert sorted(k for k in losses.keys() if k.startswith("loss_")) == [
            "loss_actor",
            "loss_alpha",
            "loss_psi",
        ]
        assert all(torch.isfinite(v).all() for k, v in losses.items() if k.startswith("loss_"))
        assert len(buffer) == 300  # every collected frame went in
        # as the recipe: eq. 8's four features, psi on the goal's baseline, the actor's inputs
        # standardised
        assert buffer[:]["next", "features"].shape[-1] == 4
        assert isinstance(namespace["loss"].psi_network.module, BaselinedMLP)
        scales = [b for n, b in namespace["actor"].named_buffers() if n.endswith("input_scale")]
        assert scales and not torch.equal(scales[0], torch.ones_like(scales[0]))
