"""The documentation site builds ``--strict``, fetches nothing remote, and documents every field.

``mkdocs build --strict`` fails on a broken link or anchor, a page missing from the nav, a
missing snippet file and a docstring warning; the hooks in ``docs_hooks.py`` fail it on a
config field without a comment or a source excerpt whose name is gone.
"""

from __future__ import annotations

import importlib
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import docs_hooks

ROOT = Path(__file__).resolve().parents[1]
RECIPES = ROOT / "recipes"
# Hydra override groups: their fields override multigoal_reacher.yaml's, documented there
OVERRIDE_BASE = RECIPES / "multigoal_reacher.yaml"
PUBLIC = [
    "acsf_torchrl",
    "acsf_torchrl.checkpoint",
    "acsf_torchrl.data",
    "acsf_torchrl.envs",
    "acsf_torchrl.evaluation",
    "acsf_torchrl.keys",
    "acsf_torchrl.modules",
    "acsf_torchrl.objectives",
    "acsf_torchrl.task_inference",
    "acsf_torchrl.transfer",
]


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("site")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1", "MUJOCO_GL": "disable"}
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", "mkdocs.yml", "-d", str(out)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return out


class TestSiteBuild:
    def test_strict_build_writes_every_page(self, site: Path) -> None:
        for page in ("index", "concepts", "own_agent", "paper", "recipes/multigoal_reacher"):
            assert (site / f"{page}.html").is_file(), page
        assert (site / "results" / "learning.html").is_file()

    def test_nothing_is_fetched_from_the_network(self, site: Path) -> None:
        remote = re.compile(
            r"fonts\.googleapis|fonts\.gstatic|<script[^>]*\ssrc=\"https?://"
            r"|<link[^>]*\shref=\"https?://[^\"]*\.css"
        )
        offenders = [
            str(path.relative_to(site))
            for path in site.rglob("*.html")
            if remote.search(path.read_text(encoding="utf-8"))
        ]
        assert not offenders, f"pages that load remote fonts or scripts: {offenders}"

    def test_the_api_reference_is_generated_from_docstrings(self, site: Path) -> None:
        page = (site / "api" / "objectives.html").read_text(encoding="utf-8")
        assert 'id="acsf_torchrl.objectives.SFSACLoss"' in page
        first_line = "The ACSF loss: SAC with a twin successor-feature critic"
        assert first_line in page  # SFSACLoss's docstring, not a pasted copy

    @pytest.mark.parametrize("package", PUBLIC)
    def test_every_public_name_has_an_api_entry(self, site: Path, package: str) -> None:
        pages = "".join(p.read_text(encoding="utf-8") for p in (site / "api").glob("*.html"))
        documented = {
            i.rsplit(".", 1)[-1] for i in re.findall(r'id="(acsf_torchrl\.[\w.]+)"', pages)
        }
        missing = set(importlib.import_module(package).__all__) - documented
        assert not missing, f"{package}: no API entry for {sorted(missing)}"

    def test_sphinx_roles_become_links(self, site: Path) -> None:
        pages = [p.read_text(encoding="utf-8") for p in (site / "api").glob("*.html")]
        assert not [p for p in pages if re.search(r":(class|func|mod|meth):<code>", p)]
        objectives = (site / "api" / "objectives.html").read_text(encoding="utf-8")
        assert 'href="modules.html#acsf_torchrl.modules.FeatureNet"><code>FeatureNet</code>' in (
            objectives
        )

    def test_included_source_is_the_current_source(self, site: Path) -> None:
        page = (site / "concepts.html").read_text(encoding="utf-8")
        assert "take_along_dim" in page  # from SFSACLoss._select_twin, included by name
        assert "<!-- source:" not in page and "--8&lt;--" not in page


class TestConfigTables:
    @pytest.mark.parametrize(
        "path", sorted(RECIPES.rglob("*.yaml")), ids=lambda p: str(p.relative_to(RECIPES))
    )
    def test_every_config_field_is_documented(self, path: Path) -> None:
        base = OVERRIDE_BASE if path.parent != RECIPES else None
        fields = docs_hooks.documented_fields(path, base)
        assert fields, path
        assert not [f.name for f in fields if not f.doc]

    def test_fields_nesting_continuations_lists_and_inheritance(self, tmp_path: Path) -> None:
        (tmp_path / "base.yaml").write_text("optim:\n  lr: 0.1  # step size\n")
        (tmp_path / "child.yaml").write_text(
            "defaults:\n  - base\n  - _self_\n"
            "seed: 0  # the seed\n"
            "weights:  # tasks\n  - [1, 2]  # forwards\n  - [3, 4]\n"
            "optim:\n  lr: 0.2\n  steps: 5  # gradient steps,\n"
            "            # one per batch\n"
            "hydra:\n  run:\n    dir: out\n"
        )
        fields = docs_hooks.documented_fields(tmp_path / "child.yaml")
        got = {f.name: (f.default, f.doc) for f in fields}
        assert got == {
            "seed": ("0", "the seed"),
            "weights": ("[1, 2], [3, 4]", "tasks `[1, 2]`: forwards."),
            "optim.lr": ("0.2", "as in the file it extends: step size"),
            "optim.steps": ("5", "gradient steps, one per batch"),
        }

    def test_an_undocumented_field_fails_the_table(self, tmp_path: Path) -> None:
        (tmp_path / "x.yaml").write_text("seed: 0\n")
        with pytest.raises(ValueError, match="seed"):
            docs_hooks.config_table(str(tmp_path / "x.yaml"))

    def test_every_recipe_page_shows_its_config(self) -> None:
        for script in RECIPES.glob("*.py"):
            if script.stem == "rollout_demo":  # a 10-second env check, no config
                continue
            page = ROOT / "docs" / "recipes" / f"{script.stem}.md"
            assert f"<!-- config-table: recipes/{script.stem}.yaml" in page.read_text(), page


class TestSourceExcerpts:
    def test_a_method_is_found_by_its_dotted_name(self) -> None:
        code = docs_hooks.source_of("acsf_torchrl/objectives/sfsac.py", "SFSACLoss._psi_loss")
        assert code.startswith("def _psi_loss(\n    self, tensordict")
        assert code.rstrip().endswith("return self._reduce(loss.sum(0), tensordict), td_error")

    def test_a_function_is_found_without_its_docstring(self) -> None:
        code = docs_hooks.source_of("acsf_torchrl/objectives/functional.py", "select_twin")
        assert code.startswith("def select_twin(psi")
        assert "psi out of the" not in code  # its docstring is the API reference's
        assert code.rstrip().endswith("[0]")

    def test_a_missing_name_fails(self) -> None:
        with pytest.raises(ValueError, match=r"no 'SFSACLoss\._gone'"):
            docs_hooks.source_of("acsf_torchrl/objectives/sfsac.py", "SFSACLoss._gone")


class TestHtmlFixes:
    def test_a_role_becomes_an_optional_cross_reference(self) -> None:
        html = "see :class:<code>~acsf_torchrl.modules.FeatureNet</code> and :func:<code>f</code>"
        assert docs_hooks.cross_references(html) == (
            'see <autoref identifier="acsf_torchrl.modules.FeatureNet" optional>'
            '<code>FeatureNet</code></autoref> and <autoref identifier="f" optional>'
            "<code>f</code></autoref>"
        )

    def test_placeholders_are_escaped_outside_code_only(self) -> None:
        markdown = "| <tmp>/x is damaged | `<tmp>` |\n```\n<tmp>\n```\n<br>"
        assert docs_hooks.escape_placeholders(markdown) == (
            "| &lt;tmp&gt;/x is damaged | `<tmp>` |\n```\n<tmp>\n```\n<br>"
        )
