from __future__ import annotations

import importlib.util
import re
import subprocess
from pathlib import Path

import torch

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


def _readme_snippet() -> str:
    match = re.search(
        r"<!-- sfsac-loop[^\n]*-->\s*```python\n(.*?)\n```",
        (ROOT / "README.md").read_text(),
        flags=re.S,
    )
    assert match is not None, "README has no <!-- sfsac-loop --> python block"
    return match.group(1)


class TestSFSACLossSnippet:
    def test_the_readme_loop_trains(self):
        namespace: dict = {}
        exec(compile(_readme_snippet(), "README.md (sfsac-loop)", "exec"), namespace)
        losses, buffer = namespace["losses"], namespace["buffer"]
        assert sorted(k for k in losses.keys() if k.startswith("loss_")) == [
            "loss_actor",
            "loss_alpha",
            "loss_psi",
        ]
        assert all(torch.isfinite(v).all() for k, v in losses.items() if k.startswith("loss_"))
        assert len(buffer) == 300  # every collected frame went in
