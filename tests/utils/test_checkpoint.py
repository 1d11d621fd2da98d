from __future__ import annotations

import random

import numpy as np
import pytest
import torch

from acsf_torchrl.utils import (
    check_feature_dim,
    get_rng_state,
    load_checkpoint,
    save_checkpoint,
    set_rng_state,
)


class TestCheckpointIO:
    def test_round_trip(self, tmp_path):
        net = torch.nn.Linear(3, 2)
        path = save_checkpoint({"net": net.state_dict(), "frames": 7}, tmp_path / "a" / "c.pt")
        out = load_checkpoint(path)
        assert out["frames"] == 7
        torch.testing.assert_close(out["net"]["weight"], net.weight.detach())

    def test_failed_write_keeps_previous(self, tmp_path):
        path = save_checkpoint({"frames": 1}, tmp_path / "c.pt")

        class Unpicklable:
            def __reduce__(self):
                raise RuntimeError("boom")

        with pytest.raises(RuntimeError, match="boom"):
            save_checkpoint({"frames": 2, "bad": Unpicklable()}, path)
        assert load_checkpoint(path)["frames"] == 1
        assert [p.name for p in tmp_path.iterdir()] == ["c.pt"]

    def test_refuses_arbitrary_pickle(self, tmp_path):
        path = tmp_path / "evil.pt"
        torch.save({"obj": object()}, path)
        with pytest.raises(Exception, match="weights_only"):
            load_checkpoint(path)

    def test_feature_dim_mismatch(self):
        with pytest.raises(ValueError, match="feature_dim=4 but the config expects feature_dim=6"):
            check_feature_dim({"feature_dim": 4}, 6)
        with pytest.raises(ValueError, match="no 'feature_dim'"):
            check_feature_dim({}, 6)


class TestRngState:
    def test_restores_all_generators_through_a_checkpoint(self, tmp_path):
        state = get_rng_state()
        expected = (random.random(), np.random.rand(), torch.rand(1))
        save_checkpoint({"rng": state}, tmp_path / "rng.pt")
        set_rng_state(load_checkpoint(tmp_path / "rng.pt")["rng"])
        assert (random.random(), np.random.rand()) == expected[:2]
        assert torch.equal(torch.rand(1), expected[2])
