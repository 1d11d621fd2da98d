"""The learning benchmark's report: ``docs/results/learning.md`` (tables over seeds, critic
diagnostics, the paper's claims vs ours, the status of the plan) and its learning-curve PNGs,
rewritten from every ``eval.csv`` and training log found under ``learning_plan.RUNS``.
"""

from __future__ import annotations

import csv
import statistics
from pathlib import Path

import learning_plan
from learning_critic import critic_diagnostics, critic_values, overestimation_note
from learning_plan import (
    ABLATIONS,
    ACSF,
    ACSF_DEFAULT,
    ACSF_LEARNED,
    ACSF_LEARNED_DEFAULT,
    ACSF_LEARNED_ONLINE,
    ACSF_LEARNED_RESIDUAL,
    ACSF_LEARNED_SMALL,
    ACSF_QHEAD_POSES,
    ACSF_RELABEL,
    ACSF_RELABEL_SPACE,
    ACSF_STDIN_GOAL_BASE,
    FEATURE_DIM,
    LN_DEFAULT,
    LN_SAC,
    METRIC_ABLATIONS,
    MW_ACSF,
    MW_ACSF_DEFAULT,
    MW_ACSF_NOISY,
    MW_ACSF_ONLINE,
    MW_ACSF_RESIDUAL,
    MW_ACSF_RESIDUAL_STDIN,
    MW_METHODS,
    MW_SAC,
    MW_SAC_LN,
    MW_SAC_LN_STDIN,
    MW_SAC_TANH,
    MW_SPLITS,
    RECIPE_DEFAULT,
    RECIPE_RAW,
    RECIPE_SAC,
    REPORT_FRAMES,
    SAC,
    SAC_LN,
    SAC_LN_STDIN,
    SAC_TANH,
    Run,
    features_ckpt,
)
from learning_plots import plot
from learning_results import collect_results, frames_done, unavailable
from learning_tables import agreement, mean_at, table, tables, window_mean
from learning_targets import at_least, targets
from learning_variants import (
    RECIPE_FIGURE,
    early_gap_lines,
    extra_seed_lines,
    input_lines,
    more_seed_target_lines,
    recipe_ablation_lines,
    recipe_ablation_names,
    speed_settings_lines,
)


def _features_note() -> list[str]:
    """The learned features' reward fit (R^2) as pretrain_features.py measured it, per family."""
    lines = []
    for family in ("reacher", "reacher_large"):
        ckpt = features_ckpt(family)
        if not ckpt.is_file():
            continue
        try:
            import torch

            metrics = torch.load(ckpt, weights_only=True).get("metrics") or {}  # never unpickle
        except Exception:  # the note is optional; a checkpoint it cannot read is reported elsewhere
            continue
        lines.append(
            f"Learned reacher features `{family}` (D = {FEATURE_DIM[family]}, seed 0): reward R^2"
            f" {metrics.get('seen_r2', float('nan')):.3f} on held-out episodes of the train goals,"
            f" {metrics.get('unseen_r2', float('nan')):.3f} on unseen goals (zero-shot w(g));"
            " on the agents' own transitions: `reward_fit.md`."
        )
    return lines


# each Meta-World ACSF against the SAC that reads the same inputs
MW_PAIRS = (
    (MW_ACSF_DEFAULT, MW_SAC_LN),
    (MW_ACSF_ONLINE, MW_SAC_LN),
    (MW_ACSF_RESIDUAL, MW_SAC_LN),
    (MW_ACSF_RESIDUAL_STDIN, MW_SAC_LN_STDIN),
)


def mw_targets(results) -> list[str]:
    """Fig. 7's target: learned-feature ACSF >= SAC (same layer norm, same inputs) on both
    tasks, 2 seeds, 100k."""
    lines = [
        "Targets against SAC with the same layer norm and inputs (at least 2 seeds at 100k,",
        "success per task):",
        "",
    ]
    for acsf, sac in ((a.name, b.name) for a, b in MW_PAIRS):
        cells, verdicts = [], []
        for task in MW_SPLITS:
            (a, na), (b, nb) = (mean_at(results, n, 100_000, task) for n in (acsf, sac))
            if a is None or b is None or min(na, nb) < 2:
                verdicts.append(None)
                cells.append(f"{task} n={na} vs n={nb}")
                continue
            verdicts.append(at_least(a, b))
            cells.append(f"{task} {a:.2f} (n={na}) vs {b:.2f} (n={nb})")
        verdict = (
            "not measured yet" if None in verdicts else "met" if all(verdicts) else "**missed**"
        )
        lines.append(f"- `{acsf}` >= `{sac}` on both tasks: {verdict} ({'; '.join(cells)}).")
    # not a target: 5 episodes per task move a seed's success at 100k in steps of 0.2
    lines += [
        "",
        "Success averaged over the evaluations from 60k to 100k frames (25 episodes per",
        "task and seed; a less noisy reading beside the targets, not one of them):",
        "",
    ]
    acsfs, sacs = (dict.fromkeys(pair[i].name for pair in MW_PAIRS) for i in (0, 1))
    for name in (*acsfs, *sacs):
        cells = []
        for task in MW_SPLITS:
            mean, n = window_mean(results, name, 60_000, 100_000, task)
            cells.append(f"{task} –" if mean is None else f"{task} {mean:.2f} (n={n})")
        lines.append(f"- `{name}`: {'; '.join(cells)}.")
    return [*lines, ""]


def write_report(plan_runs: list[Run], notes: list[str]) -> Path:
    results = collect_results()
    results_dir = learning_plan.RESULTS  # read now: --dry-run moves it
    results_dir.mkdir(parents=True, exist_ok=True)
    main_names = [ACSF.name, SAC.name, ACSF_LEARNED.name, SAC_TANH.name]
    ablation_names = [ACSF.name, *(m.name for m in ABLATIONS)]
    mw_names = [
        *(m.name for m in MW_METHODS),
        MW_SAC_TANH.name,
        MW_ACSF_DEFAULT.name,
        MW_ACSF_NOISY.name,
        MW_ACSF_ONLINE.name,
        MW_ACSF_RESIDUAL.name,
        MW_SAC_LN.name,
        MW_ACSF_RESIDUAL_STDIN.name,
        MW_SAC_LN_STDIN.name,
    ]
    default_names = [
        ACSF_DEFAULT.name,
        SAC_LN.name,
        SAC.name,
        ACSF_LEARNED_DEFAULT.name,
        ACSF_LEARNED_ONLINE.name,
        ACSF_LEARNED_RESIDUAL.name,
        ACSF_LEARNED_SMALL.name,
        ACSF_RELABEL.name,
        ACSF_RELABEL_SPACE.name,
        ACSF.name,
    ]
    metric_ablation_names = [
        ACSF_DEFAULT.name,
        *(m.name for m in METRIC_ABLATIONS),
        "acsf_q_separate",
    ]
    reached = sorted(
        {f for seeds in results.values() for rows in seeds.values() for (f, _) in rows}
    )
    # a smoke test's budget is not among REPORT_FRAMES: show its last frame count then
    report_frames = [f for f in REPORT_FRAMES if f in reached] or reached[-1:]
    figures = {
        "default": plot(
            results,
            default_names,
            results_dir / "learning_reacher_default.png",
            "Multi-goal reacher: the critic trained in the actor's metric, raw inputs",
        ),
        "recipe_default": plot(
            results,
            [m.name for m in RECIPE_FIGURE],
            results_dir / "learning_reacher_recipe_default.png",
            "Multi-goal reacher: the recipe default",
        ),
        "recipe_ablation": plot(
            results,
            recipe_ablation_names(results),
            results_dir / "learning_reacher_recipe_ablation.png",
            "Multi-goal reacher: one change of the recipe default each",
        ),
        "metric_ablation": plot(
            results,
            metric_ablation_names,
            results_dir / "learning_reacher_metric_ablation.png",
            "Psi loss x feature scaling x layer norm",
        ),
        "main": plot(
            results, main_names, results_dir / "learning_reacher.png", "Multi-goal reacher"
        ),
        "ablation": plot(
            results,
            ablation_names,
            results_dir / "learning_reacher_ablation.png",
            "Twin rule x entropy placement",
        ),
        "metaworld": plot(
            results,
            mw_names,
            results_dir / "learning_metaworld.png",
            "Meta-World reach + door-close",
            MW_SPLITS,
        ),
    }
    lines = [
        "# Learning benchmark",
        "",
        "Written by `benchmarks/learning.py` (do not edit by hand: rerun it, `--report-only` to only",
        "rewrite this page). Every run is `recipes/multigoal_reacher.py` with its default config",
        "(hidden 256x256, batch 256, lr 3e-4, UTD 0.5, 2000 random frames, `threads=1`) unless",
        "the method says otherwise; evaluation is one deterministic episode per goal, 100 steps, on",
        "the fixed train goals and the fixed held-out goals (`REACHER_TRAIN_GOALS` / `REACHER_TEST_GOALS`).",
        "Cells are mean ± std over seeds (sample std; a single seed shows its value), n = number of seeds.",
        "",
        "Methods of the paper's critic (`loss=paper`: eq. 12's per-feature loss, no layer norm,",
        "the recipe default until 2026-12-15): `acsf_handcrafted` = ACSF with the hand-crafted",
        "features of eq. 8 (twin rule `feature_mean`, entropy in a separate `psi_H` component);",
        "`sac` = TorchRL's `SACLoss` on the true reward with the goal in the input (same sizes",
        "and activations: ReLU in actor and critic, as psi; no layer norm);",
        "`sac_tanh_critic` = the same with Tanh in Q (TorchRL `MLP`'s default), how `sac` ran",
        "before 2026-12-15, while psi had ReLU: kept to show what the critic's activation changes;",
        "`acsf_learned` = ACSF with phi / w pretrained by `recipes/pretrain_features.py` (joint, eq. 11);",
        "`acsf_<twin>_<entropy>` = the ablation of the twin rule and the entropy placement.",
        "The new default's methods are described in their own section below.",
        "Goals: 8 train goals on rings of radius 0.10 and 0.18, 12 held-out goals between, beyond",
        "and inside them; an episode succeeds when the finger stays within 0.05 of the goal over",
        "its last 10 steps.",
        *_features_note(),
        "",
        "## Status",
        "",
    ]
    lines += _status_lines(plan_runs) + notes + [""]
    lines += [
        "## The critic trained in the actor's metric",
        "",
        "`acsf_metric_ln` = the critic trained in the actor's metric:",
        '`SFSACLoss(psi_loss="task_metric")`',
        "(psi's error weighed as Q weighs it, on the batch's own task and over the task",
        "distribution), `twin_rule=q`, LayerNorm in psi's hidden layers, on eq. 8's raw",
        "features and raw network inputs (the recipe default until 2026-12-21; the default",
        "since also standardises the inputs, since 2026-12-23 starts psi at the successor",
        "features of resting on the goal, and since 2026-12-24 relabels goals with reached ones",
        '(HER) and trains psi on its own task\'s Q error: the section "What the networks read"',
        "below);",
        "`sac_ln` = SAC with the same LayerNorm in Q (the fair baseline for it); `sac` = SAC",
        "without; `acsf_learned_large_metric_ln` = the default on learned features (phi / w",
        "pretrained on 50 episodes per train goal, 10000 steps, D = 8);",
        "`acsf_learned_large_online_metric_ln` = the same with phi kept regressing on the",
        "replay's rewards during RL (`features_online=true`, w fixed);",
        "`acsf_learned_large_residual_metric_ln` = the same frozen, with the reward's residual",
        "`r - phi . w(g)` as one more feature of weight 1 (`features_residual=true`);",
        "`acsf_learned_metric_ln`",
        "= the same on the small pretraining the paper-critic runs used (20 episodes, 5000 steps,",
        "D = 4), whose `phi . w` the actor exploits (see the note on learned features below);",
        "`acsf_metric_ln_relabel` = the default with half of each batch relabelled with another",
        "train goal (`replay_buffer.relabel_goals=0.5`, `GoalRelabel`: exact for SF, whose phi",
        "does not depend on the goal; SAC's stored reward would be wrong for the new goal);",
        "`acsf_metric_ln_relabel_space` = the same with goals drawn over the whole reachable",
        "annulus (`replay_buffer.relabel_from=goal_space`): goals no episode trained on, the",
        "held-out goals' region included, so its held-out column is not held out from training;",
        "`acsf_handcrafted` = the paper's critic (`loss=paper`).",
        "",
    ]
    if figures["default"]:
        lines += ["![metric critic learning curves](learning_reacher_default.png)", ""]
    for sac in (SAC_LN.name, SAC.name):
        lines += [f"Targets against `{sac}`:", ""]
        learned = (ACSF_LEARNED_DEFAULT.name, ACSF_LEARNED_ONLINE.name, ACSF_LEARNED_RESIDUAL.name)
        lines += [*targets(results, ACSF_DEFAULT.name, sac, learned), ""]
    lines += tables(results, default_names, report_frames)
    lines += [
        "### What each part contributes (hand-crafted features, one change from the default each)",
        "",
        "`acsf_metric_ln_std` = features standardised (`FeatureStandardizer`: eq. 8's constant",
        "feature dropped, its successor in closed form, the others standardised on random",
        "transitions); `acsf_metric_ln_dropc` = only the constant feature dropped;",
        "`acsf_qloss_ln` = own-task Q loss only (`psi_loss=q`); `acsf_perfeature_ln` = eq. 12's",
        "per-feature loss; `acsf_metric` = no layer norm; `acsf_metric_ln_clip` = the default",
        "with the gradient norm clipped to 1 (`optim.max_grad_norm=1.0`); `acsf_metric_ln_tau` =",
        "the default with a 4x faster critic target (`optim.tau=0.02`); `acsf_metric_ln_dropc_tau`",
        "= both of the last two; `acsf_metric_ln_hown` = the default with psi_H regressed on its",
        "own (`loss.entropy_loss=own`); `acsf_q_separate` =",
        "none of the three (eq. 12, raw features, no layer norm; same twin rule).",
        "",
    ]
    if figures["metric_ablation"]:
        lines += ["![ablation learning curves](learning_reacher_metric_ablation.png)", ""]
    lines += tables(results, metric_ablation_names, report_frames)
    lines += speed_settings_lines(results, [f for f in report_frames if f <= 30_000])
    recipe_figure = figures["recipe_default"]
    lines += input_lines(results, report_frames, recipe_figure and recipe_figure.name)
    ablation_figure = figures["recipe_ablation"]
    lines += recipe_ablation_lines(results, report_frames, ablation_figure and ablation_figure.name)
    lines += early_gap_lines(results)
    lines += extra_seed_lines(results)
    lines += more_seed_target_lines(results)
    lines += ["## Multi-goal reacher: the paper's critic (ACSF) vs SAC", ""]
    if figures["main"]:
        lines += ["![reacher learning curves](learning_reacher.png)", ""]
    lines += tables(results, main_names, report_frames)
    lines += ["## Twin rule x entropy placement (hand-crafted features)", ""]
    if figures["ablation"]:
        lines += ["![ablation learning curves](learning_reacher_ablation.png)", ""]
    lines += tables(results, ablation_names, report_frames)
    lines += [
        "## Meta-World reach-v3 + door-close-v3 (jointly)",
        "",
        "`recipes/metaworld_multitask.py` (150-step episodes, task one-hot in the goal); evaluation:",
        "5 seeded episodes per task, success = solved at any step (Meta-World's convention).",
        "`mw_acsf_learned` = ACSF on phi / w pretrained on Meta-World expert / random data (D = 16);",
        "`mw_acsf_reward` = ACSF with phi = r, w = 1 (D = 1, a sanity baseline of the ACSF code path);",
        "`mw_sac` = goal-conditioned SAC (ReLU); `mw_sac_tanh_critic` = the same with Tanh in Q;",
        "`mw_acsf_learned_metric_ln` = the recipe default's critic on the learned features",
        "(`metaworld_large`: 4 goals per task); `mw_acsf_noisy_metric_ln` = the same on",
        "`metaworld_noisy` (40 goals, noisier and longer episodes: `reward_fit.md`);",
        "`mw_acsf_online_metric_ln` = the default's critic on `metaworld_large` with phi kept",
        "regressing on the replay's rewards during RL (`features_online=true`, w fixed);",
        "`mw_acsf_residual_metric_ln` = the same pretraining frozen, with the reward's residual",
        "`r - phi . w(g)` as one more feature of weight 1 (`features_residual=true`);",
        "`mw_sac_ln` = SAC with the same LayerNorm in Q;",
        "`mw_acsf_residual_metric_ln_stdin` / `mw_sac_ln_stdin` = the residual-feature ACSF and",
        "`mw_sac_ln` with every input of actor and critic standardised (`network.standardize_inputs`,",
        "the reacher default's inputs; eq. 8's constant feature does not exist here).",
        "",
    ]
    if figures["metaworld"]:
        lines += ["![Meta-World learning curves](learning_metaworld.png)", ""]
    lines += tables(results, mw_names, report_frames, MW_SPLITS) or [
        "Not run yet (see Status).",
        "",
    ]
    lines += mw_targets(results)
    # at the first budget and at the (30k, 100k), where logs of the runs exist
    for diag_frames in [f for f in report_frames if f in (30_000, 100_000)]:
        # the recipe's pair (what users run), the pairs before it and a Q-aligned head
        recipe = [
            RECIPE_DEFAULT,
            RECIPE_SAC,
            RECIPE_RAW,
            LN_DEFAULT,
            LN_SAC,
            ACSF_STDIN_GOAL_BASE,
            SAC_LN_STDIN,
            ACSF_QHEAD_POSES,
        ]
        recipe = [m.name for m in recipe]
        values = critic_values([*main_names, *ablation_names[1:], *recipe], diag_frames)
        diag = critic_diagnostics(values)
        if not diag:
            continue
        lines += [
            f"## Critic diagnostics (last 2k frames before {diag_frames / 1000:g}k)",
            "",
            "Mean over seeds of what the critic believes, from the training logs (kept in",
            "`benchmarks/runs/*/*/logs/*/scalars/train/`; runs trained on an earlier machine",
            "have none). All rewards are `<= 0`, so the true soft Q is at most",
            "`alpha H / (1 - gamma)` (gamma 0.99); a value estimate well above that bound is",
            "overestimation.",
            "",
            *diag,
            "",
            *overestimation_note(values),
        ]
    lines += ["## The paper's claims vs ours", ""]
    # against SAC as it runs now (ReLU critic, as psi) and as it ran before (Tanh critic)
    for sac in (SAC.name, SAC_TANH.name):
        pair = (ACSF.name, sac)
        common = [f for f in report_frames if len(table(results, list(pair), f)) == 4]
        for split, claim in (
            ("train", "ACSF matches SAC on the train goals (Fig. 6a)"),
            ("test", "ACSF beats SAC on the held-out goals (Fig. 6b)"),
        ):
            head = f"- {claim}, against `{sac}`:"
            lines.append(head + ("" if common else " not measured yet."))
            for frames in common:
                wants = "equal" if split == "train" else "better"
                lines += agreement(results, frames, split, wants=wants, names=pair)
    for acsf, sac in (
        (MW_ACSF.name, MW_SAC.name),
        (MW_ACSF.name, MW_SAC_TANH.name),
        (MW_ACSF_DEFAULT.name, MW_SAC_LN.name),
        (MW_ACSF_NOISY.name, MW_SAC_LN.name),
        *((a.name, b.name) for a, b in MW_PAIRS[1:]),
    ):
        pair = (acsf, sac)
        common = [f for f in report_frames if len(table(results, list(pair), f, MW_SPLITS)) == 4]
        lines.append(
            f"- Meta-World: ACSF (learned features, `{acsf}`) on par with SAC (Fig. 7c, tasks "
            f"jointly), against `{sac}`:" + ("" if common else " not measured yet.")
        )
        for frames in common:
            for split in MW_SPLITS:
                lines += agreement(results, frames, split, wants="equal", names=pair)
    lines += [
        "",
        "Why they may differ, claim by claim: [our numbers beside the paper's](../paper.md)."
        " Caveats: few seeds (see n); one deterministic evaluation episode per goal; a"
        " difference smaller than the spread over seeds is not evidence either way.",
    ]
    out = results_dir / "learning.md"
    out.write_text("\n".join(lines) + "\n")
    return out


def _fresh_walls(frames: int) -> dict[str, list[float]]:
    """Per method, the wall seconds of its fresh (not resumed) finished runs of ``frames``."""
    timings = learning_plan.RUNS / "timings.csv"
    walls: dict[str, list[float]] = {}
    if timings.is_file():
        with timings.open() as f:
            for r in csv.DictReader(f):
                if r["done"] == "True" and r["resumed"] == "False" and r["frames"] == str(frames):
                    walls.setdefault(r["method"], []).append(float(r["wall_s"]))
    return walls


def _status_lines(plan_runs: list[Run]) -> list[str]:
    """A table of the plan in run order: per method and budget, the seeds done and to do."""
    stages: dict[tuple[str, int], dict[str, list[str]]] = {}
    for run in plan_runs:
        entry = stages.setdefault(
            (run.method.name, run.frames), {"done": [], "todo": [], "why": []}
        )
        reached = frames_done(run)
        if reached >= run.frames:
            entry["done"].append(str(run.seed))
            continue
        entry["todo"].append(str(run.seed) + (f" ({reached / 1000:g}k so far)" if reached else ""))
        why = unavailable(run)
        if why and why not in entry["why"]:
            entry["why"].append(why)
    lines = [
        "| method | budget (frames) | seeds done | seeds to do | note |",
        "|---|---|---|---|---|",
    ]
    for (name, frames), e in stages.items():
        lines.append(
            f"| {name} | {frames / 1000:g}k | {', '.join(e['done']) or '–'} | "
            f"{', '.join(e['todo']) or '–'} | {'; '.join(e['why'])} |"
        )
    walls = [w for per_method in _fresh_walls(30_000).values() for w in per_method]
    lines.append("")
    if walls:
        lines.append(
            f"- Wall time of a fresh 30k-frame run on this machine (2 cores shared with other jobs): "
            f"median {statistics.median(walls) / 60:.1f} min over {len(walls)} runs."
        )
    lines.append(
        "- Resume: `python benchmarks/learning.py` (runs the rows above top to bottom, skips what"
        " is done, resumes what has a checkpoint; a larger budget extends the same run)."
    )
    return lines
