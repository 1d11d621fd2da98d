"""Sections of ``learning.md`` on variants of the recipe default, in both agents, each against
the default rows it changes one thing of: the speed settings (issue 17) and what the networks
read (issue 13). Each section appears once one of its runs exists."""

from __future__ import annotations

from learning_plan import (
    ACSF_BATCHED,
    ACSF_CENTRED_POSES,
    ACSF_DEFAULT,
    ACSF_FASTLOOP,
    ACSF_FUSED,
    ACSF_HER_POSES,
    ACSF_LEARNED_DEFAULT,
    ACSF_LEARNED_HER_QLOSS_POSES,
    ACSF_LEARNED_ONLINE_HER_QLOSS_POSES,
    ACSF_LEARNED_ONLINE_STDIN,
    ACSF_LEARNED_ONLINE_STDIN_POSES,
    ACSF_LEARNED_STDIN,
    ACSF_LEARNED_STDIN_POSES,
    ACSF_QHEAD_POSES,
    ACSF_STDIN_GOAL_BASE,
    ACSF_STDIN_GOAL_BASE_POSES,
    ACSF_STDIN_GOAL_BASE_TAU,
    INPUT_VARIANTS,
    LN_DEFAULT,
    LN_SAC,
    RECIPE_ABLATIONS,
    RECIPE_DEFAULT,
    RECIPE_LEARNED,
    RECIPE_RAW,
    RECIPE_SAC,
    RECIPE_SCREENS,
    SAC_HER_NO_LN_POSES,
    SAC_LN,
    SAC_LN_BATCHED,
    SAC_LN_FASTLOOP,
    SAC_LN_FUSED,
    SAC_LN_STDIN,
    SAC_LN_STDIN_POSES,
    SAC_LN_STDIN_TAU,
)
from learning_tables import mean_at, tables
from learning_targets import MORE_SEEDS, TARGET_SEEDS, gap_in_se, targets


def speed_settings_lines(results, report_frames: list[int]) -> list[str]:
    """The section on the speed settings' learning per frame (issue 17), once a run exists."""
    speed = {
        ACSF_DEFAULT: (ACSF_BATCHED, ACSF_FUSED, ACSF_FASTLOOP),
        SAC_LN: (SAC_LN_BATCHED, SAC_LN_FUSED, SAC_LN_FASTLOOP),
    }
    if not any(results.get(m.name) for ms in speed.values() for m in ms):
        return []
    names = [m.name for one_env, ms in speed.items() for m in (one_env, *ms)]
    lines = [
        "## The speed settings: learning per frame (issue 17)",
        "",
        "`acsf_metric_ln_envs8` / `sac_ln_envs8` = the default ACSF / `sac_ln` with 8 training",
        "envs stepped as one batch (`env.num_envs=8`, `throughput.md`'s fast path): the same",
        "frames and updates per frame, 8 episodes at a time; `acsf_metric_ln_fused` /",
        "`sac_ln_fused` = the same one-env runs with torch's fused Adam (`optim.fused=true`, the",
        "recipe's default; every other row of this page ran the per-parameter Adam). Same seeds",
        "as the one-env rows they sit under; a fused Adam rounds differently, so its runs drift",
        "apart from theirs within noise, not bit for bit. `acsf_metric_ln_fastloop` /",
        "`sac_ln_fastloop` = the fused rows' settings run by the loop with replay batches drawn",
        "64 updates at a time and the actor's actions drawn directly (`sample_batches`,",
        "`SamplingPolicy`): the same distributions, the samples in another order. Their speed:",
        "`throughput.md`.",
        "",
    ]
    return lines + tables(results, names, report_frames)


#: the curves of the recipe default's figure: it, its SAC, the default before it, learned features
RECIPE_FIGURE = (RECIPE_DEFAULT, RECIPE_SAC, RECIPE_RAW, ACSF_LEARNED_ONLINE_HER_QLOSS_POSES)


def _block(results, title: str, acsf: str, sac: str, learned: tuple[str, ...] = ()) -> list[str]:
    """``title`` over the targets of ``acsf`` against ``sac`` (:func:`targets`)."""
    return [title, "", *targets(results, acsf, sac, learned), ""]


def input_lines(results, report_frames: list[int], figure: str | None = None) -> list[str]:
    """The section on what actor and critic read (``InputMLP``), once a run exists; ``figure``
    (a PNG beside the page, of :data:`RECIPE_FIGURE`) shown under its targets."""
    learned = (ACSF_LEARNED_DEFAULT, ACSF_LEARNED_STDIN, ACSF_LEARNED_ONLINE_STDIN)
    learned_poses = (ACSF_LEARNED_STDIN_POSES, ACSF_LEARNED_ONLINE_STDIN_POSES)
    learned += learned_poses
    if not any(results.get(m.name) for m in (*INPUT_VARIANTS, *learned[1:])):
        return []
    lines = [
        "## What the networks read (both agents)",
        "",
        "The default ACSF / `sac_ln` with the actor and the critic (psi or Q) of both agents",
        "reading more than `(observation, [action], goal)`: `_offset` = also the goal relative",
        "to the finger (`network.goal_offset=true`); `_stdin` = every input standardised",
        "entry by entry with fixed statistics of 2000 random transitions",
        "(`network.standardize_inputs=true`: the finger and goal positions vary by ~0.1,",
        "the velocities by ~2); `acsf_metric_ln_stdin_dropc` = `_stdin` with eq. 8's constant",
        "feature's successor in closed form (`feature_scaling.method=drop_constant`): the recipe",
        "default from 2026-12-21 to 2026-12-23, with `sac_ln_stdin` its baseline; `_tau`",
        "= that with a 4x faster critic target (`optim.tau=0.02`), in both agents; `_hown`",
        "= the default ACSF with psi_H regressed in a term of its own (`loss.entropy_loss=own`);",
        "`_hown_tau` = both (the lag and the drift that `critic_accuracy.md` measures, at once);",
        "`_relabel` = the default ACSF with a quarter of each batch given a goal drawn over the",
        "goal space, the held-out goals' region included (`replay_buffer.relabel_goals=0.25`,",
        "`replay_buffer.relabel_from=goal_space`; exact for successor features: phi does not",
        "read the goal);",
        "`_state_base` / `_goal_base` = the default ACSF with psi on a baseline, psi's MLP",
        "learning `psi - phi'(x) / (1 - gamma)` (`network.psi_baseline=state` / `goal`,",
        "`SuccessorBaseline`): `x` the current state, or the finger at the goal;",
        "`acsf_metric_ln_stdin_goal_base` = the goal's baseline with eq. 8's constant feature's",
        "successor learned from its exact value (`feature_scaling.method=none`): the recipe",
        "default from 2026-12-23 to 2026-12-24; `acsf_metric_ln_stdin_goal_base_tau` = it with the 4x",
        "faster target, `sac_ln_stdin_tau` its SAC; `_relabel_train` = it with a quarter of each",
        "batch relabelled with another train goal (`replay_buffer.relabel_goals=0.25`, no goal",
        "beyond the train goals; SAC has no counterpart: its stored rewards are its goal's);",
        "`acsf_learned_large_metric_ln_stdin` = `acsf_learned_large_metric_ln` (learned phi / w,",
        "D = 8, nothing constant to drop) with standardised inputs, `_online` the same with phi",
        "regressed on the replay's rewards during RL (w fixed); `_poses3` = a row evaluated from",
        "3 start poses per goal at every evaluation (`eval.episodes_per_goal=3`: the first pose",
        "is the one-pose row's, the training is the same, its losses bit for bit);",
        f"`{ACSF_QHEAD_POSES.name}` = the default (3 poses) with psi's MLP outputs read in the",
        "goal's Q frame (`network.psi_head=q_aligned`, `QAlignedHead`: `Q = ||w|| o_1`);",
        f"`{ACSF_CENTRED_POSES.name}` = the default (3 poses) with psi's MLP outputs read as",
        "eq. 8's successor features of the finger's offset from the goal",
        "(`network.psi_head=goal_centred`, `GoalCentredHead`: `Q = -o_q + psi_H`);",
        f"`{ACSF_HER_POSES.name}` / `{LN_SAC.name}` = the default pair (3 poses) with",
        "half of each batch relabelled with a position the finger reached later in the same",
        "episode (`replay_buffer.relabel_goals=0.5`, `replay_buffer.relabel_from=future`:",
        "Hindsight Experience Replay, TorchRL's `HERReplayBuffer`, the reward recomputed for",
        "the new goal, so SAC relabels too);",
        f"`{LN_DEFAULT.name}` = that ACSF with psi trained on its own task's Q error",
        "alone (`loss.psi_loss=q`, no `e^T M e`): the recipe default from 2026-12-24 to stage 31,",
        f"with `{LN_SAC.name}` its SAC; `{ACSF_LEARNED_ONLINE_HER_QLOSS_POSES.name}` = the",
        "learned-feature row with phi regressed online (`_online`) on that default's HER and psi",
        f"loss, `{ACSF_LEARNED_HER_QLOSS_POSES.name}` the same with the pretrained phi kept",
        f"fixed; `{RECIPE_RAW.name}` / `{RECIPE_SAC.name}` = that pair without LayerNorm in",
        "the critic (`network.layer_norm=false`, psi's or Q's hidden layers): the recipe default",
        "from stage 31 (it learned faster than with LayerNorm, section below) to stage 34;",
        f"`{RECIPE_DEFAULT.name}` = that ACSF with eq. 8's features times one factor and `w`",
        "divided by it, so that the train goals' mean `||w'||_1` is 0.2",
        "(`feature_scaling.weight_l1=auto`, exact: `phi' . w' = r`): the recipe default since",
        "stage 35, with the same SAC (why and its screens: the stage 33 and 34 sections);",
        f"`{RECIPE_LEARNED[0].name}` / `{RECIPE_LEARNED[1].name}` = the two learned-feature",
        f"rows on `{RECIPE_RAW.name}` (phi regressed online / kept fixed, no LayerNorm, raw; auto",
        "leaves a regressed phi raw and rescales a fixed one's `||w||_1` of 0.21 to 0.2).",
        "Held-out success from 10 start poses per goal at 100k: `per_goal.md`.",
        "",
        f"Targets of the recipe default `{RECIPE_DEFAULT.name}` against `{RECIPE_SAC.name}`",
        "(both relabel with HER, the same inputs, neither has LayerNorm; `SE` after a miss: its",
        "gap in standard errors of the difference of the seed means, from the seeds' spread):",
        "",
        *targets(
            results, RECIPE_DEFAULT.name, RECIPE_SAC.name, tuple(m.name for m in RECIPE_LEARNED)
        ),
        "",
    ]
    same = "The same targets of"
    beside = "beside the targets:"
    acsf = RECIPE_RAW.name
    title = f"{same} `{acsf}` (the default from stage 31 to stage 34) against `{RECIPE_SAC.name}`:"
    lines += _block(results, title, acsf, RECIPE_SAC.name, tuple(m.name for m in RECIPE_LEARNED))
    if results.get(RECIPE_DEFAULT.name):  # against SAC with LayerNorm in Q
        acsf, sac = RECIPE_DEFAULT.name, LN_SAC.name
        title = f"`{acsf}` against `{sac}` (SAC with LayerNorm in Q), {beside}"
        lines += _block(results, title, acsf, sac)
    ln_learned = (ACSF_LEARNED_HER_QLOSS_POSES.name, ACSF_LEARNED_ONLINE_HER_QLOSS_POSES.name)
    acsf, sac = LN_DEFAULT.name, LN_SAC.name
    title = f"{same} `{acsf}` (the default until stage 31) against `{sac}` (both with LayerNorm):"
    lines += _block(results, title, acsf, sac, ln_learned)
    if results.get(acsf):  # against SAC without relabelling, not like for like
        sac = SAC_LN_STDIN_POSES.name
        title = f"`{acsf}` against `{sac}` (SAC without relabelling), {beside}"
        lines += _block(results, title, acsf, sac)
    # the default before it (no relabelling), with the learned-feature rows against its SAC
    before, sac = ACSF_STDIN_GOAL_BASE.name, SAC_LN_STDIN.name
    learned_stdin = (ACSF_LEARNED_STDIN.name, ACSF_LEARNED_ONLINE_STDIN.name)
    title = f"{same} `{before}` (the default until 2026-12-24) against `{sac}`:"
    lines += _block(results, title, before, sac, learned_stdin)
    acsf, sac = ACSF_STDIN_GOAL_BASE_POSES.name, SAC_LN_STDIN_POSES.name
    if results.get(acsf):  # the same pair's curves with 3x the evaluation episodes
        title = f"{same} `{acsf}` against `{sac}` (3 poses per goal):"
        lines += _block(results, title, acsf, sac, tuple(m.name for m in learned_poses))
    # the Q-aligned and the goal-centred heads against the same SAC curves
    for head in (ACSF_QHEAD_POSES.name, ACSF_CENTRED_POSES.name):
        if results.get(head):
            lines += _block(results, f"{same} `{head}` against `{sac}`:", head, sac)
    if results.get(ACSF_HER_POSES.name):  # relabelled with reached goals, both agents
        her, her_sac = ACSF_HER_POSES.name, LN_SAC.name
        lines += _block(
            results, f"{same} `{her}` against `{her_sac}` (both relabel):", her, her_sac
        )
        title = f"`{her}` against `{sac}` (SAC without relabelling), {beside}"
        lines += _block(results, title, her, sac)
    if results.get(SAC_LN_STDIN_TAU.name):  # the strongest SAC measured: its faster target
        tau_sac = SAC_LN_STDIN_TAU.name
        for acsf in (ACSF_STDIN_GOAL_BASE.name, ACSF_STDIN_GOAL_BASE_TAU.name):
            lines += _block(results, f"`{acsf}` against `{tau_sac}`, {beside}", acsf, tau_sac)
    lines += [f"![recipe default learning curves]({figure})", ""] if figure else []
    recipe = (RECIPE_DEFAULT, RECIPE_SAC, RECIPE_RAW, *RECIPE_LEARNED)
    names = [m.name for m in (ACSF_DEFAULT, SAC_LN, *INPUT_VARIANTS, *learned, *recipe)]
    return lines + tables(results, names, report_frames)


def recipe_ablation_names(results) -> list[str]:
    """The default before stage 31, its SAC and one change of it each; none before a run."""
    if not any(results.get(m.name) for m in RECIPE_ABLATIONS):
        return []
    methods = (LN_DEFAULT, LN_SAC, ACSF_HER_POSES, *RECIPE_ABLATIONS, SAC_HER_NO_LN_POSES)
    return [m.name for m in methods]


def recipe_ablation_lines(
    results, report_frames: list[int], figure: str | None = None
) -> list[str]:
    """The section on what each part of the default before stage 31 contributes, once a run
    exists."""
    if not (names := recipe_ablation_names(results)):
        return []
    perfeature, no_her, no_ln, no_base, std = (m.name for m in RECIPE_ABLATIONS)
    lines = [
        "### What each part of the recipe default contributes (one change each)",
        "",
        f"Each row is `{LN_DEFAULT.name}` (the default until stage 31) with one setting changed",
        f"(seed 0 unless n says more; `{LN_SAC.name}` for reference): `{ACSF_HER_POSES.name}` =",
        "psi trained in the task metric (`loss.psi_loss=task_metric`, own task plus `e^T M e`,",
        "3 seeds);",
        f"`{perfeature}` = the paper's per-feature loss (eq. 12, `loss.psi_loss=per_feature`);",
        f"`{no_her}` = no goal relabelling (`replay_buffer.relabel_goals=0`);",
        f"`{no_ln}` = no LayerNorm in psi (`network.layer_norm=false`), `{SAC_HER_NO_LN_POSES.name}`",
        "its SAC (none in Q either): the recipe default from stage 31 to stage 34;",
        f"`{no_base}` = psi's MLP alone, not on the goal's baseline (`network.psi_baseline=none`);",
        f"`{std}` = features standardised (`feature_scaling.method=standardize`).",
        "",
    ]
    lines += [f"![recipe default ablation learning curves]({figure})", ""] if figure else []
    return lines + tables(results, names, report_frames)


EARLY_FRAMES = [5_000, 10_000, 15_000, 20_000, 30_000, 40_000]
#: stage 34's evaluations: every one its extra seeds reach
EXTRA_SEED_FRAMES = list(range(5_000, 30_001, 5_000))


def early_gap_lines(results) -> list[str]:
    """The section on the recipe default's early held-out gap (stage 33), once a screen ran."""
    if not any(results.get(m.name) for m in RECIPE_SCREENS):
        return []
    hown, std, wl1 = (m.name for m in RECIPE_SCREENS)
    default, sac, online = RECIPE_RAW.name, RECIPE_SAC.name, RECIPE_LEARNED[0].name
    lines = [
        "### The default's early held-out gap (stage 33)",
        "",
        f"`{default}` trails `{sac}` on held-out goals at 10k frames. Its critic's",
        "`Q = psi[:D] . w(g) + psi_H` reads D + 1 outputs; under Adam each output's last-layer",
        "weights move by about the learning rate per update whatever the size of their",
        "gradient, so `Q` moves about `1 + ||w(g)||_1` times as far per update as SAC's",
        "single-output Q: eq. 8's `w = (-||g||^2, 2g, -1)` has `||w||_1` 1.35 on average over",
        "the train goals (the learned `reacher_large` features' `w`: 0.21, and their row",
        f"`{online}` led SAC at 10k). Each screen is the default with one change (20k, 3",
        f"seeds): `{hown}` = psi_H regressed on its own (`loss.entropy_loss=own`);",
        f"`{std}` = features standardised (`feature_scaling.method=standardize`: `||w'||_1`",
        f"0.06, so psi_H gets nearly all of Q's updates; seed 0 on to 100k); `{wl1}` = eq. 8's",
        "features times one factor, `w` divided by it, to `||w'||_1` = 0.2, as the learned",
        "features (`feature_scaling.weight_l1=0.2`, the constant feature kept; on to 100k):",
        "the recipe default since stage 35 (`weight_l1=auto`), its targets at the top.",
        "",
    ]
    for name in (hown, std):
        if results.get(name):
            lines += _block(results, f"Targets of `{name}` against `{sac}`:", name, sac)
    return lines + tables(results, [default, sac, online, hown, std, wl1], EARLY_FRAMES)


def extra_seed_lines(results) -> list[str]:
    """The section on seeds 3-4 of the default, the rescaling and their SAC to 30k (stage 34),
    once one ran: each evaluation's gap on all seeds (the targets above read seeds 0-2)."""
    default, sac, wl1 = RECIPE_RAW.name, RECIPE_SAC.name, RECIPE_SCREENS[2].name
    if not any(s > max(TARGET_SEEDS) for n in (default, sac, wl1) for s in results.get(n, {})):
        return []
    lines = [
        "### More seeds to 30k (stage 34)",
        "",
        f"On 3 seeds the gaps of `{default}` and `{wl1}` to `{sac}` from 10k to 30k are",
        "within 1.8 standard errors: seeds 3 and 4 of all three, to 30k (from 35k all three",
        "hold 1.00 on seeds 0-2), tell a gap from noise (the Status table says which ran).",
        "Each evaluation on every seed run (n in the tables; the targets above read seeds 0-2):",
        "",
    ]
    for name in (default, wl1):
        cells, below = [], []
        for f in EXTRA_SEED_FRAMES[1:]:  # the targets' evaluations start at 10k
            (a, na), (b, nb) = mean_at(results, name, f, "test"), mean_at(results, sac, f, "test")
            if a is None or b is None:
                continue
            gap = gap_in_se(results, name, sac, f)
            cells.append(
                f"{f // 1000}k {a:.2f} (n={na}) vs {b:.2f} (n={nb})"
                + ("" if gap is None else f", {gap:+.1f} SE")
            )
            below += [f"{f // 1000}k"] if a < b else []
        if not cells:
            continue
        verdict = f"below at {', '.join(below)}" if below else "at or above at every one"
        lines.append(
            f"- `{name}` against `{sac}`, held-out: " + "; ".join(cells) + f" ({verdict})."
        )
    return [*lines, "", *tables(results, [default, sac, wl1], EXTRA_SEED_FRAMES)]


def more_seed_target_lines(results) -> list[str]:
    """The default's targets read again on :data:`MORE_SEEDS` (stage 35: seeds 3-4 of it and
    its SAC on to 100k), once one of those runs passed 30k; not judged until every seed of
    both reached 100k. The targets at the top stay on the issue's 3 seeds."""
    wl1, sac = RECIPE_SCREENS[2].name, RECIPE_SAC.name
    last = {
        (n, s): max((f for f, _ in r), default=0)
        for n in (wl1, sac)
        for s, r in results.get(n, {}).items()
        if s in MORE_SEEDS
    }
    if not any(f > 30_000 for (_, s), f in last.items() if s not in TARGET_SEEDS):
        return []
    lines = [
        f"### The default's targets on seeds {MORE_SEEDS[0]}-{MORE_SEEDS[-1]} (stage 35)",
        "",
        f"Seeds 3 and 4 of `{wl1}` and `{sac}` on from 30k to 100k: the targets above (seeds",
        "0-2, the issue's 3) read again on 5 seeds, the learned-feature rows left out. Not judged",
        "until every one of the 10 runs reached 100k.",
        "",
    ]
    short = sorted(f"`{n}` s{s} ({f // 1000}k)" for (n, s), f in last.items() if f < 100_000)
    missing = [f"`{n}` s{s}" for n in (wl1, sac) for s in MORE_SEEDS if (n, s) not in last]
    if short or missing:
        return [*lines, "Still short of 100k: " + ", ".join([*short, *missing]) + ".", ""]
    return [*lines, *targets(results, wl1, sac, (), seeds=MORE_SEEDS), ""]
