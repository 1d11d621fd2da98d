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


def _loaded_after(statement: str) -> dict[str, bool]:
    """In a fresh interpreter: which simulator packages are in ``sys.modules`` after ``statement``."""
    code = f"import json, sys\n{statement}\nprint(json.dumps({{m: m in sys.modules for m in {SIMULATORS!r}}}))"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "disable"}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


class TestLazySimulators:
    @pytest.mark.parametrize(
        "statement",
        [
            "import acsf_torchrl",
            "from acsf_torchrl.objectives import SFSACLoss",
            "import acsf_torchrl.envs, acsf_torchrl.modules, acsf_torchrl.transfer, acsf_torchrl.data",
            "from acsf_torchrl.envs import FeatureTransform, GoalTransform, TaskWeightsTransform",
        ],
    )
    def test_no_simulator_is_imported(self, statement):
        assert _loaded_after(statement) == dict.fromkeys(SIMULATORS, False)

    @pytest.mark.parametrize(
        ("statement", "expected"),
        [
            ("from acsf_torchrl import make_multigoal_reacher", {"dm_control": True}),
            ("from acsf_torchrl.envs import MetaWorldExpert", {"metaworld": True}),
        ],
    )
    def test_a_simulator_name_imports_its_simulator(self, statement, expected):
        loaded = _loaded_after(statement)
        assert {k: loaded[k] for k in expected} == expected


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
