"""What importing the package pulls in, and that every public name stays importable."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import acsf_torchrl
import acsf_torchrl.envs

ROOT = Path(__file__).resolve().parents[1]
SIMULATORS = ("metaworld", "dm_control")


def _loaded_after(*statements: str) -> list[dict[str, bool]]:
    """In one fresh interpreter: which simulators are in ``sys.modules`` after each statement."""
    report = f"print(json.dumps({{m: m in sys.modules for m in {SIMULATORS!r}}}))"
    code = "\n".join(["import json, sys", *(f"{s}\n{report}" for s in statements)])
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "disable"}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT, check=True
    )
    return [json.loads(line) for line in out.stdout.strip().splitlines()[-len(statements) :]]


class TestLazySimulators:
    def test_no_simulator_is_imported(self):
        # one interpreter for all: sys.modules only grows, so each line is checked on its own
        statements = [
            "import acsf_torchrl",
            "from acsf_torchrl.objectives import SFSACLoss",
            "import acsf_torchrl.envs, acsf_torchrl.modules, acsf_torchrl.transfer, acsf_torchrl.data",
            "from acsf_torchrl.envs import FeatureTransform, GoalTransform, TaskWeightsTransform",
        ]
        loaded = _loaded_after(*statements)
        assert dict(zip(statements, loaded, strict=True)) == dict.fromkeys(
            statements, dict.fromkeys(SIMULATORS, False)
        )

    @pytest.mark.parametrize(
        ("statement", "simulator"),
        [
            ("from acsf_torchrl import make_multigoal_reacher", "dm_control"),
            ("from acsf_torchrl.envs import MetaWorldExpert", "metaworld"),
        ],
    )
    def test_a_simulator_name_imports_its_simulator(self, statement, simulator):
        before, after = _loaded_after("import acsf_torchrl", statement)
        assert not before[simulator] and after[simulator]


class TestPublicNames:
    @pytest.mark.parametrize("module", [acsf_torchrl, acsf_torchrl.envs])
    def test_every_name_in_all_resolves_and_is_listed_by_dir(self, module):
        for name in module.__all__:
            assert getattr(module, name) is not None, name
        assert set(module.__all__) <= set(dir(module))

    def test_lazy_names_are_the_defining_modules_objects(self):
        from acsf_torchrl.envs.metaworld_experts import MetaWorldExpert
        from acsf_torchrl.envs.reacher import REACHER_TRAIN_GOALS, make_multigoal_reacher

        assert acsf_torchrl.make_multigoal_reacher is make_multigoal_reacher
        assert acsf_torchrl.envs.REACHER_TRAIN_GOALS is REACHER_TRAIN_GOALS
        assert acsf_torchrl.MetaWorldExpert is MetaWorldExpert

    @pytest.mark.parametrize("module", [acsf_torchrl, acsf_torchrl.envs])
    def test_an_unknown_name_raises_attribute_error(self, module):
        with pytest.raises(AttributeError, match="no attribute 'NoSuchEnv'"):
            module.NoSuchEnv  # noqa: B018
