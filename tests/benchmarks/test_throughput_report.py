"""The loop section's issue-17 verdict: judged on the recipe's default row, not its best row."""

from __future__ import annotations

import dataclasses

import throughput_report

from acsf_torchrl.training.loop_times import PHASES, LoopTimes


def _times(seconds_per_frame: float) -> dict:
    learning = dict.fromkeys(PHASES, 0.0)
    learning["update"] = 100 * seconds_per_frame
    random = dict.fromkeys(PHASES, 0.0)
    random["collect"] = 0.1
    times = LoopTimes(random=random, learning=learning, random_frames=100, learning_frames=100)
    return dataclasses.asdict(times)


def _verdicts(recipe: dict[str, float]) -> list[str]:
    runs = {throughput_report.PLAIN: [_times(0.010)]}
    runs |= {name: [_times(s)] for name, s in recipe.items()}
    loop = {"runs": runs, "frames": 100, "random_frames": 100}
    lines = throughput_report.loop_lines(loop)
    return [line for line in lines if line.startswith(("- SAC: one env", "- ACSF: one env"))]


def test_an_override_faster_than_the_plain_loop_does_not_meet_the_target_for_the_default():
    slow, fast = 0.011, 0.009  # the default below the plain loop, an override above it
    sac, acsf = _verdicts(
        {
            "recipe SAC": slow,
            "recipe SAC, optim.fused=false": fast,
            "recipe ACSF": fast,
            "recipe ACSF, optim.fused=false": slow,
        }
    )
    assert "the default 0.91x" in sac and "(not met by the default: >= 1.0x)" in sac
    assert "the default 1.11x" in acsf and "(met by the default: >= 1.0x)" in acsf
