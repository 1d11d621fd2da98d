"""Recipes compose the package and never each other; only conftests touch ``sys.path``."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RECIPES = sorted((ROOT / "recipes").glob("*.py"))


def imported_modules(path: Path) -> set[str]:
    """The top-level names of every module ``path`` imports (``from x.y import z`` -> ``x``)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            names.add("." if node.level else (node.module or "").split(".")[0])
    return names


def touches_sys_path(path: Path) -> bool:
    for node in ast.walk(ast.parse(path.read_text())):
        if (
            isinstance(node, ast.Attribute)
            and node.attr == "path"
            and isinstance(node.value, ast.Name)
            and node.value.id == "sys"
        ):
            return True
    return False


class TestRecipeImports:
    def test_there_are_recipes_to_check(self):
        assert {p.stem for p in RECIPES} >= {"multigoal_reacher", "metaworld_multitask"}

    def test_no_recipe_imports_another_recipe_or_a_sibling_module(self):
        siblings = {p.stem for p in RECIPES} | {"utils"}
        found = {p.name: sorted(imported_modules(p) & siblings) for p in RECIPES}
        found |= {p.name: ["relative import"] for p in RECIPES if "." in imported_modules(p)}
        assert not {k: v for k, v in found.items() if v}, found

    def test_the_check_sees_an_import_of_a_recipe(self, tmp_path):
        bad = tmp_path / "bad.py"
        bad.write_text("from multigoal_reacher import run\nimport utils\n")
        assert imported_modules(bad) >= {"multigoal_reacher", "utils"}

    def test_no_module_is_named_utils(self):
        named = [
            p.relative_to(ROOT).as_posix()
            for folder in ("acsf_torchrl", "recipes", "benchmarks")
            for p in (ROOT / folder).rglob("utils*")
        ]
        assert named == [], named

    def test_sys_path_only_in_conftests(self):
        sources = [*ROOT.glob("*.py"), *ROOT.glob(".ci/*.py")]
        for folder in ("acsf_torchrl", "recipes", "benchmarks", "tests"):
            sources += (ROOT / folder).rglob("*.py")
        touching = [
            p.relative_to(ROOT).as_posix()
            for p in sources
            if p.name != "conftest.py" and touches_sys_path(p)
        ]
        assert sources and not touching, touching
