"""The learning benchmark's runs in order (``learning_plan.py`` defines the methods they run)."""

from __future__ import annotations

import learning_plan as lp


def plan() -> list[lp.Run]:
    """Every run, in the order it runs; a run listed again with more frames extends it."""
    main = [lp.ACSF, lp.SAC, lp.ACSF_LEARNED]
    q_rule = next(m for m in lp.ABLATIONS if m.name == "acsf_q_separate")
    runs: list[lp.Run] = []
    # stage 0: the critic in the actor's metric against SAC with the same layer norm, seeds
    # interleaved; then learned features, then what each part of the new default contributes
    runs += [lp.Run(lp.ACSF_DEFAULT, 0, 100_000), lp.Run(lp.METRIC_ABLATIONS[0], 0, 100_000)]
    runs += [lp.Run(m, seed, 100_000) for seed in (0, 1, 2) for m in (lp.ACSF_DEFAULT, lp.SAC_LN)]
    runs += [lp.Run(lp.ACSF_RELABEL, 0, 100_000), lp.Run(lp.ACSF_LEARNED_SMALL, 0, 100_000)]
    runs += [lp.Run(lp.METRIC_ABLATIONS[1], 0, 100_000)]
    runs += [lp.Run(lp.ACSF_LEARNED_DEFAULT, seed, 100_000) for seed in (0, 1, 2)]
    runs += [lp.Run(m, 0, 100_000) for m in lp.METRIC_ABLATIONS[2:4]]
    # Meta-World (Fig. 7) seed 0, layer norm's ablation, Meta-World on the pretraining that fits
    # reach better and with phi regressed online, gradient clipping's ablation, then seed 1
    runs += [
        lp.Run(m, 0, 100_000) for m in (lp.MW_ACSF_DEFAULT, lp.MW_SAC_LN, lp.METRIC_ABLATIONS[4])
    ]
    runs += [
        lp.Run(m, 0, 100_000) for m in (lp.MW_ACSF_NOISY, lp.MW_ACSF_ONLINE, lp.METRIC_ABLATIONS[5])
    ]
    # Meta-World seed 1: phi regressed online first, SAC beside it
    runs += [lp.Run(m, 1, 100_000) for m in (lp.MW_ACSF_ONLINE, lp.MW_SAC_LN)]
    # the residual feature on Meta-World (reach was missed with phi frozen and online), 2 seeds
    runs += [lp.Run(lp.MW_ACSF_RESIDUAL, seed, 100_000) for seed in (0, 1)]
    # the reacher's learned features with the residual and with phi online; Meta-World's frozen s1
    runs += [lp.Run(m, 0, 100_000) for m in (lp.ACSF_LEARNED_RESIDUAL, lp.ACSF_LEARNED_ONLINE)]
    runs += [lp.Run(lp.ACSF_LEARNED_ONLINE, seed, 100_000) for seed in (1, 2)]
    runs += [lp.Run(lp.ACSF_LEARNED_RESIDUAL, seed, 100_000) for seed in (1, 2)]
    runs += [lp.Run(lp.MW_ACSF_DEFAULT, 1, 100_000)]
    # psi's lag behind its bootstrapped target: the default with a faster target
    runs += [lp.Run(m, 0, 100_000) for m in lp.METRIC_ABLATIONS[6:9]]
    runs += [lp.Run(lp.METRIC_ABLATIONS[8], 1, 100_000)]  # psi_H on its own: a second seed
    # stage 1: the paper's comparison at 30k frames, seeds interleaved; the twin rule "q" early:
    # with eq. 8's signed w (-1 on ||mu||^2) the feature-mean rule need not pick the lower twin
    runs += [lp.Run(m, 0, 30_000) for m in main]
    runs += [lp.Run(q_rule, 0, 30_000)]
    for seed in (1, 2):
        runs += [lp.Run(m, seed, 30_000) for m in main]
    runs += [lp.Run(q_rule, seed, 30_000) for seed in (1, 2)]
    # stage 2: Meta-World reach + door-close at the recipe's default budget, one seed
    runs += [lp.Run(m, 0, 30_000) for m in (lp.MW_ACSF, lp.MW_SAC)]
    # stage 3: the rest of twin rule x entropy placement, one seed, same budget
    runs += [lp.Run(m, 0, 30_000) for m in lp.ABLATIONS]
    runs += [lp.Run(lp.MW_ACSF_REWARD, 0, 30_000)]
    # stage 4: the budget (SAC converged on train goals): the main comparison at 100k,
    # 3 seeds, with the q rule's seed 0; then every twin rule x entropy placement at 100k on
    # seed 0 (the same budget); then the q rule's other seeds
    runs += [lp.Run(m, 0, 100_000) for m in (*main, q_rule)]
    runs += [lp.Run(m, seed, 100_000) for seed in (1, 2) for m in main]
    runs += [lp.Run(m, 0, 100_000) for m in lp.ABLATIONS]
    runs += [lp.Run(q_rule, seed, 100_000) for seed in (1, 2)]
    # stage 5: a second ablation seed, then more Meta-World seeds
    runs += [lp.Run(m, 1, 30_000) for m in lp.ABLATIONS]
    runs += [lp.Run(m, 1, 100_000) for m in lp.ABLATIONS]
    runs += [lp.Run(m, seed, 30_000) for seed in (1, 2) for m in lp.MW_METHODS]
    runs += [lp.Run(m, seed, 100_000) for seed in (0, 1, 2) for m in lp.MW_METHODS]
    # stage 6: the Tanh-critic SAC runs (done here before `sac` had ReLU), rerun last elsewhere
    runs += [lp.Run(lp.SAC_TANH, seed, 100_000) for seed in (0, 1, 2)] + [
        lp.Run(lp.MW_SAC_TANH, 0, 30_000)
    ]
    # stage 7 (issue 17, appended: every run above keeps its place): batched envs' learning per
    # frame, against acsf_metric_ln / sac_ln's seeds at 30k
    runs += [
        lp.Run(m, seed, 30_000) for seed in (0, 1, 2) for m in (lp.ACSF_BATCHED, lp.SAC_LN_BATCHED)
    ]
    runs += [
        lp.Run(m, seed, 30_000) for seed in (0, 1, 2) for m in (lp.ACSF_FUSED, lp.SAC_LN_FUSED)
    ]
    runs += [
        lp.Run(m, seed, 30_000)
        for seed in (0, 1, 2)
        for m in (lp.ACSF_FASTLOOP, lp.SAC_LN_FASTLOOP)
    ]
    # stage 8: a third Meta-World seed of the residual feature and of SAC (reach's success at one
    # evaluation is 5 episodes: 2 seeds left the target to the noise)
    runs += [lp.Run(m, 2, 100_000) for m in (lp.MW_ACSF_RESIDUAL, lp.MW_SAC_LN)]
    # stage 9: relabelling over the whole goal space (the held-out critic error), then a second
    # seed of the constant in closed form with the faster target
    runs += [lp.Run(lp.ACSF_RELABEL_SPACE, 0, 100_000), lp.Run(lp.METRIC_ABLATIONS[7], 1, 100_000)]
    runs += [lp.Run(lp.METRIC_ABLATIONS[8], 2, 100_000)]  # psi_H on its own: a third seed
    runs += [lp.Run(lp.ACSF_RELABEL_SPACE, 1, 100_000)]
    # stage 10: a second seed of the constant feature's successor in closed form
    runs += [
        lp.Run(next(m for m in lp.METRIC_ABLATIONS if m.name == "acsf_metric_ln_dropc"), 1, 100_000)
    ]
    # stage 11: the goal relative to the finger as an input, both agents, seeds interleaved
    runs += [
        lp.Run(m, seed, 100_000) for seed in (0, 1, 2) for m in (lp.ACSF_OFFSET, lp.SAC_LN_OFFSET)
    ]
    # stage 12: standardised inputs, both agents, seeds interleaved (offset: ACSF s0 lost 0.09)
    runs += [
        lp.Run(m, seed, 100_000) for seed in (0, 1, 2) for m in (lp.ACSF_STDIN, lp.SAC_LN_STDIN)
    ]
    runs += [lp.Run(lp.ACSF_STDIN_DROPC, seed, 100_000) for seed in (0, 1, 2)]
    runs += [lp.Run(lp.ACSF_LEARNED_STDIN, 0, 100_000), lp.Run(lp.ACSF_STDIN_DROPC_TAU, 0, 100_000)]
    runs += [lp.Run(lp.SAC_LN_STDIN_TAU, 0, 100_000)]
    # stage 13: the faster target's seeds 1-2, both agents interleaved (seed 0: both 1.00 / 1.00)
    runs += [
        lp.Run(m, s, 100_000)
        for s in (1, 2)
        for m in (lp.ACSF_STDIN_DROPC_TAU, lp.SAC_LN_STDIN_TAU)
    ]
    runs += [lp.Run(lp.ACSF_STDIN_DROPC_HOWN, 0, 100_000)]
    runs += [lp.Run(lp.ACSF_LEARNED_STDIN, seed, 100_000) for seed in (1, 2)]
    # stage 14: Meta-World with standardised inputs, both agents, seeds interleaved
    runs += [
        lp.Run(m, s, 100_000)
        for s in (0, 1)
        for m in (lp.MW_ACSF_RESIDUAL_STDIN, lp.MW_SAC_LN_STDIN)
    ]
    runs += [lp.Run(lp.ACSF_STDIN_DROPC_HOWN_TAU, 0, 100_000)]
    # stage 15: learned features read with standardised inputs and phi regressed online
    runs += [lp.Run(lp.ACSF_LEARNED_ONLINE_STDIN, seed, 100_000) for seed in (0, 1, 2)]
    # stage 16 (seed 0 only: below the default to 70k); 17: psi on the state's baseline, the goal's
    runs += [
        lp.Run(m, 0, 100_000) for m in (lp.ACSF_STDIN_DROPC_RELABEL, lp.ACSF_STDIN_DROPC_STATE_BASE)
    ]
    runs += [lp.Run(lp.ACSF_STDIN_DROPC_GOAL_BASE, seed, 100_000) for seed in (0, 1, 2)]
    runs += [lp.Run(lp.ACSF_STDIN_GOAL_BASE, seed, 100_000) for seed in (0, 1, 2)]
    # stage 18: the default with the faster target, against SAC with it (sac_ln_stdin_tau)
    runs += [lp.Run(lp.ACSF_STDIN_GOAL_BASE_TAU, seed, 100_000) for seed in (0, 1, 2)]
    # stage 19: the default with train-goal relabelling; seed 0 below it from 60k: no more seeds
    runs += [lp.Run(lp.ACSF_STDIN_GOAL_BASE_RELABEL, 0, 100_000)]
    # stage 20: the default pair from 3 poses per goal, seeds interleaved; then learned features
    pair = (lp.ACSF_STDIN_GOAL_BASE_POSES, lp.SAC_LN_STDIN_POSES)
    runs += [lp.Run(m, s, 100_000) for s in (0, 1, 2) for m in pair]
    learned = (lp.ACSF_LEARNED_STDIN_POSES, lp.ACSF_LEARNED_ONLINE_STDIN_POSES)
    runs += [lp.Run(m, s, 100_000) for m in learned for s in (0, 1, 2)]
    # stage 21: the default with psi's outputs in the goal's Q frame, 3 poses (against stage 20's);
    # seed 0 below the default's held-out curve at 17 of 19 evaluations: no more seeds
    runs += [lp.Run(lp.ACSF_QHEAD_POSES, 0, 100_000)]
    # stage 22: the default pair with reached goals relabelled (HER), both agents, seeds
    # interleaved (screening at 20k, seed 0: held-out 0.97 ACSF, 0.92 SAC; without: 0.86, 0.81)
    runs += [
        lp.Run(m, s, 100_000) for s in (0, 1, 2) for m in (lp.ACSF_HER_POSES, lp.SAC_HER_POSES)
    ]
    # stage 23: HER with the own-task Q loss (no e^T M e), against stage 22's pair
    runs += [lp.Run(lp.ACSF_HER_QLOSS_POSES, 0, 100_000)]
    # stage 24: the default with psi's outputs in eq. 8's frame moved to the goal, 3 poses
    runs += [lp.Run(lp.ACSF_CENTRED_POSES, 0, 100_000)]
    # stage 25: stage 23's seeds 1 and 2 (seed 0 held-out 1.00 at every evaluation 30k-70k)
    runs += [lp.Run(lp.ACSF_HER_QLOSS_POSES, seed, 100_000) for seed in (1, 2)]
    # stage 26: learned features (phi regressed online) on the new default's HER and psi loss
    runs += [lp.Run(lp.ACSF_LEARNED_ONLINE_HER_QLOSS_POSES, s, 100_000) for s in (0, 1, 2)]
    # stage 27: the same with the pretrained phi kept fixed
    runs += [lp.Run(lp.ACSF_LEARNED_HER_QLOSS_POSES, s, 100_000) for s in (0, 1, 2)]
    # stage 28: what each part of the recipe default contributes, one change each (seed 0)
    ablations, no_ln = lp.RECIPE_ABLATIONS, lp.ACSF_HER_NO_LN_POSES
    first = ablations.index(no_ln) + 1  # up to the no-LayerNorm row; the others after stage 30
    runs += [lp.Run(m, 0, 100_000) for m in ablations[:first]]
    # stage 29: SAC with HER without LayerNorm in Q, the pair of the no-LayerNorm row (seed 0:
    # held-out 1.00 from 20k, the default's 0.89); stage 30: that row's second seed
    runs += [lp.Run(lp.SAC_HER_NO_LN_POSES, 0, 100_000), lp.Run(no_ln, 1, 100_000)]
    # stage 31: seeds 1-2 of that pair, interleaved (a recipe default without LayerNorm needs 3)
    runs += [lp.Run(lp.SAC_HER_NO_LN_POSES, 1, 100_000), lp.Run(no_ln, 2, 100_000)]
    runs += [lp.Run(lp.SAC_HER_NO_LN_POSES, 2, 100_000)]
    # stage 32: the learned-feature rows on that default (phi regressed online, phi fixed)
    runs += [lp.Run(m, 0, 100_000) for m in lp.RECIPE_LEARNED]
    runs += [lp.Run(lp.RECIPE_LEARNED[0], 1, 100_000)]  # phi online: what the README recommends
    runs += [lp.Run(m, 0, 100_000) for m in ablations[first:]]
    # stage 33: the default's early held-out gap (10k: 0.83 against SAC's 0.91): two changes of
    # it screened to 20k on 3 seeds, interleaved (the better one then runs on to 100k)
    runs += [lp.Run(m, s, 20_000) for s in (0, 1, 2) for m in lp.RECIPE_SCREENS[:2]]
    # standardised features held SAC's held-out success from 10k to 20k: seed 0 on to 100k (0.94
    # at 30k-40k, SAC 0.96-1.00 on 3 seeds: no 3-seed row can meet the target there), then eq. 8's
    # w rescaled to the learned w's norm, then phi online's third seed
    runs += [lp.Run(lp.RECIPE_STD, 0, 100_000)]
    runs += [lp.Run(lp.RECIPE_WL1, s, 20_000) for s in (0, 1, 2)]
    # that rescaling led SAC at 10k (0.96 against 0.91) and tied the default at 15k: on to 100k
    runs += [lp.Run(lp.RECIPE_WL1, s, 100_000) for s in (0, 1, 2)]
    runs += [lp.Run(lp.RECIPE_LEARNED[0], 2, 100_000)]
    # stage 34: the gaps left from 10k to 30k are within 1.8 standard errors on 3 seeds: seeds
    # 3-4 of the default, the rescaling and their SAC to 30k (from 35k all three hold 1.00)
    trio = (lp.RECIPE_SAC, lp.RECIPE_RAW, lp.RECIPE_WL1)
    runs += [lp.Run(m, s, 30_000) for s in (3, 4) for m in trio]
    # stage 35: the rescaled default held SAC at every evaluation to 30k on seeds 3-4; both on
    # to 100k, so the every-evaluation target can read 5 seeds to 100k
    runs += [lp.Run(m, s, 100_000) for s in (3, 4) for m in (lp.RECIPE_WL1, lp.RECIPE_SAC)]
    # stage 36: the fixed pretrained phi on that default had one seed (0.83 held-out at 100k, SAC
    # 1.00 on 3): its seeds 1-2, so the learned-feature target reads 3 seeds for both rows
    runs += [lp.Run(lp.RECIPE_LEARNED[1], s, 100_000) for s in (1, 2)]
    return list(dict.fromkeys(runs))  # a run listed twice runs at its first place
