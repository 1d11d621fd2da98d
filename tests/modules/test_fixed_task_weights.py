"""Tests for acsf_torchrl.modules.FixedTaskWeights: w given as numbers."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from acsf_torchrl import keys
from acsf_torchrl.modules import FixedTaskWeights


class TestFixedTaskWeights:
    def test_config_list_broadcast_over_any_batch(self) -> None:
        w = FixedTaskWeights([1.0, -1.0, 0.5])
        assert w.in_keys == [keys.OBSERVATION] and w.feature_dim == 3
        out = w(TensorDict(observation=torch.zeros(2, 4, 17), batch_size=[2, 4]))
        want = torch.tensor([1.0, -1.0, 0.5]).expand(2, 4, 3)
        assert out[keys.TASK_WEIGHTS].dtype == torch.float32
        torch.testing.assert_close(out[keys.TASK_WEIGHTS], want)

    def test_still_importable_from_transfer(self) -> None:
        from acsf_torchrl.transfer import FixedTaskWeights as FromTransfer

        assert FromTransfer is FixedTaskWeights

    @pytest.mark.parametrize(
        ("weights", "match"),
        [([], "non-empty"), ([[1.0, 2.0]], r"shape \(1, 2\)"), ([1.0, float("nan")], "finite")],
    )
    def test_bad_weights(self, weights: list, match: str) -> None:
        with pytest.raises(ValueError, match=match):
            FixedTaskWeights(weights)
