"""The hostile cases of issue 15, each with the outcome it must get: the one home of the cases.

``tests/benchmarks/test_robustness.py`` runs every case and asserts its outcome;
``benchmarks/robustness.py`` runs the same cases and writes ``docs/results/robustness.md``.
What each case does, and how its outcome is read from the evidence, is in
``robustness_actions.py`` (API inputs and configs) and ``robustness_files.py`` (damaged
files, NaN in training).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from benchmarks.robustness_actions import (
    ANSWER_AND_WARNING,
    CLEAR_ERROR,
    CORRECT,
    REFUSED_FALLBACK,
    Outcome,
    Workspace,
    config,
    exp_name_escapes,
    float64,
    gpi_wrong_d,
    ill_conditioned,
    int_features,
    int_terminated,
    loss_on,
    nan_at,
    phi_wrong_shape,
    rank_deficient,
    reacher,
)
from benchmarks.robustness_files import (
    damaged,
    delete_replay,
    diverged_update,
    garble_state,
    garbled_dataset,
    garbled_features,
    nan_reward,
    pickle_in_dataset,
    pickle_in_legacy_memmap,
    pickle_in_replay,
    resume_changed,
    truncate_replay,
    truncate_replay_data,
)


@dataclass(frozen=True)
class Case:
    """One hostile case: ``run(workspace)`` does it and reports the :class:`Outcome` it got."""

    name: str
    group: str
    tried: str
    expected: str
    run: Callable[[Workspace], Outcome]
    note: str = ""  # why, where the outcome is not yet the one the case should get


# ---------------------------------------------------------------- the catalogue
def _nan(key: str) -> str:
    return rf"ValueError: .*'{key}'.*NaN or inf"


CASES: list[Case] = [
    # bad inputs to the public API
    Case(
        "loss_int_terminated",
        "api",
        "`SFSACLoss` on a batch whose `(next, terminated)` is int64 (`~0 == -1` flips gamma)",
        CLEAR_ERROR,
        loss_on(int_terminated, r"TypeError: .*'terminated'.*torch.int64.*expected torch.bool"),
    ),
    Case(
        "loss_nan_observation",
        "api",
        "`SFSACLoss` on a batch with a NaN observation",
        CLEAR_ERROR,
        loss_on(nan_at("observation"), _nan("observation")),
    ),
    Case(
        "loss_nan_action",
        "api",
        "`SFSACLoss` on a batch with a NaN action",
        CLEAR_ERROR,
        loss_on(nan_at("action"), _nan("action")),
    ),
    Case(
        "loss_nan_goal",
        "api",
        "`SFSACLoss` on a batch with a NaN goal",
        CLEAR_ERROR,
        loss_on(nan_at("goal"), _nan("goal")),
    ),
    Case(
        "loss_float64_batch",
        "api",
        "`SFSACLoss` (float32 networks) on a float64 batch",
        CLEAR_ERROR,
        loss_on(float64, r"TypeError: .*torch.float64, expected torch.float32"),
    ),
    Case(
        "loss_empty_batch",
        "api",
        "`SFSACLoss` on an empty batch",
        CLEAR_ERROR,
        loss_on(lambda b: b[:0], r"ValueError: .*batch is empty"),
    ),
    Case(
        "reacher_nan_goal",
        "api",
        "`make_multigoal_reacher(goals=[[0.1, nan]])`",
        CLEAR_ERROR,
        reacher(
            r"ValueError: goal \[0.1.*nan\] is not finite",
            goals=torch.tensor([[0.1, float("nan")]]),
        ),
    ),
    Case(
        "reacher_fractional_episode",
        "api",
        "`make_multigoal_reacher(max_episode_steps=2.5)`",
        CLEAR_ERROR,
        reacher(
            r"ValueError: max_episode_steps must be an integer >= 1, got 2.5", max_episode_steps=2.5
        ),
    ),
    Case(
        "feature_transform_phi_shape",
        "api",
        "`FeatureTransform` with a phi that returns `[B, 1, D]`",
        CLEAR_ERROR,
        phi_wrong_shape,
    ),
    Case(
        "task_weights_rank_deficient",
        "api",
        "`infer_task_weights` on features with a column equal to another up to float32 rounding",
        CLEAR_ERROR,
        rank_deficient,
    ),
    Case(
        "task_weights_ill_conditioned",
        "api",
        "`infer_task_weights` on nearly collinear features (noise 1e-4)",
        ANSWER_AND_WARNING,
        ill_conditioned,
    ),
    Case(
        "task_weights_int_features",
        "api",
        "`infer_task_weights` on int64 features",
        CORRECT,
        int_features,
    ),
    Case(
        "gpi_wrong_d_task_weights",
        "api",
        "`GPIPolicy.set_task_weights` with D = 5 for a psi of D = 4 (+ entropy)",
        CLEAR_ERROR,
        gpi_wrong_d,
    ),
    # config values, through the recipe's command line
    Case(
        "config_eval_every_zero",
        "config",
        "`eval.every_frames=0`",
        CLEAR_ERROR,
        config("eval.every_frames=0", r"ValueError: eval.every_frames=0: expected an integer >= 1"),
    ),
    Case(
        "config_checkpoint_every_zero",
        "config",
        "`checkpoint.every_frames=0`",
        CLEAR_ERROR,
        config(
            "checkpoint.every_frames=0",
            r"ValueError: checkpoint.every_frames=0: expected an integer >= 1",
        ),
    ),
    Case(
        "config_frames_per_batch_zero",
        "config",
        "`collector.frames_per_batch=0`",
        CLEAR_ERROR,
        config(
            "collector.frames_per_batch=0",
            r"ValueError: collector.frames_per_batch=0: expected an integer >= 1",
        ),
    ),
    Case(
        "config_buffer_size_zero",
        "config",
        "`replay_buffer.size=0`",
        CLEAR_ERROR,
        config(
            "replay_buffer.size=0", r"ValueError: replay_buffer.size=0: expected an integer >= 1"
        ),
    ),
    Case(
        "config_total_frames_zero",
        "config",
        "`collector.total_frames=0`",
        CLEAR_ERROR,
        config(
            "collector.total_frames=0",
            r"ValueError: collector.total_frames=0: expected an integer >= 1",
        ),
    ),
    Case(
        "config_total_frames_negative",
        "config",
        "`collector.total_frames=-5`",
        CLEAR_ERROR,
        config(
            "collector.total_frames=-5",
            r"ValueError: collector.total_frames=-5: expected an integer >= 1",
        ),
    ),
    Case(
        "config_batch_over_buffer",
        "config",
        "`optim.batch_size=200` with `replay_buffer.size=100`",
        CLEAR_ERROR,
        config(
            "optim.batch_size=200",
            r"ValueError: optim.batch_size=200 is larger than replay_buffer.size=100",
            "replay_buffer.size=100",
        ),
    ),
    Case(
        "config_gamma_above_one",
        "config",
        "`optim.gamma=1.5`",
        CLEAR_ERROR,
        config("optim.gamma=1.5", r"ValueError: optim.gamma=1.5: expected a discount in \[0, 1\)"),
    ),
    Case(
        "config_tau_two",
        "config",
        "`optim.tau=2`",
        CLEAR_ERROR,
        config("optim.tau=2", r"ValueError: optim.tau=2: expected a soft-update rate in \(0, 1\]"),
    ),
    Case(
        "config_alpha_init_zero",
        "config",
        "`loss.alpha_init=0`",
        CLEAR_ERROR,
        config("loss.alpha_init=0", r"ValueError: loss.alpha_init=0: expected a number > 0"),
    ),
    Case(
        "config_fractional_episode",
        "config",
        "`env.max_episode_steps=2.5`",
        CLEAR_ERROR,
        config(
            "env.max_episode_steps=2.5",
            r"ValueError: env.max_episode_steps=2.5: expected an integer >= 1",
        ),
    ),
    Case(
        "config_pretrain_typo",
        "config",
        "`features=learned +pretrain.optim.stepz=5` (a typo of `steps`)",
        CLEAR_ERROR,
        config(
            "+pretrain.optim.stepz=5",
            r"ValueError: pretrain override 'optim.stepz' is not a field",
            "features=learned",
        ),
    ),
    Case(
        "config_exp_name_escapes",
        "config",
        "`logger.exp_name=../..` (logs outside `run_dir`)",
        CLEAR_ERROR,
        exp_name_escapes,
    ),
    # damaged checkpoints, resumed with resume=true
    Case(
        "checkpoint_garbled_state",
        "checkpoint",
        "256 garbled bytes in the newest `state.pt`",
        REFUSED_FALLBACK,
        damaged(garble_state, r"state.pt is damaged"),
    ),
    Case(
        "checkpoint_truncated_replay",
        "checkpoint",
        "the newest `replay.pt` cut short by 100 bytes",
        REFUSED_FALLBACK,
        damaged(truncate_replay, r"replay.pt is damaged"),
    ),
    Case(
        "checkpoint_truncated_replay_data",
        "checkpoint",
        "the newest replay's data file `replay.0.raw` (one entry's rows) cut short by 100 bytes",
        REFUSED_FALLBACK,
        damaged(truncate_replay_data, r"replay\.\d+\.raw is damaged"),
    ),
    Case(
        "checkpoint_deleted_replay",
        "checkpoint",
        "the newest `replay.pt` deleted",
        REFUSED_FALLBACK,
        damaged(delete_replay, r"replay.pt is missing"),
    ),
    Case(
        "checkpoint_pickle_in_replay",
        "checkpoint",
        "`replay.pt` replaced by a pickle that calls `os.mkdir`, manifest hashes recomputed",
        CLEAR_ERROR,
        damaged(pickle_in_replay, r"replay\.pt holds objects other than tensors"),
    ),
    Case(
        "checkpoint_pickle_in_memmap",
        "checkpoint",
        "a `replay/` memmap (the layout before manifests) holding a pickle that calls `os.mkdir`",
        CLEAR_ERROR,
        damaged(pickle_in_legacy_memmap, r"entry 'e' is not a plain tensor"),
    ),
    Case(
        "resume_changed_seed",
        "checkpoint",
        "`resume=true seed=1` on a run trained with `seed=0`",
        CLEAR_ERROR,
        resume_changed("seed=1", r"ValueError: .*seed=0 but the config has seed=1"),
    ),
    Case(
        "resume_changed_buffer_size",
        "checkpoint",
        "`resume=true replay_buffer.size=1000` on a run trained with the default size",
        CLEAR_ERROR,
        resume_changed("replay_buffer.size=1000", r"ValueError: .*replay_buffer.size"),
    ),
    # damaged data files, read through the public API
    Case(
        "dataset_garbled",
        "checkpoint",
        "`load_dataset` on a dataset whose `data.pt` has 256 garbled bytes",
        CLEAR_ERROR,
        garbled_dataset,
    ),
    Case(
        "dataset_pickle",
        "checkpoint",
        "`load_dataset` on a dataset whose `data.pt` is a pickle that calls `os.mkdir`, manifest hash recomputed",
        CLEAR_ERROR,
        pickle_in_dataset,
    ),
    Case(
        "features_checkpoint_garbled",
        "checkpoint",
        "`load_decomposition` (`features_checkpoint=`) on a file with 256 garbled bytes",
        CLEAR_ERROR,
        garbled_features,
    ),
    # NaN in training
    Case(
        "training_nan_reward",
        "training",
        "`agent=sac` whose training env's reward turns NaN after 250 steps, then resumed",
        CLEAR_ERROR,
        nan_reward,
    ),
    Case(
        "training_diverged_update",
        "training",
        "`optim.lr=1e30` (the networks overflow in the first updates); the last checkpoint read back",
        CLEAR_ERROR,
        diverged_update,
    ),
]
