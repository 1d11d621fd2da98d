"""The learning benchmark's runs in order (``learning_plan.py`` defines the methods they run)."""

from __future__ import annotations

from learning_plan import (
    ABLATIONS,
    ACSF,
    ACSF_BATCHED,
    ACSF_DEFAULT,
    ACSF_FASTLOOP,
    ACSF_FUSED,
    ACSF_LEARNED,
    ACSF_LEARNED_DEFAULT,
    ACSF_LEARNED_ONLINE,
    ACSF_LEARNED_ONLINE_STDIN,
    ACSF_LEARNED_ONLINE_STDIN_POSES,
    ACSF_LEARNED_RESIDUAL,
    ACSF_LEARNED_SMALL,
    ACSF_LEARNED_STDIN,
    ACSF_LEARNED_STDIN_POSES,
    ACSF_OFFSET,
    ACSF_RELABEL,
    ACSF_RELABEL_SPACE,
    ACSF_STDIN,
    ACSF_STDIN_DROPC,
    ACSF_STDIN_DROPC_GOAL_BASE,
    ACSF_STDIN_DROPC_HOWN,
    ACSF_STDIN_DROPC_HOWN_TAU,
    ACSF_STDIN_DROPC_RELABEL,
    ACSF_STDIN_DROPC_STATE_BASE,
    ACSF_STDIN_DROPC_TAU,
    ACSF_STDIN_GOAL_BASE,
    ACSF_STDIN_GOAL_BASE_POSES,
    ACSF_STDIN_GOAL_BASE_RELABEL,
    ACSF_STDIN_GOAL_BASE_TAU,
    METRIC_ABLATIONS,
    MW_ACSF,
    MW_ACSF_DEFAULT,
    MW_ACSF_NOISY,
    MW_ACSF_ONLINE,
    MW_ACSF_RESIDUAL,
    MW_ACSF_RESIDUAL_STDIN,
    MW_ACSF_REWARD,
    MW_METHODS,
    MW_SAC,
    MW_SAC_LN,
    MW_SAC_LN_STDIN,
    MW_SAC_TANH,
    SAC,
    SAC_LN,
    SAC_LN_BATCHED,
    SAC_LN_FASTLOOP,
    SAC_LN_FUSED,
    SAC_LN_OFFSET,
    SAC_LN_STDIN,
    SAC_LN_STDIN_POSES,
    SAC_LN_STDIN_TAU,
    SAC_TANH,
    Run,
)


def plan() -> list[Run]:
    """Every run, in the order it runs; a run listed again with more frames extends it."""
    main = [ACSF, SAC, ACSF_LEARNED]
    q_rule = next(m for m in ABLATIONS if m.name == "acsf_q_separate")
    runs: list[Run] = []
    # stage 0: the critic in the actor's metric against SAC with the same layer norm, seeds
    # interleaved; then learned features, then what each part of the new default contributes
    runs += [Run(ACSF_DEFAULT, 0, 100_000), Run(METRIC_ABLATIONS[0], 0, 100_000)]
    runs += [Run(m, seed, 100_000) for seed in (0, 1, 2) for m in (ACSF_DEFAULT, SAC_LN)]
    runs += [Run(ACSF_RELABEL, 0, 100_000), Run(ACSF_LEARNED_SMALL, 0, 100_000)]
    runs += [Run(METRIC_ABLATIONS[1], 0, 100_000)]
    runs += [Run(ACSF_LEARNED_DEFAULT, seed, 100_000) for seed in (0, 1, 2)]
    runs += [Run(m, 0, 100_000) for m in METRIC_ABLATIONS[2:4]]
    # Meta-World (Fig. 7) seed 0, layer norm's ablation, Meta-World on the pretraining that fits
    # reach better and with phi regressed online, gradient clipping's ablation, then seed 1
    runs += [Run(m, 0, 100_000) for m in (MW_ACSF_DEFAULT, MW_SAC_LN, METRIC_ABLATIONS[4])]
    runs += [Run(m, 0, 100_000) for m in (MW_ACSF_NOISY, MW_ACSF_ONLINE, METRIC_ABLATIONS[5])]
    # Meta-World seed 1: phi regressed online first, SAC beside it
    runs += [Run(m, 1, 100_000) for m in (MW_ACSF_ONLINE, MW_SAC_LN)]
    # the residual feature on Meta-World (reach was missed with phi frozen and online), 2 seeds
    runs += [Run(MW_ACSF_RESIDUAL, seed, 100_000) for seed in (0, 1)]
    # the reacher's learned features with the residual and with phi online; Meta-World's frozen s1
    runs += [Run(m, 0, 100_000) for m in (ACSF_LEARNED_RESIDUAL, ACSF_LEARNED_ONLINE)]
    runs += [Run(ACSF_LEARNED_ONLINE, seed, 100_000) for seed in (1, 2)]
    runs += [Run(ACSF_LEARNED_RESIDUAL, seed, 100_000) for seed in (1, 2)]
    runs += [Run(MW_ACSF_DEFAULT, 1, 100_000)]
    # psi's lag behind its bootstrapped target: the default with a faster target
    runs += [Run(m, 0, 100_000) for m in METRIC_ABLATIONS[6:9]]
    runs += [Run(METRIC_ABLATIONS[8], 1, 100_000)]  # psi_H on its own: a second seed
    # stage 1: the paper's comparison at 30k frames, seeds interleaved; the twin rule "q" early:
    # with eq. 8's signed w (-1 on ||mu||^2) the feature-mean rule need not pick the lower twin
    runs += [Run(m, 0, 30_000) for m in main]
    runs += [Run(q_rule, 0, 30_000)]
    for seed in (1, 2):
        runs += [Run(m, seed, 30_000) for m in main]
    runs += [Run(q_rule, seed, 30_000) for seed in (1, 2)]
    # stage 2: Meta-World reach + door-close at the recipe's default budget, one seed
    runs += [Run(m, 0, 30_000) for m in (MW_ACSF, MW_SAC)]
    # stage 3: the rest of twin rule x entropy placement, one seed, same budget
    runs += [Run(m, 0, 30_000) for m in ABLATIONS]
    runs += [Run(MW_ACSF_REWARD, 0, 30_000)]
    # stage 4: the budget (SAC converged on train goals): the main comparison at 100k,
    # 3 seeds, with the q rule's seed 0; then every twin rule x entropy placement at 100k on
    # seed 0 (the same budget); then the q rule's other seeds
    runs += [Run(m, 0, 100_000) for m in (*main, q_rule)]
    runs += [Run(m, seed, 100_000) for seed in (1, 2) for m in main]
    runs += [Run(m, 0, 100_000) for m in ABLATIONS]
    runs += [Run(q_rule, seed, 100_000) for seed in (1, 2)]
    # stage 5: a second ablation seed, then more Meta-World seeds
    runs += [Run(m, 1, 30_000) for m in ABLATIONS]
    runs += [Run(m, 1, 100_000) for m in ABLATIONS]
    runs += [Run(m, seed, 30_000) for seed in (1, 2) for m in MW_METHODS]
    runs += [Run(m, seed, 100_000) for seed in (0, 1, 2) for m in MW_METHODS]
    # stage 6: the Tanh-critic SAC runs (done here before `sac` had ReLU), rerun last elsewhere
    runs += [Run(SAC_TANH, seed, 100_000) for seed in (0, 1, 2)] + [Run(MW_SAC_TANH, 0, 30_000)]
    # stage 7 (issue 17, appended: every run above keeps its place): batched envs' learning per
    # frame, against acsf_metric_ln / sac_ln's seeds at 30k
    runs += [Run(m, seed, 30_000) for seed in (0, 1, 2) for m in (ACSF_BATCHED, SAC_LN_BATCHED)]
    runs += [Run(m, seed, 30_000) for seed in (0, 1, 2) for m in (ACSF_FUSED, SAC_LN_FUSED)]
    runs += [Run(m, seed, 30_000) for seed in (0, 1, 2) for m in (ACSF_FASTLOOP, SAC_LN_FASTLOOP)]
    # stage 8: a third Meta-World seed of the residual feature and of SAC (reach's success at one
    # evaluation is 5 episodes: 2 seeds left the target to the noise)
    runs += [Run(m, 2, 100_000) for m in (MW_ACSF_RESIDUAL, MW_SAC_LN)]
    # stage 9: relabelling over the whole goal space (the held-out critic error), then a second
    # seed of the constant in closed form with the faster target
    runs += [Run(ACSF_RELABEL_SPACE, 0, 100_000), Run(METRIC_ABLATIONS[7], 1, 100_000)]
    runs += [Run(METRIC_ABLATIONS[8], 2, 100_000)]  # psi_H on its own: a third seed
    runs += [Run(ACSF_RELABEL_SPACE, 1, 100_000)]
    # stage 10: a second seed of the constant feature's successor in closed form
    runs += [Run(next(m for m in METRIC_ABLATIONS if m.name == "acsf_metric_ln_dropc"), 1, 100_000)]
    # stage 11: the goal relative to the finger as an input, both agents, seeds interleaved
    runs += [Run(m, seed, 100_000) for seed in (0, 1, 2) for m in (ACSF_OFFSET, SAC_LN_OFFSET)]
    # stage 12: standardised inputs, both agents, seeds interleaved (offset: ACSF s0 lost 0.09)
    runs += [Run(m, seed, 100_000) for seed in (0, 1, 2) for m in (ACSF_STDIN, SAC_LN_STDIN)]
    runs += [Run(ACSF_STDIN_DROPC, seed, 100_000) for seed in (0, 1, 2)]
    runs += [Run(ACSF_LEARNED_STDIN, 0, 100_000), Run(ACSF_STDIN_DROPC_TAU, 0, 100_000)]
    runs += [Run(SAC_LN_STDIN_TAU, 0, 100_000)]
    # stage 13: the faster target's seeds 1-2, both agents interleaved (seed 0: both 1.00 / 1.00)
    runs += [Run(m, s, 100_000) for s in (1, 2) for m in (ACSF_STDIN_DROPC_TAU, SAC_LN_STDIN_TAU)]
    runs += [Run(ACSF_STDIN_DROPC_HOWN, 0, 100_000)]
    runs += [Run(ACSF_LEARNED_STDIN, seed, 100_000) for seed in (1, 2)]
    # stage 14: Meta-World with standardised inputs, both agents, seeds interleaved
    runs += [Run(m, s, 100_000) for s in (0, 1) for m in (MW_ACSF_RESIDUAL_STDIN, MW_SAC_LN_STDIN)]
    runs += [Run(ACSF_STDIN_DROPC_HOWN_TAU, 0, 100_000)]
    # stage 15: learned features read with standardised inputs and phi regressed online
    runs += [Run(ACSF_LEARNED_ONLINE_STDIN, seed, 100_000) for seed in (0, 1, 2)]
    # stage 16 (seed 0 only: below the default to 70k); 17: psi on the state's baseline, the goal's
    runs += [Run(m, 0, 100_000) for m in (ACSF_STDIN_DROPC_RELABEL, ACSF_STDIN_DROPC_STATE_BASE)]
    runs += [Run(ACSF_STDIN_DROPC_GOAL_BASE, seed, 100_000) for seed in (0, 1, 2)]
    runs += [Run(ACSF_STDIN_GOAL_BASE, seed, 100_000) for seed in (0, 1, 2)]
    # stage 18: the default with the faster target, against SAC with it (sac_ln_stdin_tau)
    runs += [Run(ACSF_STDIN_GOAL_BASE_TAU, seed, 100_000) for seed in (0, 1, 2)]
    # stage 19: the default with train-goal relabelling; seed 0 below it from 60k: no more seeds
    runs += [Run(ACSF_STDIN_GOAL_BASE_RELABEL, 0, 100_000)]
    # stage 20: the default pair from 3 poses per goal, seeds interleaved; then learned features
    pair = (ACSF_STDIN_GOAL_BASE_POSES, SAC_LN_STDIN_POSES)
    runs += [Run(m, s, 100_000) for s in (0, 1, 2) for m in pair]
    learned = (ACSF_LEARNED_STDIN_POSES, ACSF_LEARNED_ONLINE_STDIN_POSES)
    runs += [Run(m, s, 100_000) for m in learned for s in (0, 1, 2)]
    return list(dict.fromkeys(runs))  # a run listed twice runs at its first place
