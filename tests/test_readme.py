from __future__ import annotations

import importlib.util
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
