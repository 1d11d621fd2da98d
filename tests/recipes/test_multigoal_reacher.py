"""End-to-end runs of recipes/multigoal_reacher.py on tiny budgets (subprocesses, seconds each)."""

from __future__ import annotations

import csv
import dataclasses
import re
import shutil
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from recipe_runner import TINY, TINY_PRETRAIN, read_rows, run_recipe
from tensordict import TensorDict
from torchrl.envs import TransformedEnv

from acsf_torchrl.checkpoint import load_checkpoint, load_replay, load_run_checkpoint
from acsf_torchrl.envs import REACHER_TRAIN_GOALS, make_multigoal_reacher
from acsf_torchrl.modules import FeatureStandardizer, ReacherL2TaskWeights, ResidualTaskWeights
from acsf_torchrl.training.agent import make_replay_buffer
from acsf_torchrl.training.features import AUTO_WEIGHT_L1, load_features
from acsf_torchrl.training.guards import (
    NonFiniteError,
    check_finite,
    check_transitions,
    check_update,
)
from benchmarks.robustness_nan_env import NaNRewardAfter  # the robustness case's broken env

ROOT = Path(__file__).resolve().parents[2]
WL1 = "feature_scaling.weight_l1"


class TestMultiGoalReacherRecipe:
    def test_acsf_and_sac_end_to_end(self, tmp_path):
        run_dir = tmp_path / "run"
        run_recipe(run_dir, "agent=both", *TINY, in_process=False)  # as a user runs it
        assert (run_dir / "learning_curves.png").stat().st_size > 0
        for agent in ("acsf", "sac"):
            rows = read_rows(run_dir / agent / "eval.csv")
            assert [(r["frames"], r["split"]) for r in rows] == [
                (f, s) for f in ("0", "300", "600") for s in ("train", "test")
            ]
            assert all(0.0 <= float(r["success"]) <= 1.0 for r in rows)
            state = load_checkpoint(run_dir / agent / "checkpoint" / "state.pt")
            assert state["frames"] == 600 and state["replay"]["size"] == 600
            assert state["sizes"]["agent"] == agent
        logs = run_dir / "acsf" / "logs" / "multigoal_reacher_acsf" / "scalars"
        assert (logs / "train" / "loss_psi.csv").is_file()
        assert (logs / "eval" / "test" / "success.csv").is_file()

    def test_gradient_norm_clipping(self, tmp_path):
        short = (*TINY, "collector.total_frames=300", "eval.every_frames=300")
        logs = Path("acsf") / "logs" / "multigoal_reacher_acsf" / "scalars" / "train"
        losses = {}
        runs = {
            "none": (),
            "loose": ("optim.max_grad_norm=1e9",),
            "tight": ("optim.max_grad_norm=1e-6",),
        }
        for name, extra in runs.items():
            run_recipe(tmp_path / name, *short, *extra)
            with (tmp_path / name / logs / "loss_actor.csv").open() as f:
                losses[name] = [row for row in csv.reader(f) if row]
        assert len(losses["none"]) >= 2
        assert losses["loose"] == losses["none"]  # a norm never reached changes nothing
        assert losses["tight"] != losses["none"]  # a tiny one changes every step

    def test_batched_train_env(self, tmp_path):
        # 4 envs per step: the collector's batch of 100 frames is [4, 25], counted as 100
        run_dir = tmp_path / "run"
        run_recipe(run_dir, *TINY, "env.num_envs=4", "collector.total_frames=400")
        rows = read_rows(run_dir / "acsf" / "eval.csv")
        assert [r["frames"] for r in rows][-2:] == ["400", "400"]
        state = load_checkpoint(run_dir / "acsf" / "checkpoint" / "state.pt")
        assert state["frames"] == 400 and state["replay"]["size"] == 400

    def test_refuses_to_overwrite_and_resume_needs_a_checkpoint(self, tmp_path):
        run_dir = tmp_path / "run"
        run_recipe(run_dir, *TINY, "collector.total_frames=200", "collector.init_random_frames=100")
        before = (run_dir / "acsf" / "eval.csv").read_text()
        again = run_recipe(run_dir, *TINY, fails=True)
        assert "pass resume=true" in again.stderr
        assert (run_dir / "acsf" / "eval.csv").read_text() == before  # nothing lost
        fresh = run_recipe(tmp_path / "new", "resume=true", *TINY, fails=True)
        assert "holds no checkpoint" in fresh.stderr

    def test_resume_reaches_the_same_frame_count(self, tmp_path):
        whole, cut = tmp_path / "whole", tmp_path / "cut"
        run_recipe(whole, *TINY)
        # interrupted after 300 frames: the last checkpoint is the one at 200
        run_recipe(cut, *TINY, "stop_after_frames=300")
        assert load_checkpoint(cut / "acsf" / "checkpoint" / "state.pt")["frames"] == 200
        run_recipe(cut, *TINY, "resume=true")
        a = load_checkpoint(whole / "acsf" / "checkpoint" / "state.pt")
        b = load_checkpoint(cut / "acsf" / "checkpoint" / "state.pt")
        assert a["frames"] == b["frames"] == 600
        assert a["replay"]["size"] == b["replay"]["size"] == 600
        assert b["updates"] == a["updates"]
        assert read_rows(cut / "acsf" / "eval.csv")[-1]["frames"] == "600"

    def test_the_default_rescales_the_raw_features_and_a_resume_keeps_it(self, tmp_path):
        run_dir = tmp_path / "run"
        run_recipe(run_dir, *TINY, "stop_after_frames=300")  # feature_scaling.weight_l1=auto
        state = load_checkpoint(run_dir / "acsf" / "checkpoint" / "state.pt")
        assert state["settings"][WL1] == AUTO_WEIGHT_L1  # what auto gave
        scaler = FeatureStandardizer.from_state_dict(state["feature_scaler"])
        assert scaler.kept.all() and state["sizes"]["feature_dim"] == 4  # method=none: all kept
        goals = TensorDict({"goal": REACHER_TRAIN_GOALS}, [len(REACHER_TRAIN_GOALS)])
        w = ReacherL2TaskWeights()(goals)["task_weights"]
        l1 = scaler.standardize_weights(w).abs().sum(-1).mean().item()
        assert l1 == pytest.approx(AUTO_WEIGHT_L1)
        bad = run_recipe(run_dir, *TINY, "resume=true", f"{WL1}=null", fails=True)
        assert f"{WL1}=0.2" in bad.stderr
        run_recipe(run_dir, *TINY, "resume=true")  # auto resumes what it gave
        assert load_checkpoint(run_dir / "acsf" / "checkpoint" / "state.pt")["frames"] == 600
        # a run without rescaling (written before auto, or with null) resumes as it ran
        raw = tmp_path / "raw"
        run_recipe(raw, *TINY, f"{WL1}=null", "stop_after_frames=300")
        run_recipe(raw, *TINY, "resume=true")
        state = load_checkpoint(raw / "acsf" / "checkpoint" / "state.pt")
        assert state["frames"] == 600 and "feature_scaler" not in state
        assert state["settings"][WL1] is None

    def test_feature_scaling_is_saved_and_resumed(self, tmp_path):
        run_dir = tmp_path / "run"
        scaled = (*TINY, "feature_scaling.method=standardize")
        run_recipe(run_dir, *scaled, "stop_after_frames=300")
        first = load_checkpoint(run_dir / "acsf" / "checkpoint" / "state.pt")
        scaler = first["feature_scaler"]
        assert scaler["kept"].tolist() == [False, True, True, True]  # eq. 8's constant dropped
        assert first["sizes"]["feature_dim"] == 3
        assert first["sizes"]["feature_scaling"] == "standardize"
        bad = run_recipe(run_dir, *TINY, "resume=true", fails=True)  # the default: none
        assert "feature_scaling='standardize'" in bad.stderr
        run_recipe(run_dir, *scaled, "resume=true", "feature_scaling.frames=50")  # not recalibrated
        last = load_checkpoint(run_dir / "acsf" / "checkpoint" / "state.pt")
        assert last["frames"] == 600
        for name, value in scaler.items():
            assert torch.equal(last["feature_scaler"][name], value), name
        # the paper's critic on raw features, one override away
        paper = run_recipe(tmp_path / "paper", *TINY, "loss=paper", "collector.total_frames=200")
        state = load_checkpoint(tmp_path / "paper" / "acsf" / "checkpoint" / "state.pt")
        assert "feature_scaler" not in state and state["sizes"]["feature_dim"] == 4
        sizes = state["sizes"]
        assert (sizes["psi_loss"], sizes["twin_rule"], sizes["layer_norm"]) == (
            "per_feature",
            "feature_mean",
            False,
        )
        assert paper.returncode == 0

    def test_goal_relabelling_for_acsf_only(self, tmp_path):
        run_dir = tmp_path / "run"
        relabel = ("replay_buffer.relabel_goals=0.5", "replay_buffer.relabel_from=goal_space")
        run_recipe(run_dir, "agent=both", *TINY, *relabel, "stop_after_frames=300")
        acsf = load_checkpoint(run_dir / "acsf" / "checkpoint" / "state.pt")
        assert acsf["sizes"]["relabel_goals"] == 0.5 and acsf["updates"] > 0
        assert acsf["settings"]["replay_buffer.relabel_from"] == "goal_space"
        # SAC's stored reward belongs to its own goal: it never relabels
        sac = load_checkpoint(run_dir / "sac" / "checkpoint" / "state.pt")
        assert sac["sizes"]["relabel_goals"] == 0.0
        # a resume that stops relabelling is refused by name: the settings first, then the sizes
        off = ("replay_buffer.relabel_goals=0", "replay_buffer.relabel_from=train_goals")
        bad = run_recipe(run_dir, *TINY, *off, "resume=true", fails=True)
        assert "replay_buffer.relabel_from='goal_space'" in bad.stderr
        bad = run_recipe(run_dir, *TINY, off[0], relabel[1], "resume=true", fails=True)
        assert "relabel_goals=0.5" in bad.stderr

    def test_resume_continues_the_wandb_run(self, tmp_path):
        pytest.importorskip("wandb")
        run_dir = tmp_path / "run"
        wandb = [*TINY, "agent=acsf", "logger.backend=wandb"]
        # interrupted after 200 frames' checkpoint; wandb's run finishes as its process exits
        run_recipe(run_dir, *wandb, "stop_after_frames=300", in_process=False)
        run_recipe(run_dir, *wandb, "resume=true", in_process=False)
        # wandb's offline folders end in the run id: the resume logged to the same run
        runs = sorted((run_dir / "acsf" / "wandb").glob("offline-run-*"))
        assert len(runs) == 2
        # (offline-run-<date>_<time>-<id>, "-1" appended when both start in the same second)
        ids = {re.fullmatch(r"offline-run-\d+_\d+-([a-z0-9]+)(-\d+)?", r.name)[1] for r in runs}
        assert len(ids) == 1, runs

    def test_resume_rejects_other_sizes(self, tmp_path):
        run_dir = tmp_path / "run"
        run_recipe(run_dir, *TINY, "stop_after_frames=300")
        bad = run_recipe(run_dir, *TINY, "resume=true", "network.num_cells=[16,16]", fails=True)
        assert "num_cells=[32, 32]" in bad.stderr

    def test_resume_refuses_a_changed_setting_and_keeps_the_record(self, tmp_path):
        run_dir = tmp_path / "run"
        run_recipe(run_dir, *TINY, "stop_after_frames=300")
        record = (run_dir / ".hydra" / "config.yaml").read_text()
        assert "max_episode_steps: 50" in record
        for i, (setting, saved) in enumerate(
            [
                ("optim.lr=0.001", "optim.lr=0.0003"),
                ("seed=1", "seed=0"),
                ("env.frame_skip=3", "env.frame_skip=2"),
                ("replay_buffer.size=500", "replay_buffer.size=100000"),
            ]
        ):
            # the first as a user runs it: Hydra writes the record, the refusal keeps it
            bad = run_recipe(run_dir, *TINY, "resume=true", setting, fails=True, in_process=i > 0)
            assert f"checkpoint was written with {saved} but the config has {setting}" in bad.stderr
        # a refused resume never rewrites the run's record
        assert (run_dir / ".hydra" / "config.yaml").read_text() == record
        unknown = run_recipe(run_dir, *TINY, "resume=true", "resume_allow=[lr]", fails=True)
        assert "resume_allow names ['lr']: expected names in" in unknown.stderr
        # allowed by name: the change is recorded where it happened
        run_recipe(run_dir, *TINY, "resume=true", "optim.lr=0.001", "resume_allow=[optim.lr]")
        state = load_run_checkpoint(run_dir / "acsf" / "checkpoint")
        assert state["frames"] == 600 and state["settings"]["optim.lr"] == 0.001
        assert state["setting_changes"] == [{"frames": 200, "changed": {"optim.lr": [3e-4, 1e-3]}}]
        assert "resume_allow:\n- optim.lr" in (run_dir / ".hydra" / "config.yaml").read_text()

    def test_both_resumes_an_agent_that_had_not_started(self, tmp_path):
        run_dir = tmp_path / "run"
        short = (*TINY, "collector.total_frames=300", "eval.every_frames=300")
        # as if agent=both was killed before SAC's first checkpoint: ACSF done, SAC absent
        run_recipe(run_dir, *short, "agent=acsf")
        acsf_rows = (run_dir / "acsf" / "eval.csv").read_text()
        (run_dir / "sac").mkdir()
        (run_dir / "sac" / "eval.csv").write_text("frames,split,return\n0,train,-1.0\n")
        run_recipe(run_dir, *short, "agent=both", "resume=true")
        assert (run_dir / "acsf" / "eval.csv").read_text() == acsf_rows  # not trained again
        sac = load_run_checkpoint(run_dir / "sac" / "checkpoint")
        assert sac["frames"] == 300 and sac["sizes"]["agent"] == "sac"
        rows = read_rows(run_dir / "sac" / "eval.csv")
        assert [(r["frames"], r["split"]) for r in rows] == [
            (f, s) for f in ("0", "300") for s in ("train", "test")
        ]

    def test_compiled_loss_trains_like_eager(self, tmp_path):
        # compile.compile=true (inductor, as on a GPU) must change speed, not the updates
        short = [*TINY, "collector.total_frames=300", "eval.every_frames=300"]
        run_recipe(tmp_path / "eager", *short)
        # a fresh process: no compiled graph cached by another test
        run_recipe(tmp_path / "compiled", *short, "compile.compile=true", in_process=False)
        eager = load_checkpoint(tmp_path / "eager" / "acsf" / "checkpoint" / "state.pt")
        compiled = load_checkpoint(tmp_path / "compiled" / "acsf" / "checkpoint" / "state.pt")
        assert compiled["updates"] == eager["updates"] > 0
        for name, value in eager["loss"].items():
            torch.testing.assert_close(compiled["loss"][name], value, atol=1e-5, rtol=1e-4)
        # the flag reaches torch.compile: an unknown backend is refused by name
        bad = run_recipe(
            tmp_path / "bad", *short, "compile.compile=true", "compile.backend=nope", fails=True
        )
        assert "Invalid backend: 'nope'" in bad.stderr

    @pytest.mark.parametrize("features", ["phi_fixed_w_regressed", "w_fixed_phi_regressed"])
    def test_figure2_variants_run(self, tmp_path, features):
        run_dir = tmp_path / "run"
        # phi or w is trained here: standardising them is refused by name
        scaled = (f"features={features}", "feature_scaling.method=standardize")
        refused = run_recipe(run_dir, *TINY, *scaled, fails=True)
        assert "set feature_scaling.method=none" in refused.stderr
        shutil.rmtree(run_dir, ignore_errors=True)
        run_recipe(run_dir, *TINY, f"features={features}", "collector.total_frames=300")
        state = load_checkpoint(run_dir / "acsf" / "checkpoint" / "state.pt")
        assert state["frames"] == 300
        if features == "w_fixed_phi_regressed":
            assert "phi" in state
        else:
            assert any("task_weight" in k for k in state["loss"])

    def test_learned_features_pretrained_in_run_then_reused(self, tmp_path):
        run_dir = tmp_path / "run"
        pretrain = TINY_PRETRAIN
        run_recipe(run_dir, *TINY, "features=learned", "collector.total_frames=200", *pretrain)
        features = run_dir / "features.pt"
        assert load_checkpoint(features)["feature_dim"] == 8  # the recipe's feature_dim
        state = load_checkpoint(run_dir / "acsf" / "checkpoint" / "state.pt")
        assert state["sizes"]["features"] == "learned" and state["sizes"]["feature_dim"] == 8
        # the same phi / w from a file, with a config that expects another D: a clear error
        bad = run_recipe(
            tmp_path / "other",
            *TINY,
            "features=learned",
            f"features_checkpoint={features}",
            "feature_dim=6",
            fails=True,
        )
        assert "feature_dim=8 but the config expects feature_dim=6" in bad.stderr

    def test_learned_features_with_the_residual(self, tmp_path):
        pretrain = TINY_PRETRAIN
        run_dir = tmp_path / "run"
        short = (*TINY, "agent=acsf", "features=learned", "collector.total_frames=400", *pretrain)
        # the residual is the stored goal's: the default's HER would relabel it away
        with_her = run_recipe(tmp_path / "her", *short, "features_residual=true", fails=True)
        assert "replay_buffer.relabel_goals=0, got" in with_her.stderr
        # raw features (weight_l1=auto rescales frozen ones): the replay's phi is ResidualFeatures'
        short = (*short, "replay_buffer.relabel_goals=0", "feature_scaling.weight_l1=null")
        run_recipe(run_dir, *short, "features_residual=true")
        found = run_dir / "acsf" / "checkpoint"
        assert load_checkpoint(found / "state.pt")["sizes"]["feature_dim"] == 8 + 1
        # on every collected transition phi' . w' is the reward: the residual closes the gap
        replay = load_replay(found)
        _, w8, _ = load_features(run_dir / "features.pt", 8, torch.device("cpu"))
        weights = ResidualTaskWeights(w8)(replay.copy())["task_weights"]
        features = replay["next", "features"]
        assert features.shape[-1] == 9 and torch.equal(weights[:, -1], torch.ones(len(replay)))
        predicted = (features * weights).sum(-1, keepdim=True)
        torch.testing.assert_close(predicted, replay["next", "reward"], atol=1e-5, rtol=1e-5)
        learned = (features[:, :8] * weights[:, :8]).sum(-1, keepdim=True)
        assert not torch.allclose(
            learned, replay["next", "reward"], atol=1e-3
        )  # phi . w alone is off
        bad = run_recipe(
            tmp_path / "bad", *short, "features_residual=true", "features_online=true", fails=True
        )
        assert "features_residual=true appends r - phi . w(g)" in bad.stderr

    def test_learned_features_regressed_online(self, tmp_path):
        pretrain = TINY_PRETRAIN
        run_dir = tmp_path / "run"
        short = (*TINY, "features=learned", "collector.total_frames=400", *pretrain)
        run_recipe(run_dir, *short, "features_online=true")
        state = load_checkpoint(run_dir / "acsf" / "checkpoint" / "state.pt")
        pretrained = load_checkpoint(run_dir / "features.pt")["phi"]
        online = state["phi"]  # phi is trained, and saved with the run, from its pretraining
        assert online.keys() == pretrained.keys()
        assert any(not torch.equal(online[k], pretrained[k]) for k in online)
        assert state["settings"]["features_online"] is True
        # the regression's fit is logged beside the RL losses, one row per collector batch
        logs = run_dir / "acsf" / "logs" / "multigoal_reacher_acsf" / "scalars" / "train"
        r2 = [float(v) for _, v in csv.reader((logs / "phi_r2.csv").open())]
        assert r2 and all(v <= 1.0 for v in r2)
        assert (logs / "phi_loss.csv").is_file()
        # a resume must not switch it off; hand-crafted features cannot be regressed this way
        bad = run_recipe(run_dir, *short, "resume=true", fails=True)
        assert "features_online=True" in bad.stderr
        refused = run_recipe(tmp_path / "hand", *TINY, "features_online=true", fails=True)
        assert "features_online=true" in refused.stderr and "features=learned" in refused.stderr

    def test_learns_with_handcrafted_features(self, tmp_path):
        """A short ACSF run beats the random policy by a margin a broken loss would not reach."""
        run_dir = tmp_path / "run"
        run_recipe(
            run_dir,
            "collector.total_frames=4000",
            "collector.init_random_frames=1000",
            "network.num_cells=[64,64]",
            "optim.batch_size=128",
            "optim.lr=1e-3",
            "eval.every_frames=4000",
            "checkpoint.every_frames=4000",
        )
        final = [r for r in read_rows(run_dir / "acsf" / "eval.csv") if r["frames"] == "4000"]
        train_return = next(float(r["return"]) for r in final if r["split"] == "train")
        # the random policy on the same goals and poses
        env = make_multigoal_reacher("train", max_episode_steps=100)
        torch.manual_seed(0)
        random_returns = []
        for i, goal in enumerate(REACHER_TRAIN_GOALS):
            env.set_seed(1000 + i)
            start = env.reset(TensorDict(goal=goal), set_state=True)
            random_returns.append(
                env.rollout(100, auto_reset=False, tensordict=start)["next", "reward"].sum().item()
            )
        random_return = sum(random_returns) / len(random_returns)
        assert train_return > random_return + 1.5, (train_return, random_return)
        losses = [
            float(r[1])
            for r in csv.reader(
                (
                    run_dir
                    / "acsf"
                    / "logs"
                    / "multigoal_reacher_acsf"
                    / "scalars"
                    / "train"
                    / "loss_psi.csv"
                ).open()
            )
        ]
        assert sum(losses[-3:]) / 3 < losses[0] / 3, losses


def _config(run_dir: Path, *overrides: str):
    with initialize_config_dir(str(ROOT / "recipes"), version_base="1.3"):
        return compose("multigoal_reacher", [f"run_dir={run_dir}", *TINY, *overrides])


class TestTrainingGuards:
    def test_check_finite_names_the_tensor_and_the_place(self):
        data = TensorDict({"next": {"reward": torch.tensor([[0.0], [float("nan")]])}}, [2])
        with pytest.raises(NonFiniteError, match=r"entries \('next', 'reward'\) in the batch"):
            check_transitions(data, frames=300)
        check_transitions(data[:1], frames=300)
        net = torch.nn.Linear(2, 1)
        net(torch.ones(1, 2)).sum().backward()
        check_update({"loss_psi": torch.tensor(1.0)}, net, step=5)
        net.bias.grad[0] = float("inf")
        with pytest.raises(NonFiniteError, match="gradients of 'bias' at update 5"):
            check_update({"loss_psi": torch.tensor(1.0)}, net, step=5)
        with pytest.raises(NonFiniteError, match="losses 'loss_q' at update 7"):
            check_update({"loss_q": torch.tensor(float("nan"))}, net, step=7)

    def test_check_finite_lets_finite_tensors_whose_sum_overflows_pass(self):
        # the fast path (one sum per tensor) is not finite here: the exact test decides
        huge = torch.full((4,), 3e38)
        assert not torch.isfinite(huge.sum())
        check_finite([("huge", huge)], what="parameters", where="here")
        huge[2], other = float("-inf"), torch.tensor([float("inf"), float("-inf")])
        with pytest.raises(NonFiniteError, match=r"parameters 'huge', 'other' here"):
            check_finite(
                [("huge", huge), ("fine", torch.ones(3)), ("other", other)],
                what="parameters",
                where="here",
            )

    def test_nan_transition_never_enters_the_buffer(self, tmp_path):
        import multigoal_reacher as recipe

        from acsf_torchrl.training.loop import train

        run_dir = tmp_path / "run"
        cfg = _config(run_dir, "agent=sac")
        setup = recipe.reacher_setup(cfg, torch.device("cpu"))
        make = setup.make_train_env
        broken = dataclasses.replace(
            setup, make_train_env=lambda: TransformedEnv(make(), NaNRewardAfter(300))
        )
        with pytest.raises(
            NonFiniteError, match=r"\('next', 'reward'\).* in the batch collected after 300"
        ):
            train(cfg, "sac", run_dir / "sac", broken)
        # the checkpoint at 200 frames is the last one, and all of it is finite
        rb = make_replay_buffer(1000, 32, torch.device("cpu"))
        state = load_run_checkpoint(run_dir / "sac" / "checkpoint", replay_buffer=rb)
        assert state["frames"] == 200 and len(rb) == 200
        assert all(v.isfinite().all() for v in rb.storage[:200].values(True, True))

    def test_diverged_update_stops_before_the_step_and_keeps_the_checkpoint(self, tmp_path):
        run_dir = tmp_path / "run"
        # Adam's first steps are about lr in size: the networks overflow within a few updates
        overrides = ("optim.lr=1e30", "checkpoint.every_frames=100")
        bad = run_recipe(run_dir, *TINY, *overrides, fails=True)
        assert "NonFiniteError: non-finite" in bad.stderr
        assert "stopped before optimizer.step()" in bad.stderr
        state = load_run_checkpoint(run_dir / "acsf" / "checkpoint")
        assert state["frames"] == 100 and state["updates"] == 0
        assert all(v.isfinite().all() for v in state["loss"].values() if v.is_floating_point())
