"""Every ``python recipes/<name>.py <overrides>`` command the docs and the README show is a
command the recipe accepts: its config composes with those overrides (Hydra raises on an
unknown field or group), and the resolved config passes the recipe's own validation."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

ROOT = Path(__file__).resolve().parents[2]
RECIPES = ROOT / "recipes"
COMMAND = re.compile(r"python3? recipes/(\w+)\.py((?: [^`#\n]*)?)")
# recipes that take no Hydra config
PLAIN_SCRIPTS = {"rollout_demo"}


def documented_commands() -> list[tuple[str, str, tuple[str, ...]]]:
    """(where, recipe, overrides) of every recipe command in README.md and docs/**/*.md."""
    found = []
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]:
        lines = page.read_text().splitlines()
        for number, line in enumerate(lines, 1):
            if number > 1 and lines[number - 2].endswith("\\"):
                continue  # read with the line it continues
            following = iter(lines[number:])
            while line.endswith("\\"):  # a shell command continued on the next line
                line = line[:-1] + next(following, "")
            for match in COMMAND.finditer(line):
                words = tuple(shlex.split(match.group(2)))
                found.append((f"{page.relative_to(ROOT)}:{number}", match.group(1), words))
    return found


COMMANDS = documented_commands()


def test_the_docs_show_commands_of_every_recipe() -> None:
    shown = {recipe for _, recipe, _ in COMMANDS}
    for script in RECIPES.glob("*.py"):
        assert script.stem in shown, f"no page shows how to run recipes/{script.name}"


@pytest.mark.parametrize(("where", "recipe", "overrides"), COMMANDS, ids=[c[0] for c in COMMANDS])
def test_a_documented_command_composes(where: str, recipe: str, overrides: tuple[str, ...]) -> None:
    assert (RECIPES / f"{recipe}.py").is_file(), f"{where}: no recipes/{recipe}.py"
    if recipe in PLAIN_SCRIPTS:
        assert not overrides, f"{where}: recipes/{recipe}.py takes no overrides"
        return
    # placeholders a reader fills in (<phi/w .pt>) are not checked for their value
    overrides = [o for o in overrides if "<" not in o and ">" not in o]
    with initialize_config_dir(config_dir=str(RECIPES), version_base="1.3"):
        cfg = compose(config_name=recipe, overrides=overrides)
    OmegaConf.resolve(cfg)
    if recipe in ("multigoal_reacher", "metaworld_multitask"):
        from acsf_torchrl.training.config import validate_config

        validate_config(cfg)
