"""docs/sacloss_migration.md maps every SACLoss argument and output, and says what is true."""

from __future__ import annotations

import inspect
import re
from pathlib import Path

import pytest
from tensordict.nn import TensorDictModule
from torchrl.objectives import SACLoss

from acsf_torchrl.modules import SuccessorFeatureNet, make_actor
from acsf_torchrl.objectives import SFSACLoss

PAGE = Path(__file__).resolve().parents[2] / "docs" / "sacloss_migration.md"


def table_rows(section: str) -> dict[str, str]:
    """``{first cell: second cell}`` of the table under ``## section``."""
    text = PAGE.read_text().split(f"## {section}\n", 1)[1].split("\n## ", 1)[0]
    rows = re.findall(r"^\| `([a-z_]+)` \| (.+) \|$", text, flags=re.MULTILINE)
    return dict(rows)


def sac_arguments() -> list[str]:
    params = inspect.signature(SACLoss.__init__).parameters
    return [name for name in params if name != "self"]


class TestSACLossMigrationPage:
    def test_every_sacloss_argument_has_a_row(self) -> None:
        rows = table_rows("Constructor arguments")
        assert set(sac_arguments()) == set(rows)

    def test_every_sacloss_argument_is_a_sfsacloss_argument(self) -> None:
        # accepted or refused by name: none falls through as an unexpected keyword
        assert set(sac_arguments()) <= set(inspect.signature(SFSACLoss.__init__).parameters)

    @pytest.mark.parametrize(
        ("name", "value", "row"),
        [
            ("value_network", object(), "refused"),
            ("delay_actor", True, "only `False`"),
            ("gamma", 0.9, "refused"),
            ("priority_key", "p", "refused"),
        ],
    )
    def test_refused_rows_are_refused(self, name: str, value: object, row: str) -> None:
        assert row in table_rows("Constructor arguments")[name]
        actor = make_actor(3, 0, action_dim=2, num_cells=(8,))
        with pytest.raises((ValueError, TypeError, RuntimeError), match=name.split("_")[0]):
            SFSACLoss(actor, SuccessorFeatureNet(3, 2, 0, 2, num_cells=(8,)), **{name: value})

    def test_every_sacloss_output_has_a_row(self) -> None:
        actor = make_actor(3, 0, action_dim=2, num_cells=(8,))
        q = TensorDictModule(
            SuccessorFeatureNet(3, 2, 0, 1, num_cells=(8,)).module,
            in_keys=["observation", "action"],
            out_keys=["state_action_value"],
        )
        outputs = set(SACLoss(actor, q).out_keys) | {"loss_value"}
        assert outputs == set(table_rows("Outputs"))
