"""benchmarks/per_goal.py: its evaluation of a checkpoint per goal, and its summary over seeds."""

from __future__ import annotations

import learning_plan as lp
import per_goal as pg
import pytest
import torch
from tensordict import TensorDict

from acsf_torchrl.checkpoint import save_run_checkpoint
from acsf_torchrl.checkpoint.features import save_decomposition
from acsf_torchrl.envs import REACHER_TEST_GOALS, REACHER_TRAIN_GOALS, make_multigoal_reacher
from acsf_torchrl.modules import FeatureNet, ReacherL2TaskWeights, TaskWeightNet
from acsf_torchrl.training.agent import make_agent_and_loss


def tiny_run(root, name: str, agent: str, *, features: str = "handcrafted", **extra):
    spec = make_multigoal_reacher().action_spec
    sizes = dict(observation_dim=8, goal_dim=2, feature_dim=4 if agent == "acsf" else 1)
    sizes.update(num_cells=[8], psi_loss="task_metric", layer_norm=True, gamma=0.99)
    _, loss = make_agent_and_loss(agent, action_spec=spec, **sizes, **extra)
    state = {
        "sizes": {**sizes, "agent": agent, "features": features},
        "loss": loss.state_dict(),
        "settings": {"env.max_episode_steps": 4, "env.frame_skip": 2},
        "frames": 7,
    }
    if features == "learned":
        state["features_checkpoint"] = "/elsewhere/runs/features/tiny_joint_s0.pt"
    save_run_checkpoint(root / name / agent / "checkpoint", state)
    return root / name


@pytest.mark.parametrize("agent", ["acsf", "sac"])
def test_measure_evaluates_every_goal_from_the_same_poses(tmp_path, agent):
    run = tiny_run(tmp_path, f"{agent}_tiny_s0", agent)
    first = pg.measure(run, poses=2)
    assert first["frames"] == 7 and first["poses"] == 2
    assert [len(first["splits"][s]) for s in ("train", "held-out")] == [
        len(REACHER_TRAIN_GOALS),
        len(REACHER_TEST_GOALS),
    ]
    row = first["splits"]["held-out"][0]
    assert row["goal"] == pytest.approx(REACHER_TEST_GOALS[0].tolist())
    assert 0.0 <= row["success"] <= 1.0 and row["final_distance"] > 0
    assert row["q_gap"] >= 0.0  # the grid's best action against the policy's, at one state
    assert 0.0 <= row["greedy_success"] <= 1.0
    assert pg.measure(run, poses=2) == first  # seeded poses, deterministic policy


def test_measure_rebuilds_a_learned_feature_run_with_its_frozen_w(tmp_path, monkeypatch):
    monkeypatch.setattr(lp, "RUNS", tmp_path)  # the run's phi / w file is looked up by name here
    torch.manual_seed(0)
    phi, w = FeatureNet(8, 2, 4, num_cells=(8,)), TaskWeightNet(2, 4, num_cells=(8,))
    specs = {
        "phi_spec": {"class": "FeatureNet", "args": [8, 2, 4], "kwargs": {"num_cells": (8,)}},
        "task_weights_spec": {
            "class": "TaskWeightNet",
            "args": [2, 4],
            "kwargs": {"num_cells": (8,)},
        },
    }
    path = tmp_path / "features" / "tiny_joint_s0.pt"
    path.parent.mkdir()
    save_decomposition(path, method="joint", phi=phi, task_weights=w, **specs)
    run = tiny_run(tmp_path, "acsf_learned_tiny_s0", "acsf", features="learned", task_weights=w)
    out = pg.measure(run, poses=2)
    assert [len(out["splits"][s]) for s in ("train", "held-out")] == [8, 12]
    assert all(row["q_gap"] >= 0.0 for row in out["splits"]["held-out"])


def test_measure_refuses_what_it_cannot_rebuild(tmp_path):
    with pytest.raises(ValueError, match=r"'not-a-run'.*<method>_s<seed>"):
        pg.measure(tmp_path / "not-a-run")
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        pg.measure(tmp_path / "acsf_x_s0")
    run = tiny_run(tmp_path, "acsf_regressed_s0", "acsf", features="phi_fixed_w_regressed")
    with pytest.raises(ValueError, match=r"acsf_regressed_s0: features='phi_fixed_w_regressed'"):
        pg.measure(run)


def result(success: list[float], *, frames: int = 100_000) -> dict:
    # one train goal on ring 0.1, two held-out goals on rings 0.06 and 0.21
    goals = {"train": [[0.1, 0.0]], "held-out": [[0.06, 0.0], [0.0, 0.21]]}
    rates = {"train": success[:1], "held-out": success[1:]}
    splits = {
        split: [
            {"goal": g, "success": s, "final_distance": 0.02, "q_gap": 0.5, "greedy_success": s}
            for g, s in zip(goals[split], rates[split], strict=True)
        ]
        for split in goals
    }
    return {"frames": frames, "poses": 10, "seed": 2000, "splits": splits}


def test_summary_pools_poses_and_takes_the_error_over_seeds():
    table = pg.summarise({"m_s0": result([1.0, 0.5, 0.0]), "m_s1": result([1.0, 1.0, 0.5])})
    cells = table["m"]["cells"]
    assert table["m"]["seeds"] == 2
    assert cells[("held-out", "all")]["success"] == pytest.approx(0.5)
    assert cells[("held-out", 0.21)]["success"] == pytest.approx(0.25)
    # the seeds' held-out means are 0.25 and 0.75: stdev 0.354, over sqrt(2)
    assert cells[("held-out", "all")]["stderr"] == pytest.approx(0.25)
    assert cells[("train", "all")]["stderr"] == 0.0
    assert (
        pg.summarise({"m_s0": result([1.0, 0.5, 0.0])})["m"]["cells"][("train", 0.1)]["stderr"]
        is None
    )


def test_summary_refuses_seeds_measured_differently():
    with pytest.raises(ValueError, match=r"method 'm'.*different frames"):
        pg.summarise({"m_s0": result([1, 1, 1]), "m_s1": result([1, 1, 1], frames=50_000)})


def test_page_has_a_cell_per_ring_and_method(tmp_path):
    runs = {"a_s0": result([1.0, 0.5, 0.0]), "b_s0": result([0.0, 1.0, 1.0])}
    page = tmp_path / "per_goal.md"
    pg.write_page(runs, page)
    text = page.read_text()
    cells = "0.00, d 0.020, gap 0.500, greedy 0.00 | 1.00, d 0.020, gap 0.500, greedy 1.00"
    assert f"| held-out | 0.21 | {cells} |" in text
    assert "| b_s0 | held-out | (0.000, 0.210) | 1.00 | 0.020 | 0.500 | 1.00 |" in text


def test_critic_greedy_takes_the_highest_q_of_the_policy_and_grid_actions():
    spec = make_multigoal_reacher().action_spec
    actor, loss = make_agent_and_loss(
        "acsf", action_spec=spec, observation_dim=8, goal_dim=2, feature_dim=4, num_cells=[8]
    )
    greedy = pg.CriticGreedy(actor, loss, ReacherL2TaskWeights(), None, 0.99)
    td = TensorDict({"observation": torch.randn(8), "goal": torch.tensor([0.1, 0.0])})
    actions, q = greedy.candidates(td)
    assert actions.shape == (1 + len(pg.ACTION_GRID), 2)
    chosen = greedy(td.clone())["action"]
    assert torch.equal(chosen, actions[q.argmax()]) and q.max() >= q[0]
