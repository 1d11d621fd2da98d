"""The learning benchmark's resumable bookkeeping (benchmarks/learning_plan.py): run order and
what counts as done. The benchmark itself trains for hours and is not run here."""

from __future__ import annotations

from pathlib import Path

import learning_order as lo
import learning_plan as lp
import learning_results as lr
import pytest


@pytest.fixture
def runs_dir(tmp_path, monkeypatch):
    monkeypatch.setattr(lp, "RUNS", tmp_path)
    return tmp_path


def write_eval(path: Path, rows: list[tuple[int, str, float]]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = ["frames,split,return,success,final_distance"]
    lines += [f"{f},{s},{r},0.5,0.1" for f, s, r in rows]
    path.write_text("\n".join(lines) + "\n")


class TestPlan:
    def test_every_run_once_and_budgets_grow_per_run(self):
        runs = lo.plan()
        assert len(runs) == len(set(runs))
        budgets: dict[tuple[str, int], list[int]] = {}
        for run in runs:
            budgets.setdefault((run.method.name, run.seed), []).append(run.frames)
        # a run listed again only extends its budget, never shrinks it
        assert all(b == sorted(b) for b in budgets.values())

    def test_issue_budget_for_the_main_comparison(self):
        runs = lo.plan()
        for method in (lp.ACSF, lp.SAC, lp.ACSF_LEARNED):
            seeds = {r.seed for r in runs if r.method == method and r.frames == 100_000}
            assert seeds == {0, 1, 2}, method.name

    def test_seed_zero_of_every_main_method_before_any_seed_one(self):
        runs = lo.plan()
        main = (lp.ACSF, lp.SAC, lp.ACSF_LEARNED)
        for frames in (30_000, 100_000):
            order = [r for r in runs if r.method in main and r.frames == frames]
            first_seed_one = next(i for i, r in enumerate(order) if r.seed == 1)
            assert {r.method for r in order[:first_seed_one]} == set(main)

    def test_batched_env_runs_come_last(self):
        # issue 17's runs were appended: the runs planned before them keep their order
        runs = lo.plan()
        batched = [r for r in runs if r.method.group == "batched"]
        start = runs.index(batched[0])
        assert runs[start : start + len(batched)] == batched
        # after them only runs appended later (a new seed, or a new method), none run before
        for run in runs[start + len(batched) :]:
            assert run.method.group != "batched" and run not in runs[:start]
        names = (
            "acsf_metric_ln_envs8",
            "sac_ln_envs8",
            "acsf_metric_ln_fused",
            "sac_ln_fused",
            "acsf_metric_ln_fastloop",
            "sac_ln_fastloop",
        )
        assert {(r.method.name, r.seed, r.frames) for r in batched} == {
            (m, s, 30_000) for m in names for s in (0, 1, 2)
        }
        for run in batched:  # one change each from the default's rows: batched envs or fused
            envs, fused = (  # Adam; the fast-loop rows add 64 batches per sample to the fused
                "env.num_envs=8" in run.method.overrides,
                "optim.fused=true" in run.method.overrides,
            )
            assert envs != fused, run.method.name
            fast = "replay_buffer.batches_per_call=64" in run.method.overrides
            assert fast == run.method.name.endswith("_fastloop"), run.method.name

    def test_every_run_vectorises_the_twins_and_all_but_fast_rows_step_as_recorded(self):
        import learning

        for run in lo.plan():
            cmd = learning.command(run, resume=False)
            fused = "true" if run.method.name.endswith(("_fused", "_fastloop")) else "false"
            per_call = "64" if run.method.name.endswith("_fastloop") else "1"
            assert [c for c in cmd if "deactivate_vmap" in c] == ["loss.deactivate_vmap=false"]
            assert [c for c in cmd if c.startswith("eval.batched")] == ["eval.batched=false"]
            assert [c for c in cmd if "optim.fused" in c] == [f"optim.fused={fused}"]
            assert [c for c in cmd if "batches_per_call" in c] == [
                f"replay_buffer.batches_per_call={per_call}"
            ]
            stdin = "true" if "_stdin" in run.method.name else "false"
            assert [c for c in cmd if "standardize_inputs" in c] == [
                f"network.standardize_inputs={stdin}"
            ]
            # one feature scaling each, raw unless the method's name says otherwise
            (scaling,) = [c for c in cmd if c.startswith("feature_scaling.method=")]
            if "_dropc" in run.method.name:
                assert scaling == "feature_scaling.method=drop_constant", run.method.name
            elif not run.method.name.endswith("_std"):
                assert scaling == "feature_scaling.method=none", run.method.name
            # one critic target rate each: the recorded 0.005 unless the name says _tau
            (tau,) = [c for c in cmd if c.startswith("optim.tau=")]
            fast = "_tau" in run.method.name
            assert tau == ("optim.tau=0.02" if fast else "optim.tau=0.005"), run.method.name
            # one psi baseline each: none unless the name says _goal_base or _state_base
            (base,) = [c for c in cmd if c.startswith("network.psi_baseline=")]
            kind = next((k for k in ("goal", "state") if f"_{k}_base" in run.method.name), "none")
            assert base == f"network.psi_baseline={kind}", run.method.name
            # one relabelling each: none unless the name says _relabel or _her (the recipe's
            # default relabels: HER), and an ACSF row names its psi loss
            (relabel,) = [c for c in cmd if c.startswith("replay_buffer.relabel_goals=")]
            relabels = ("_relabel" in run.method.name) or ("_her" in run.method.name)
            assert (relabel != "replay_buffer.relabel_goals=0") == relabels, run.method.name
            assert len([c for c in cmd if c.startswith("replay_buffer.relabel_from=")]) == 1
            if run.method.agent == "acsf":
                assert len([c for c in cmd if c.startswith("loss.psi_loss=")]) == 1


class TestDone:
    def test_later_row_wins_and_late_evaluations_snap(self, runs_dir):
        run = lp.Run(lp.MW_SAC, 0, 20_000)
        # Meta-World's 300-frame batches evaluate at 10200 instead of 10000; a resumed run
        # evaluates the same frame count again
        split_a = lp.MW_SPLITS[0]
        write_eval(run.eval_csv, [(10_200, split_a, 1.0), (10_200, split_a, 2.0)])
        rows = lr.read_eval(run.eval_csv)
        assert rows[(10_000, split_a)]["return"] == 2.0

    def test_done_needs_every_split(self, runs_dir):
        run = lp.Run(lp.SAC, 1, 30_000)
        assert lr.frames_done(run) == 0  # no eval.csv yet
        write_eval(
            run.eval_csv,
            [(20_000, "train", -1.0), (20_000, "test", -1.0), (30_000, "train", -0.5)],
        )
        assert lr.frames_done(run) == 20_000  # 30k lacks its held-out row
        assert run.eval_csv == runs_dir / "sac_s1" / "sac" / "eval.csv"

    def test_sac_and_its_tanh_critic_runs_stay_apart(self, runs_dir):
        # "sac_s*" must not glob "sac_tanh_critic_s*"
        rows = [(30_000, "train", -1.0), (30_000, "test", -1.0)]
        write_eval(lp.Run(lp.SAC, 0, 30_000).eval_csv, rows)
        write_eval(lp.Run(lp.SAC_TANH, 0, 30_000).eval_csv, [(f, s, -2.0) for f, s, _ in rows])
        write_eval(lp.Run(lp.SAC_TANH, 1, 30_000).eval_csv, rows)
        results = lr.collect_results()
        assert set(results["sac"]) == {0} and set(results["sac_tanh_critic"]) == {0, 1}
        assert results["sac"][0][(30_000, "train")]["return"] == -1.0
        assert "network.critic_activation=tanh" in lp.SAC_TANH.overrides
        assert not any("activation" in o for o in lp.SAC.overrides)


def test_default_method_is_the_recipe_default():
    # the runs reported as "the recipe default" must be what a user gets without overrides
    from omegaconf import OmegaConf

    from acsf_torchrl.training.agent import psi_baseline_for
    from acsf_torchrl.training.features import AUTO_WEIGHT_L1

    cfg = OmegaConf.load(lp.REACHER_RECIPE.with_name("multigoal_reacher.yaml"))
    for override in (*lp.RECIPE_DEFAULT.overrides, *lp.RECIPE_SAC.overrides):
        key, value = override.split("=", 1)
        if key == "eval.episodes_per_goal":  # more evaluation episodes: the same training
            continue
        default = str(OmegaConf.select(cfg, key)).lower()
        if key == "network.psi_baseline":  # auto: what it gives ACSF on hand-crafted features
            default = psi_baseline_for(default, "acsf", "handcrafted")
        if key == "feature_scaling.weight_l1" and default == "auto":  # the same: eq. 8 fixed
            default = str(AUTO_WEIGHT_L1)
        assert default == value, override
    assert "network.standardize_inputs=true" in lp.RECIPE_SAC.overrides  # the same inputs
    # and the paper's critic is what loss=paper gives
    paper = OmegaConf.merge(cfg, OmegaConf.load(lp.REACHER_RECIPE.parent / "loss" / "paper.yaml"))
    for override in lp.PAPER_LOSS:
        key, value = override.split("=", 1)
        assert str(OmegaConf.select(paper, key)).lower() == value, override


@pytest.mark.parametrize(
    ("method", "base", "changed"),
    [
        *zip(
            lp.RECIPE_ABLATIONS,
            [lp.LN_DEFAULT] * len(lp.RECIPE_ABLATIONS),
            [
                "loss.psi_loss=per_feature",
                None,  # no HER
                "network.layer_norm=false",
                "network.psi_baseline=none",
                "feature_scaling.method=standardize",
            ],
            strict=True,
        ),
        (lp.SAC_HER_NO_LN_POSES, lp.LN_SAC, "network.layer_norm=false"),
        *zip(
            lp.RECIPE_LEARNED,
            (lp.ACSF_LEARNED_ONLINE_HER_QLOSS_POSES, lp.ACSF_LEARNED_HER_QLOSS_POSES),
            ["network.layer_norm=false"] * 2,
            strict=True,
        ),
    ],
    ids=lambda v: getattr(v, "name", None) if not isinstance(v, str) else None,
)
def test_a_recipe_ablation_changes_one_setting(method, base, changed):
    """Each one-change row differs from its base in its one setting (no HER: the two of HER)."""
    ours, theirs = set(method.overrides), set(base.overrides)
    if changed is None:  # no HER: both of HER's settings go, nothing else changes
        assert theirs - ours == set(lp.HINDSIGHT) and ours <= theirs
    else:
        assert ours - theirs == {changed}
        assert {o.split("=")[0] for o in theirs - ours} <= {changed.split("=")[0]}
    assert method.agent == base.agent and method.group == base.group


def test_a_method_does_not_collect_another_methods_runs(runs_dir):
    # acsf_metric_ln_std_s0 is not seed 0 of acsf_metric_ln
    write_eval(runs_dir / "acsf_metric_ln_s1" / "acsf" / "eval.csv", [(10_000, "train", -1.0)])
    write_eval(runs_dir / "acsf_metric_ln_std_s0" / "acsf" / "eval.csv", [(10_000, "train", -2.0)])
    results = lr.collect_results()
    assert set(results["acsf_metric_ln"]) == {1}
    assert set(results["acsf_metric_ln_std"]) == {0}
    assert [s for s, _ in lr.seed_dirs("acsf_metric_ln")] == [1]


def test_learned_feature_families_agree_with_their_dimension():
    # a learned method reads features_ckpt(family) with feature_dim=FEATURE_DIM[family]: the
    # pretraining must write that D, and every learned method must name a known family
    for family, overrides in lp.FEATURES.items():
        assert f"model.feature_dim={lp.FEATURE_DIM[family]}" in overrides, family
    learned = {m.learned for m in lp.METHODS.values() if m.learned is not None}
    assert learned <= set(lp.FEATURES), learned - set(lp.FEATURES)
    assert lp.ACSF_LEARNED_DEFAULT.learned == "reacher_large"
    assert lp.ACSF_LEARNED_DEFAULT.recipe == lp.REACHER_RECIPE
    assert lp.MW_ACSF_DEFAULT.recipe == lp.METAWORLD_RECIPE


def test_learned_default_is_the_recipes_learned_features():
    # features=learned without overrides pretrains what acsf_learned_large_metric_ln measured
    from omegaconf import OmegaConf

    pretrain = OmegaConf.load(lp.PRETRAIN_RECIPE.with_name("pretrain_features.yaml"))
    recipe = OmegaConf.load(lp.REACHER_RECIPE.with_name("multigoal_reacher.yaml"))
    for override in lp.FEATURES["reacher_large"]:
        key, value = override.split("=", 1)
        if key == "model.feature_dim":  # the RL recipe passes its own feature_dim
            assert recipe.feature_dim == int(value)
        else:
            assert str(OmegaConf.select(pretrain, key)) == value, override
