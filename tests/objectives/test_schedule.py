"""Tests for acsf_torchrl.objectives.schedule.UpdateSchedule."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from acsf_torchrl.objectives import UpdateSchedule


def _losses() -> TensorDict:
    values = {"loss_psi": 1.0, "loss_actor": 2.0, "loss_alpha": 4.0, "loss_task_weights": 16.0}
    return TensorDict({**values, "alpha": 8.0})


class TestUpdateSchedule:
    def test_table_1_defaults(self) -> None:
        schedule = UpdateSchedule()
        assert (schedule.actor_every, schedule.target_every) == (1, 4)
        assert all(schedule.update_actor(i) for i in range(5))
        assert [i for i in range(10) if schedule.update_target(i)] == [0, 4, 8]

    def test_actor_every_k(self) -> None:
        schedule = UpdateSchedule(actor_every=3)
        due = [schedule.losses(i) for i in range(4)]
        assert due[0] == due[3] == ("loss_psi", "loss_actor", "loss_alpha")
        assert due[1] == due[2] == ("loss_psi",)

    def test_objective_sums_only_due_losses(self) -> None:
        schedule = UpdateSchedule(actor_every=2)
        # psi 1 + actor 2 + alpha 4 + task weights 16; the diagnostic alpha=8 never counts
        assert schedule.objective(_losses(), 0).item() == 1 + 2 + 4 + 16
        assert schedule.objective(_losses(), 1).item() == 1 + 16

    def test_skipped_actor_gets_no_gradient(self) -> None:
        actor_param, psi_param = (
            torch.ones((), requires_grad=True),
            torch.ones((), requires_grad=True),
        )
        out = TensorDict({"loss_psi": 2 * psi_param, "loss_actor": 3 * actor_param})
        UpdateSchedule(actor_every=2).objective(out, 1).backward()
        assert actor_param.grad is None and psi_param.grad == 2.0

    @pytest.mark.parametrize("field", ["actor_every", "target_every"])
    def test_rejects_non_positive_periods(self, field: str) -> None:
        with pytest.raises(ValueError, match=field):
            UpdateSchedule(**{field: 0})
