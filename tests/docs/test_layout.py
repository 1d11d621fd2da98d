"""docs/layout.md stays true to the tree: every file it names exists, every module is named."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "layout.md"
PACKAGE = ROOT / "acsf_torchrl"


def named_paths() -> set[str]:
    return set(re.findall(r"[\w/]+\.(?:py|yaml)", PAGE.read_text()))


class TestLayoutPage:
    def test_every_named_file_exists(self):
        missing = {
            path
            for path in named_paths()
            if not (ROOT / path).is_file() and not (PACKAGE / path).is_file()
        }
        assert not missing, f"docs/layout.md names files that do not exist: {sorted(missing)}"

    def test_every_package_module_is_named(self):
        modules = {
            path.relative_to(PACKAGE).as_posix()
            for path in PACKAGE.rglob("*.py")
            if path.name != "__init__.py"
        }
        unnamed = modules - named_paths()
        assert not unnamed, f"docs/layout.md does not say who owns: {sorted(unnamed)}"


def test_every_source_file_is_under_500_lines():
    # issue 14: one concept per file; a file past 500 lines holds more than one
    long = {
        path.relative_to(ROOT).as_posix(): n
        for folder in ("acsf_torchrl", "recipes", "benchmarks", "tests")
        for path in (ROOT / folder).rglob("*.py")
        if (n := len(path.read_text().splitlines())) >= 500
    }
    assert not long, f"files of 500 lines or more (split them): {long}"
