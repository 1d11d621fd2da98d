"""training/run_state.py: a run's checkpoint round-trips, falls back, and rebuilds its agent."""

from __future__ import annotations

import torch
from tensordict import TensorDict

from acsf_torchrl.checkpoint import save_checkpoint
from acsf_torchrl.envs import REACHER_TRAIN_GOALS, make_multigoal_reacher
from acsf_torchrl.training.agent import make_agent_and_loss, make_replay_buffer
from acsf_torchrl.training.run_state import (
    checkpoint_sizes,
    find_checkpoint,
    load_agent,
    load_run,
    save_run,
)


class TestReplayBufferCheckpoint:
    def test_round_trip_after_wrap_around(self, tmp_path):
        rb = make_replay_buffer(50, 8, torch.device("cpu"))
        data = TensorDict(
            {"x": torch.arange(70.0).unsqueeze(-1), "next": {"y": torch.randn(70, 2)}},
            batch_size=[70],
        )
        rb.extend(data)
        save_run(tmp_path / "ckpt", state={"frames": 70}, replay_buffer=rb)
        restored = make_replay_buffer(50, 8, torch.device("cpu"))
        state = load_run(tmp_path / "ckpt", restored)
        assert state["frames"] == 70 and len(restored) == len(rb) == 50
        torch.manual_seed(3)
        a = rb.sample()
        torch.manual_seed(3)
        b = restored.sample()
        assert (a == b).all()
        # the next write lands where the original's would
        more = TensorDict(
            {"x": torch.full((1, 1), -1.0), "next": {"y": torch.zeros(1, 2)}}, batch_size=[1]
        )
        rb.extend(more)
        restored.extend(more.clone())
        assert torch.equal(rb.storage[:50]["x"], restored.storage[:50]["x"])

    def test_interrupted_write_keeps_the_previous_checkpoint(self, tmp_path):
        rb = make_replay_buffer(10, 2, torch.device("cpu"))
        rb.extend(TensorDict({"x": torch.ones(4, 1)}, batch_size=[4]))
        save_run(tmp_path / "ckpt", state={"frames": 4}, replay_buffer=rb)
        # a crash after the old checkpoint was moved aside, before the new one was in place
        (tmp_path / "ckpt").rename(tmp_path / "ckpt.old")
        found = find_checkpoint(tmp_path / "ckpt")
        assert found == tmp_path / "ckpt.old"
        assert load_run(found, make_replay_buffer(10, 2, torch.device("cpu")))["frames"] == 4

    def test_load_agent_reads_a_checkpoint_from_before_manifests(self, tmp_path, agent_sizes):
        # state.pt alone loads weights-only; such runs stay usable for transfer and reports
        spec = make_multigoal_reacher(goals=REACHER_TRAIN_GOALS).action_spec
        # sizes as such runs saved them: no psi_loss, layer_norm, entropy_loss or activations
        _, loss = make_agent_and_loss(
            "acsf", action_spec=spec, psi_loss="per_feature", layer_norm=False, **agent_sizes
        )
        sizes = {**agent_sizes, "agent": "acsf", "features": "handcrafted"}
        save_checkpoint({"sizes": sizes, "loss": loss.state_dict()}, tmp_path / "c" / "state.pt")
        _, restored, _ = load_agent(tmp_path / "c", action_spec=spec, task_weights=None)
        for name, value in loss.state_dict().items():
            assert torch.equal(restored.state_dict()[name], value), name

    def test_load_agent_restores_the_input_statistics_into_the_actor(self, tmp_path, agent_sizes):
        env = make_multigoal_reacher(goals=REACHER_TRAIN_GOALS, seed=0)
        options = {"standardize_inputs": True, "goal_offset": [6, 8], "layer_norm": True}
        actor, loss = make_agent_and_loss(
            "sac",
            action_spec=env.action_spec,
            input_batch=env.rollout(20),
            **options,
            **agent_sizes,
        )
        sizes = {**agent_sizes, **options, "agent": "sac", "features": "handcrafted"}
        save_checkpoint({"sizes": sizes, "loss": loss.state_dict()}, tmp_path / "c" / "state.pt")
        restored, _, _ = load_agent(tmp_path / "c", action_spec=env.action_spec, task_weights=None)
        td = env.rollout(5)
        original = actor.module[0](td.clone())["loc"]
        torch.testing.assert_close(restored.module[0](td.clone())["loc"], original)
        assert not bool((restored.module[0].module.mlp.input_scale == 1).all())


class TestCheckpointSizes:
    def test_old_checkpoints_rebuild_with_their_activations(self):
        old = {"agent": "sac", "features": "handcrafted", "num_cells": [16, 16]}
        assert checkpoint_sizes({"sizes": old})["critic_activation"] == "tanh"
        assert checkpoint_sizes({"sizes": {**old, "agent": "acsf"}})["critic_activation"] == "relu"
        # before the psi-loss option, layer norm and feature scaling: the paper's critic
        filled = checkpoint_sizes({"sizes": {**old, "agent": "acsf"}})
        assert (
            filled["psi_loss"],
            filled["layer_norm"],
            filled["feature_scaling"],
            filled["relabel_goals"],
            filled["entropy_loss"],
            filled["goal_offset"],
            filled["standardize_inputs"],
            filled["psi_baseline"],
            filled["psi_head"],
        ) == ("per_feature", False, "none", 0.0, "in_q", None, False, "none", "plain")
        # psi_baseline was a bool for one day: true was the state's baseline
        assert checkpoint_sizes({"sizes": {**old, "psi_baseline": True}})["psi_baseline"] == "state"
        new = {
            **old,
            "activation": "relu",
            "critic_activation": "relu",
            "psi_loss": "task_metric",
            "layer_norm": True,
            "feature_scaling": "standardize",
            "relabel_goals": 0.5,
            "entropy_loss": "own",
            "goal_offset": [6, 8],
            "standardize_inputs": True,
            "psi_baseline": "goal",
            "psi_head": "q_aligned",
        }
        assert checkpoint_sizes({"sizes": new}) == new
