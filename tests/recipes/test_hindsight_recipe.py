"""recipes/multigoal_reacher.py relabelling with reached goals (HER): both agents, resumed exactly."""

from __future__ import annotations

import torch
from recipe_runner import TINY, read_rows, run_recipe

from acsf_torchrl.checkpoint import load_checkpoint, load_replay

HER = ("replay_buffer.relabel_goals=0.5", "replay_buffer.relabel_from=future")


def test_both_agents_relabel_and_a_resumed_run_is_the_run_it_continues(tmp_path):
    whole, resumed = tmp_path / "whole", tmp_path / "resumed"
    run_recipe(whole, "agent=both", *TINY, *HER)
    # interrupted after 300 frames: the checkpoint at 200 frames is resumed
    run_recipe(resumed, "agent=both", *TINY, *HER, "stop_after_frames=300")
    run_recipe(resumed, "agent=both", *TINY, *HER, "resume=true")
    for agent in ("acsf", "sac"):
        a, b = (
            load_checkpoint(run / agent / "checkpoint" / "state.pt") for run in (whole, resumed)
        )
        assert a["sizes"]["relabel_goals"] == 0.5  # SAC too: its reward is recomputed
        assert a["settings"]["replay_buffer.relabel_from"] == "future"
        assert (a["frames"], a["updates"]) == (b["frames"], b["updates"]) == (600, 250)
        for name, value in a["loss"].items():  # the same relabelled batches, the same updates
            assert torch.equal(b["loss"][name], value), (agent, name)
        replay = load_replay(whole / agent / "checkpoint")
        assert torch.equal(replay["achieved_goal"], replay["observation"][:, -2:])
        rows = read_rows(whole / agent / "eval.csv")
        assert rows == read_rows(resumed / agent / "eval.csv")
    # relabelling is part of the run: a resume without it is refused by name
    off = ("replay_buffer.relabel_goals=0", "replay_buffer.relabel_from=train_goals")
    bad = run_recipe(whole, *TINY, *off, "resume=true", fails=True)
    assert "replay_buffer.relabel_from='future'" in bad.stderr


def test_without_relabelling_sac_learns_what_it_learned_before(tmp_path):
    # a hindsight source at fraction 0 builds the plain buffer: the same run as no source
    plain, zero = tmp_path / "plain", tmp_path / "zero"
    off, stop = "replay_buffer.relabel_goals=0", "stop_after_frames=400"
    run_recipe(plain, "agent=sac", *TINY, off, "replay_buffer.relabel_from=train_goals", stop)
    run_recipe(zero, "agent=sac", *TINY, off, "replay_buffer.relabel_from=future", stop)
    a, b = (load_checkpoint(run / "sac" / "checkpoint" / "state.pt") for run in (plain, zero))
    assert a["updates"] == b["updates"] > 0
    for name, value in a["loss"].items():
        assert torch.equal(b["loss"][name], value), name
