from __future__ import annotations

import importlib.util
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _readme_command(name: str) -> str:
    spec = importlib.util.spec_from_file_location(
        "readme_command", ROOT / ".ci" / "readme_command.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.quickstart_command(name, (ROOT / "README.md").read_text())


class TestQuickstart:
    def test_ci_runs_the_readme_test_command(self):
        out = subprocess.run(
            ["python3", str(ROOT / ".ci" / "readme_command.py"), "test", str(ROOT / "README.md")],
            capture_output=True,
            text=True,
            check=True,
        )
        assert out.stdout.strip() == _readme_command("test")
        ci = (ROOT / ".ci" / "run").read_text()
        assert 'readme_command.py" test' in ci and 'bash -c "$cmd"' in ci

    def test_commands_install_cpu_torch_first_in_a_fresh_venv(self):
        for name in ("install", "test"):
            cmd = _readme_command(name)
            assert cmd.startswith("python3 -m venv ")
            assert cmd.index("pip install torch==2.13.0") < cmd.index("pip install -e")
        assert "pytest" in _readme_command("test")

    def test_main_command_script_exists(self):
        script = _readme_command("install").rsplit("python ", 1)[-1].split()[0]
        assert (ROOT / script).is_file(), script


class TestFrontDoor:
    def test_every_relative_link_resolves(self):
        # the README links the site's pages as files, which GitHub renders too
        readme = (ROOT / "README.md").read_text()
        links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", readme)
        local = [link for link in links if not link.startswith(("http://", "https://"))]
        assert "docs/own_agent.md" in local and "docs/concepts.md" in local
        missing = [link for link in local if not (ROOT / link).exists()]
        assert not missing, f"README links to files that do not exist: {missing}"

    def test_the_loop_example_lives_in_docs(self):
        # one home: the README links the example the site includes and the tests run
        assert "<!-- sfsac-loop" not in (ROOT / "README.md").read_text()
        assert (ROOT / "docs" / "examples" / "reacher_loop.py").is_file()


def _readme_block(marker: str, fence: str) -> str:
    """The fenced block right after ``<!-- marker -->`` in the README."""
    readme = (ROOT / "README.md").read_text()
    match = re.search(rf"<!-- {marker} -->\s*```{fence}\n(.*?)\n```", readme, flags=re.S)
    assert match is not None, f"README has no <!-- {marker} --> {fence} block"
    return match.group(1)


class TestOwnLoopSnippet:
    def test_the_snippet_computes_the_losses_and_steps_the_optimizer(self):
        import torch
        from torch.optim.optimizer import register_optimizer_step_pre_hook

        code = _readme_block("own-loop", "python")
        # the public API only: everything it needs from the package is re-exported at the top
        assert "from acsf_torchrl import" in code and "acsf_torchrl." not in code
        before: dict[int, torch.Tensor] = {}

        def keep_parameters(optimizer, args, kwargs):
            for group in optimizer.param_groups:
                for p in group["params"]:
                    before[id(p)] = p.detach().clone()

        hook = register_optimizer_step_pre_hook(keep_parameters)
        try:
            namespace: dict = {}
            exec(compile(code, "README.md <!-- own-loop -->", "exec"), namespace)
        finally:
            hook.remove()

        losses, loss = namespace["losses"], namespace["loss"]
        for key in ("loss_psi", "loss_actor", "loss_alpha", "alpha", "entropy", "q_value"):
            assert key in losses.keys(), key
            assert torch.isfinite(losses[key]).all(), key
        assert before, "the snippet never stepped an optimizer"
        # the step moved psi's and the actor's parameters (one gradient reached both)
        for name, params in (
            ("psi", loss.qvalue_network_params),
            ("actor", loss.actor_network_params),
        ):
            moved = [
                not torch.equal(before[id(p)], p.detach())
                for p in params.values(include_nested=True, leaves_only=True)
                if id(p) in before
            ]
            assert moved and any(moved), f"the optimizer step left the {name} unchanged"


class TestOptions:
    def test_every_listed_override_composes_and_validates(self):
        from hydra import compose, initialize_config_dir
        from omegaconf import OmegaConf

        from acsf_torchrl.training.config import validate_config

        readme = (ROOT / "README.md").read_text()
        listed = readme.split("<!-- options -->", 1)[1].split("\n\n", 1)[0]
        items = [line for line in listed.splitlines() if line.startswith("- ")]
        spans = [s for item in items for s in re.findall(r"`([^`]+)`", item) if "=" in s]
        assert len(items) >= 10 and len(spans) >= len(items)
        with initialize_config_dir(config_dir=str(ROOT / "recipes"), version_base="1.3"):
            for span in spans:
                cfg = compose(config_name="multigoal_reacher", overrides=span.split())
                OmegaConf.resolve(cfg)
                validate_config(cfg)
