"""The training loop's parts that run without an env: LoopTimes, its wall time per phase."""

from __future__ import annotations

import math

import pytest

from acsf_torchrl.training import loop
from acsf_torchrl.training.loop_times import PHASES, LoopTimes


class FakeClock:
    """``time.perf_counter`` that advances by ``step`` seconds per call."""

    def __init__(self, step: float) -> None:
        self.now, self.step = 0.0, step

    def __call__(self) -> float:
        self.now += self.step
        return self.now


class TestLoopTimes:
    def test_phase_adds_its_wall_time_to_its_stage(self, monkeypatch):
        monkeypatch.setattr(loop.time, "perf_counter", FakeClock(0.5))
        times = LoopTimes()
        with times.phase("update", learning=True):
            pass
        with times.phase("update", learning=True):
            pass
        with times.phase("collect", learning=False):
            pass
        assert times.learning["update"] == pytest.approx(1.0)  # two blocks of 0.5 s
        assert times.random["collect"] == pytest.approx(0.5)
        assert times.learning["collect"] == 0.0 and times.random["update"] == 0.0

    def test_frames_per_s_leaves_out_evaluation_checkpoints_and_what_it_is_told(self):
        times = LoopTimes(learning_frames=100)
        times.learning.update(collect=1.0, sample=0.5, update=2.5, evaluate=10.0, checkpoint=3.0)
        assert times.frames_per_s(learning=True) == pytest.approx(100 / 4.0)
        assert times.frames_per_s(learning=True, without=("sample", "update")) == 100.0
        assert sorted(times.learning) == sorted(PHASES)

    def test_a_stage_without_time_has_no_rate(self):
        assert math.isnan(LoopTimes().frames_per_s(learning=False))

    def test_an_exception_in_the_block_is_not_swallowed(self):
        times = LoopTimes()
        with pytest.raises(KeyError), times.phase("log", learning=True):
            raise KeyError("x")
