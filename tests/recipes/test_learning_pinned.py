"""Learning per frame is pinned: the speed work of issue 17 must not change what a seed learns.

``pinned_learning.json`` holds the losses (the logger's per-batch means, 20 updates each)
and the evaluation rows of a tiny ``agent=both`` run at UTD 1, recorded with the loop as it
was before that work (commit ``4b263ba``). The run today must reproduce them: exactly on the
machine that recorded them (the tolerance is for other CPUs' float kernels, which differ in
the last bits), so a change to the loop that draws random numbers in another order, samples
another batch or steps the networks differently fails here.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from recipe_runner import read_rows, run_recipe

PINNED = json.loads(Path(__file__).with_name("pinned_learning.json").read_text())


# the recipe's speed defaults, the twin critics in one batched pass (loss.deactivate_vmap=false,
# `stacked_forward`, where the recording ran vmap), fused Adam (optim.fused) and the actor's
# actions drawn directly (`SamplingPolicy`), must learn what the recorded path learns: the same
# arithmetic, float rounding aside. Not pinned, as it draws the same samples in another order:
# the default 64 batches per replay sample (its learning per frame: benchmarks/learning_plan.py's
# fast-loop rows); both runs here draw a sample per update, as the recording did, and read raw
# inputs and features (the defaults since standardise the inputs and drop eq. 8's constant
# feature: that changes what is learned, on purpose; the tau of the recording is pinned too,
# psi without a baseline, and its loss and replay: the task metric, no goal relabelling; and the
# critic's LayerNorm)
@pytest.fixture(
    scope="module",
    params=[
        ["loss.deactivate_vmap=false", "optim.fused=false", "eval.batched=false"],
        [],  # the episodes evaluated at once too (eval.batched): the same rows, rounding aside
    ],
    ids=["recorded", "defaults"],
)
def run_dir(request, tmp_path_factory) -> Path:
    run_dir = tmp_path_factory.mktemp("pinned") / "run"
    recorded = (
        "replay_buffer.batches_per_call=1",
        "network.standardize_inputs=false",
        "feature_scaling.method=none",
        "feature_scaling.weight_l1=null",
        "optim.tau=0.005",
        "network.psi_baseline=none",
        "loss.psi_loss=task_metric",
        "replay_buffer.relabel_goals=0",
        "network.layer_norm=true",
    )
    run_recipe(run_dir, *PINNED["overrides"], *recorded, *request.param)
    return run_dir


class TestLearningPerFrame:
    @pytest.mark.parametrize("agent", ["acsf", "sac"])
    def test_losses_match_the_recording(self, run_dir, agent):
        logs = run_dir / agent / "logs" / f"multigoal_reacher_{agent}" / "scalars" / "train"
        pinned = PINNED["agents"][agent]["losses"]
        assert sorted(p.stem for p in logs.glob("loss_*.csv")) == sorted(pinned)
        for name, rows in pinned.items():
            got = [[int(f), float(v)] for f, v in csv.reader((logs / f"{name}.csv").open())]
            assert [f for f, _ in got] == [f for f, _ in rows], name
            assert [v for _, v in got] == pytest.approx([v for _, v in rows], rel=1e-4, abs=1e-6), (
                name
            )

    @pytest.mark.parametrize("agent", ["acsf", "sac"])
    def test_evaluation_matches_the_recording(self, run_dir, agent):
        rows = read_rows(run_dir / agent / "eval.csv")
        pinned = PINNED["agents"][agent]["eval"]
        assert [(r["frames"], r["split"]) for r in rows] == [
            (str(int(r["frames"])), r["split"]) for r in pinned
        ]
        for row, ref in zip(rows, pinned, strict=True):
            for key in ("return", "success", "final_distance"):
                assert float(row[key]) == pytest.approx(ref[key], rel=1e-4, abs=1e-6), key
