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
