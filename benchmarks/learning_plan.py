"""The learning benchmark's plan: the methods compared, for ``learning.py`` (running) and
``learning_report.py``; the runs in order are ``learning_order.py``'s, what they produced is
read by ``learning_results.py``.

``RUNS`` and ``RESULTS`` are read at call time everywhere (``learning_plan.RUNS``, never bound
by ``from learning_plan import RUNS``): ``learning.py --dry-run`` points them elsewhere.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import learning_features

ROOT = Path(__file__).resolve().parents[1]
RUNS = ROOT / "benchmarks" / "runs"
RESULTS = ROOT / "docs" / "results"
REACHER_RECIPE = ROOT / "recipes" / "multigoal_reacher.py"
METAWORLD_RECIPE = ROOT / "recipes" / "metaworld_multitask.py"
PRETRAIN_RECIPE = ROOT / "recipes" / "pretrain_features.py"
# the pretrainings of learned features, by family: part of the plan, written in their own file
FEATURES, FEATURE_DIM = learning_features.FEATURES, learning_features.FEATURE_DIM


def features_ckpt(family: str) -> Path:
    """Where the learned phi / w checkpoint of ``family`` is written and read."""
    return RUNS / "features" / f"{family}_joint_s0.pt"


# frame counts at which the tables report (those reached by at least one run are shown)
REPORT_FRAMES = (10_000, 20_000, 30_000, 50_000, 100_000)


@dataclass(frozen=True)
class Method:
    """One configuration compared in the benchmark (seeds vary, nothing else does)."""

    name: str  # label in tables and plots, and the run folder's prefix
    recipe: Path  # the recipe script
    agent: str  # the recipe's ``agent``: the subfolder it writes ``eval.csv`` into
    overrides: tuple[str, ...] = ()  # extra Hydra overrides
    group: str = "main"  # main (the paper's comparison), ablation, metric, metaworld, ...
    learned: str | None = None  # env family whose pretrained phi / w the run loads


@dataclass(frozen=True)
class Run:
    """One method, one seed, trained up to ``frames`` frames."""

    method: Method
    seed: int
    frames: int

    @property
    def run_dir(self) -> Path:
        return RUNS / f"{self.method.name}_s{self.seed}"

    @property
    def eval_csv(self) -> Path:
        return self.run_dir / self.method.agent / "eval.csv"

    @property
    def checkpoint(self) -> Path:
        return self.run_dir / self.method.agent / "checkpoint"


# every method pins what it compares, whatever the recipe default is now. The paper's critic
# (eq. 12, its twin rule) with the separate entropy component was the recipe default until
# the task-metric loss replaced it; no layer norm in either agent's critic then
NO_LAYER_NORM = ("network.layer_norm=false",)
PAPER_LOSS = (
    "loss.psi_loss=per_feature",
    "loss.twin_rule=feature_mean",
    "loss.entropy_in=separate",
    "feature_scaling.method=none",
    *NO_LAYER_NORM,
)
ACSF = Method("acsf_handcrafted", REACHER_RECIPE, "acsf", ("features=handcrafted", *PAPER_LOSS))
SAC = Method("sac", REACHER_RECIPE, "sac", NO_LAYER_NORM)
# the critic trained in the actor's metric: Q error on the own task and over the task
# distribution (psi_loss=task_metric), the lower-Q twin, layer norm in the critic, features
# standardised; each of the last three can be undone for the ablation
LAYER_NORM = ("network.layer_norm=true",)


def metric_acsf(
    name: str,
    *,
    features: str = "handcrafted",
    psi_loss: str = "task_metric",
    layer_norm: bool = True,
    scaling: str = "standardize",
    group: str = "metric",
    family: str = "reacher",
    extra: tuple[str, ...] = (),
) -> Method:
    """An ACSF run of the new critic (the q twin rule, the separate entropy component)."""
    overrides = (
        f"features={features}",
        f"loss.psi_loss={psi_loss}",
        "loss.twin_rule=q",
        "loss.entropy_in=separate",
        f"network.layer_norm={str(layer_norm).lower()}",
        f"feature_scaling.method={scaling}",
        *extra,
    )
    learned = family if features == "learned" else None
    recipe = METAWORLD_RECIPE if family.startswith("metaworld") else REACHER_RECIPE
    return Method(name, recipe, "acsf", overrides, group=group, learned=learned)


def learned_metric_acsf(
    name: str, family: str, *, group: str = "metric", extra: tuple[str, ...] = ()
) -> Method:
    """:func:`metric_acsf` on the pretrained phi / w of ``family``, features not rescaled."""
    return metric_acsf(
        name, features="learned", scaling="none", group=group, family=family, extra=extra
    )


# what a learned-feature run may add: phi kept regressing on the replay's rewards during RL
# (w fixed), or the reward's residual r - phi . w(g) as one more feature (weight 1)
ONLINE_PHI = ("features_online=true",)
RESIDUAL_FEATURE = ("features_residual=true",)


# the recipe default's critic on raw features and raw inputs (the default until 2026-12-21);
# standardised features (``acsf_metric_ln_std``) learned slower on held-out goals (seed 0)
ACSF_DEFAULT = metric_acsf("acsf_metric_ln", scaling="none")
SAC_LN = Method("sac_ln", REACHER_RECIPE, "sac", LAYER_NORM, group="metric")
ACSF_LEARNED_DEFAULT = learned_metric_acsf("acsf_learned_large_metric_ln", "reacher_large")
# the same critic on the small pretraining: the actor exploits where phi . w fits badly
ACSF_LEARNED_SMALL = learned_metric_acsf("acsf_learned_metric_ln", "reacher")
# beyond the paper: half of each batch relabelled with another train goal (GoalRelabel), exact
# for successor features (phi does not depend on the goal), or with goals drawn over the whole
# annulus, which no episode trained on (relabel_from=goal_space)
RELABEL = ("replay_buffer.relabel_goals=0.5",)
ACSF_RELABEL = metric_acsf("acsf_metric_ln_relabel", scaling="none", group="metric", extra=RELABEL)
SPACE = (*RELABEL, "replay_buffer.relabel_from=goal_space")
ACSF_RELABEL_SPACE = metric_acsf("acsf_metric_ln_relabel_space", scaling="none", extra=SPACE)
# what actor and critic of both agents read (InputMLP): held-out goals stopped short, by the
# most on the ring beyond the train goals (per_goal.md). `offset`: also goal - finger;
# `stdin`: every input standardised (positions vary ~20x less than velocities)
INPUTS = {"offset": ("network.goal_offset=true",), "stdin": ("network.standardize_inputs=true",)}
ACSF_OFFSET, ACSF_STDIN = (
    metric_acsf(f"acsf_metric_ln_{name}", scaling="none", extra=extra)
    for name, extra in INPUTS.items()
)


# standardised inputs with eq. 8's constant feature's successor in closed form
def _stdin_dropc(suffix: str, *extra: str) -> Method:
    name = f"acsf_metric_ln_stdin_dropc{suffix}"
    return metric_acsf(name, scaling="drop_constant", extra=(*INPUTS["stdin"], *extra))


ACSF_STDIN_DROPC = _stdin_dropc("")
# a 4x faster critic target: psi's components are ~1 / (1 - gamma) times a feature, and
# Polyak-averaged bootstrapping closes a fraction tau (1 - gamma) of their gap per update; near
# the goal psi_mu ~ g / (1 - gamma), whose lag shows as a Q bias per goal (critic_accuracy.md)
FAST_TARGET = ("optim.tau=0.02",)
ACSF_STDIN_DROPC_TAU = _stdin_dropc("_tau", *FAST_TARGET)
# psi_H regressed on its own: with weights 1 and -1 in every goal, the in-Q loss sees only
# psi_H - psi_||mu||^2, whose parts may drift by opposite amounts (a held-out Q bias?)
ACSF_STDIN_DROPC_HOWN = _stdin_dropc("_hown", "loss.entropy_loss=own")
# both at once: the faster target (no lag behind the closed-form constant) and psi_H on its own
ACSF_STDIN_DROPC_HOWN_TAU = _stdin_dropc("_hown_tau", "loss.entropy_loss=own", *FAST_TARGET)
# the learned-feature default with standardised inputs (no constant feature to drop)
ACSF_LEARNED_STDIN = learned_metric_acsf(
    "acsf_learned_large_metric_ln_stdin", "reacher_large", extra=INPUTS["stdin"]
)
# relabelling on the recipe default: a quarter of each batch given a goal drawn over the goal
# space (the held-out goals' region included), exact for SF
SPACE_RELABEL = ("replay_buffer.relabel_goals=0.25", "replay_buffer.relabel_from=goal_space")
ACSF_STDIN_DROPC_RELABEL = _stdin_dropc("_relabel", *SPACE_RELABEL)
# psi on a baseline (network.psi_baseline): its MLP learns psi - phi'(x) / (1 - gamma), x the
# current state (its one-step changes 1 / (1 - gamma) too loud early) or the finger at the goal
ACSF_STDIN_DROPC_STATE_BASE = _stdin_dropc("_state_base", "network.psi_baseline=state")
ACSF_STDIN_DROPC_GOAL_BASE = _stdin_dropc("_goal_base", "network.psi_baseline=goal")
# and with eq. 8's constant learned from its exact psi (from 0: the best curve to 55k): the default
GOAL_BASE = (*ACSF_STDIN.overrides, "network.psi_baseline=goal")
ACSF_STDIN_GOAL_BASE = replace(ACSF_STDIN, name=f"{ACSF_STDIN.name}_goal_base", overrides=GOAL_BASE)
ACSF_LEARNED_ONLINE_STDIN = learned_metric_acsf(  # and phi regressed online (w fixed)
    "acsf_learned_large_online_metric_ln_stdin",
    "reacher_large",
    extra=(*ONLINE_PHI, *INPUTS["stdin"]),
)
SAC_LN_OFFSET, SAC_LN_STDIN = (
    Method(f"sac_ln_{name}", REACHER_RECIPE, "sac", (*LAYER_NORM, *extra), group="metric")
    for name, extra in INPUTS.items()
)

# SAC with the same faster target: the comparison the _tau rows need (stronger than sac_ln_stdin)
SAC_LN_STDIN_TAU = replace(
    SAC_LN_STDIN, name="sac_ln_stdin_tau", overrides=(*SAC_LN_STDIN.overrides, *FAST_TARGET)
)


def _goal_base(suffix: str, *extra: str) -> Method:
    name = f"{ACSF_STDIN_GOAL_BASE.name}{suffix}"
    return replace(ACSF_STDIN_GOAL_BASE, name=name, overrides=(*GOAL_BASE, *extra))


# the default with it (3 seeds: the fastest to 10k, lower than the default at 100k: not the default)
ACSF_STDIN_GOAL_BASE_TAU = _goal_base("_tau", *FAST_TARGET)
# with a quarter of each batch relabelled with another train goal (SAC's stored rewards cannot)
ACSF_STDIN_GOAL_BASE_RELABEL = _goal_base("_relabel_train", "replay_buffer.relabel_goals=0.25")
# the default pair evaluated from 3 start poses per goal, the first the one-pose curve's (the
# same training): with one, a 3-seed mean moves in steps of 1/36, the size of the misses
POSES = ("eval.episodes_per_goal=3",)
(
    ACSF_STDIN_GOAL_BASE_POSES,
    SAC_LN_STDIN_POSES,
    ACSF_LEARNED_STDIN_POSES,
    ACSF_LEARNED_ONLINE_STDIN_POSES,
) = (
    replace(m, name=f"{m.name}_poses3", overrides=(*m.overrides, *POSES))
    for m in (ACSF_STDIN_GOAL_BASE, SAC_LN_STDIN, ACSF_LEARNED_STDIN, ACSF_LEARNED_ONLINE_STDIN)
)
# the default (3 poses), psi's MLP outputs read in the goal's Q frame (QAlignedHead): Q one output,
# as SAC's (the plain head's Q, a sum of outputs that cancel, runs above SAC's value estimates)
ACSF_QHEAD_POSES = replace(
    ACSF_STDIN_GOAL_BASE_POSES,
    name="acsf_metric_ln_stdin_goal_base_qhead_poses3",
    overrides=(*ACSF_STDIN_GOAL_BASE_POSES.overrides, "network.psi_head=q_aligned"),
)
# the default (3 poses), psi's outputs read as eq. 8's psi of the offset from the goal (Q = -o_q,
# GoalCentredHead): ACSF stopped short of SAC (per_goal.md), its Q's quadratic a difference
ACSF_CENTRED_POSES = replace(
    ACSF_STDIN_GOAL_BASE_POSES,
    name="acsf_metric_ln_stdin_goal_base_centred_poses3",
    overrides=(*ACSF_STDIN_GOAL_BASE_POSES.overrides, "network.psi_head=goal_centred"),
)
# the default pair (3 poses) with half of each batch relabelled with a goal the finger reached
# later in the episode (HER: HERReplayBuffer, the reward recomputed), in both agents
HINDSIGHT = ("replay_buffer.relabel_goals=0.5", "replay_buffer.relabel_from=future")
ACSF_HER_POSES, SAC_HER_POSES = (
    replace(m, name=m.name.replace("_poses3", "_her_poses3"), overrides=(*m.overrides, *HINDSIGHT))
    for m in (ACSF_STDIN_GOAL_BASE_POSES, SAC_LN_STDIN_POSES)
)
# ACSF with HER and psi trained on its own task's Q error alone (per_goal.md: with the task
# metric's e^T M e, ACSF's critic-greedy actions miss goals SAC's reach; HER's goals already
# spread each batch's tasks)
ACSF_HER_QLOSS_POSES = replace(
    ACSF_HER_POSES,
    name=ACSF_HER_POSES.name.replace("_metric_", "_qloss_"),
    overrides=tuple(
        "loss.psi_loss=q" if o == "loss.psi_loss=task_metric" else o
        for o in ACSF_HER_POSES.overrides
    ),
)
# the learned-feature rows (3 poses) on the recipe default's HER and psi loss, against SAC with
# HER: phi regressed online, and the pretrained phi kept fixed (eq. 11's protocol)
ACSF_LEARNED_ONLINE_HER_QLOSS_POSES, ACSF_LEARNED_HER_QLOSS_POSES = (
    metric_acsf(
        f"acsf_learned_large{kind}_qloss_ln_stdin_her_poses3",
        features="learned",
        psi_loss="q",
        scaling="none",
        family="reacher_large",
        extra=(*phi, *INPUTS["stdin"], *POSES, *HINDSIGHT),
    )
    for kind, phi in (("_online", ONLINE_PHI), ("", ()))
)
# the recipe default before stage 31 (stage 23/25; 3 poses: evaluation only), SAC its match (stage
# 22); before it ACSF_STDIN_GOAL_BASE / SAC_LN_STDIN (stage 17), ACSF_STDIN_DROPC (stage 12)
LN_DEFAULT, LN_SAC = ACSF_HER_QLOSS_POSES, SAC_HER_POSES


def _one_change(name: str, setting: str, value: str | None, base=LN_DEFAULT) -> Method:
    """``base`` with ``setting`` set to ``value`` (``None``: HER's two dropped)."""
    kept = tuple(o for o in base.overrides if not o.startswith(f"{setting}="))
    if value is None:
        return replace(base, name=name, overrides=tuple(o for o in kept if o not in HINDSIGHT))
    return replace(base, name=name, overrides=(*kept, f"{setting}={value}"))


# LN_DEFAULT / LN_SAC without LayerNorm: the recipe's pair of stages 31-34 (eq. 8's raw features)
_NO_LN = ("network.layer_norm", "false")
ACSF_HER_NO_LN_POSES = _one_change("acsf_qloss_stdin_goal_base_her_poses3", *_NO_LN)
SAC_HER_NO_LN_POSES = _one_change("sac_stdin_her_poses3", *_NO_LN, base=LN_SAC)
RECIPE_RAW, RECIPE_SAC = ACSF_HER_NO_LN_POSES, SAC_HER_NO_LN_POSES
# the learned-feature rows on it: phi regressed online, phi kept fixed
RECIPE_LEARNED = tuple(
    _one_change(m.name.replace("_ln_", "_"), *_NO_LN, base=m)
    for m in (ACSF_LEARNED_ONLINE_HER_QLOSS_POSES, ACSF_LEARNED_HER_QLOSS_POSES)
)
# stage 33: the default's Q = psi_H - psi_||mu||^2 + ... (its w's ||.||_1 1.35 + psi_H's 1: init Q noise
# 1.6x SAC's); psi_H on its own, features standardised, or w rescaled to the learned w's ||.||_1 0.21
RECIPE_HOWN, RECIPE_STD, RECIPE_WL1 = RECIPE_SCREENS = tuple(
    _one_change(n, setting, v, base=RECIPE_RAW)
    for n, setting, v in (
        ("acsf_qloss_hown_stdin_goal_base_her_poses3", "loss.entropy_loss", "own"),
        ("acsf_qloss_stdin_goal_base_her_poses3_std", "feature_scaling.method", "standardize"),
        ("acsf_qloss_stdin_goal_base_her_poses3_wl02", "feature_scaling.weight_l1", "0.2"),
    )
)
RECIPE_DEFAULT = RECIPE_WL1  # since stage 35: feature_scaling.weight_l1=auto is 0.2 here
# what each part of LN_DEFAULT contributes (1 seed; its task-metric change is ACSF_HER_POSES)
RECIPE_ABLATIONS = (
    _one_change("acsf_perfeature_ln_stdin_goal_base_her_poses3", "loss.psi_loss", "per_feature"),
    _one_change("acsf_qloss_ln_stdin_goal_base_poses3", "replay_buffer.relabel_goals", None),
    ACSF_HER_NO_LN_POSES,
    _one_change("acsf_qloss_ln_stdin_her_poses3", "network.psi_baseline", "none"),
    _one_change(
        "acsf_qloss_ln_stdin_goal_base_her_poses3_std", "feature_scaling.method", "standardize"
    ),
)
# Fig. 7 on standardised inputs: the best Meta-World ACSF (the residual feature) and SAC
MW_ACSF_RESIDUAL_STDIN = learned_metric_acsf(
    "mw_acsf_residual_metric_ln_stdin",
    "metaworld_large",
    group="metaworld",
    extra=(*RESIDUAL_FEATURE, *INPUTS["stdin"]),
)
MW_SAC_LN_STDIN = Method(
    "mw_sac_ln_stdin", METAWORLD_RECIPE, "sac", (*LAYER_NORM, *INPUTS["stdin"]), group="metaworld"
)
# the inputs section of learning.md, in its order
INPUT_VARIANTS = (
    ACSF_OFFSET,
    SAC_LN_OFFSET,
    ACSF_STDIN,
    SAC_LN_STDIN,
    ACSF_STDIN_DROPC,
    ACSF_STDIN_DROPC_TAU,
    SAC_LN_STDIN_TAU,
    ACSF_STDIN_DROPC_HOWN,
    ACSF_STDIN_DROPC_HOWN_TAU,
    ACSF_STDIN_DROPC_RELABEL,
    ACSF_STDIN_DROPC_STATE_BASE,
    ACSF_STDIN_DROPC_GOAL_BASE,
    ACSF_STDIN_GOAL_BASE,
    ACSF_STDIN_GOAL_BASE_TAU,
    ACSF_STDIN_GOAL_BASE_RELABEL,
    ACSF_STDIN_GOAL_BASE_POSES,
    SAC_LN_STDIN_POSES,
    ACSF_QHEAD_POSES,
    ACSF_HER_POSES,
    SAC_HER_POSES,
    ACSF_HER_QLOSS_POSES,
    ACSF_CENTRED_POSES,
    ACSF_LEARNED_ONLINE_HER_QLOSS_POSES,
    ACSF_LEARNED_HER_QLOSS_POSES,
)


# what each part of the default contributes: one of loss x scaling x layer norm changed (all
# three undone: acsf_q_separate, the paper's loss with the q rule)
def _ablation(name: str, *extra: str, scaling: str = "none", **options) -> Method:
    return metric_acsf(name, scaling=scaling, group="metric_ablation", extra=extra, **options)


METRIC_ABLATIONS = (
    _ablation("acsf_metric_ln_std", scaling="standardize"),
    _ablation("acsf_metric_ln_dropc", scaling="drop_constant"),
    _ablation("acsf_qloss_ln", psi_loss="q"),
    _ablation("acsf_perfeature_ln", psi_loss="per_feature"),
    _ablation("acsf_metric", layer_norm=False),
    # gradient-norm clipping on top of the default (TorchRL's SAC recipe does not clip)
    _ablation("acsf_metric_ln_clip", "optim.max_grad_norm=1.0"),
    # the faster critic target (psi_1 against its exact value), then with the constant dropped
    _ablation("acsf_metric_ln_tau", *FAST_TARGET),
    _ablation("acsf_metric_ln_dropc_tau", *FAST_TARGET, scaling="drop_constant"),
    # psi_H regressed on its own (loss.entropy_loss=own): with its error inside Q's, only
    # psi_H - psi_||mu||^2 is trained for eq. 8's shared weight -1 on ||mu||^2
    _ablation("acsf_metric_ln_hown", "loss.entropy_loss=own"),
)
# SAC as run before 2026-12-15: its Q had TorchRL MLP's default Tanh, psi and the actors ReLU
SAC_TANH = Method(
    "sac_tanh_critic", REACHER_RECIPE, "sac", ("network.critic_activation=tanh", *NO_LAYER_NORM)
)
LEARNED_PAPER = ("features=learned", *PAPER_LOSS)  # features_checkpoint=, feature_dim=: command()
ACSF_LEARNED = Method("acsf_learned", REACHER_RECIPE, "acsf", LEARNED_PAPER, learned="reacher")
# twin rule x entropy placement; (feature_mean, separate) is ACSF above
ABLATIONS = tuple(
    Method(
        f"acsf_{twin}_{entropy}",
        REACHER_RECIPE,
        "acsf",
        (
            "features=handcrafted",
            "loss.psi_loss=per_feature",
            f"loss.twin_rule={twin}",
            f"loss.entropy_in={entropy}",
            "feature_scaling.method=none",
            *NO_LAYER_NORM,
        ),
        group="ablation",
    )
    for twin, entropy in (
        ("feature_mean", "features"),  # the paper's exact setting (eq. 5)
        ("q", "separate"),
        ("elementwise", "separate"),
        ("q", "features"),
        ("elementwise", "features"),
    )
)
MW_ACSF = Method(
    "mw_acsf_learned", METAWORLD_RECIPE, "acsf", LEARNED_PAPER, "metaworld", "metaworld"
)
MW_SAC = Method("mw_sac", METAWORLD_RECIPE, "sac", NO_LAYER_NORM, group="metaworld")
MW_SAC_TANH = Method(
    "mw_sac_tanh_critic", METAWORLD_RECIPE, "sac", SAC_TANH.overrides, group="metaworld"
)
# phi = r, w = 1 (D = 1): the ACSF code path with SAC's information, a sanity baseline
MW_ACSF_REWARD = Method(
    "mw_acsf_reward", METAWORLD_RECIPE, "acsf", ("features=reward", *PAPER_LOSS), "metaworld"
)
MW_METHODS = (MW_ACSF, MW_SAC, MW_ACSF_REWARD)
# Fig. 7 with the recipe default's critic, against SAC with the same layer norm
MW_ACSF_DEFAULT = learned_metric_acsf(
    "mw_acsf_learned_metric_ln", "metaworld_large", group="metaworld"
)
MW_SAC_LN = Method("mw_sac_ln", METAWORLD_RECIPE, "sac", LAYER_NORM, group="metaworld")
# the same critic on the pretraining whose reward fits the RL agents' reach transitions better
# (40 goals per task, noisier and longer episodes: reward_fit.md)
MW_ACSF_NOISY = learned_metric_acsf("mw_acsf_noisy_metric_ln", "metaworld_noisy", group="metaworld")
# the default's pretraining, phi kept regressing on the replay's rewards during RL (w fixed)
MW_ACSF_ONLINE = learned_metric_acsf(
    "mw_acsf_online_metric_ln", "metaworld_large", group="metaworld", extra=ONLINE_PHI
)
# the default's pretraining frozen, with the reward's residual r - phi . w(g) as one more feature
# (weight 1): phi . w is the reward exactly where the agent goes, nothing left to exploit
MW_ACSF_RESIDUAL = learned_metric_acsf(
    "mw_acsf_residual_metric_ln", "metaworld_large", group="metaworld", extra=RESIDUAL_FEATURE
)
# the reacher's learned-feature default with phi regressed online as on Meta-World (w fixed)
ACSF_LEARNED_ONLINE = learned_metric_acsf(
    "acsf_learned_large_online_metric_ln", "reacher_large", extra=ONLINE_PHI
)
# the reacher's learned-feature default with the reward's residual as one more feature
ACSF_LEARNED_RESIDUAL = learned_metric_acsf(
    "acsf_learned_large_residual_metric_ln", "reacher_large", extra=RESIDUAL_FEATURE
)
# issue 17's speed settings, each against the one-env default rows (3 seeds at 30k): 8 envs
# stepped as one batch (`envs8`), torch's fused Adam (`fused`), and that with replay batches
# drawn 64 updates at a time (`fastloop`, `sample_batches`: each batch as before, another order)
FUSED_ADAM = ("optim.fused=true",)
SPEED_SETTINGS = {
    "envs8": ("env.num_envs=8",),
    "fused": FUSED_ADAM,
    "fastloop": (*FUSED_ADAM, "replay_buffer.batches_per_call=64"),
}
ACSF_BATCHED, ACSF_FUSED, ACSF_FASTLOOP = (
    metric_acsf(f"acsf_metric_ln_{name}", scaling="none", group="batched", extra=extra)
    for name, extra in SPEED_SETTINGS.items()
)
SAC_LN_BATCHED, SAC_LN_FUSED, SAC_LN_FASTLOOP = (
    Method(f"sac_ln_{name}", REACHER_RECIPE, "sac", (*LAYER_NORM, *extra), group="batched")
    for name, extra in SPEED_SETTINGS.items()
)
# every method by name (the SAC runs made before `sac` had ReLU in Q like psi included)
METHODS = {
    m.name: m
    for m in (
        ACSF,
        SAC,
        ACSF_LEARNED,
        *ABLATIONS,
        *MW_METHODS,
        MW_ACSF_DEFAULT,
        MW_SAC_LN,
        MW_ACSF_NOISY,
        MW_ACSF_ONLINE,
        MW_ACSF_RESIDUAL,
        SAC_TANH,
        MW_SAC_TANH,
        ACSF_DEFAULT,
        SAC_LN,
        ACSF_LEARNED_DEFAULT,
        ACSF_LEARNED_SMALL,
        ACSF_LEARNED_ONLINE,
        ACSF_LEARNED_RESIDUAL,
        ACSF_RELABEL,
        ACSF_RELABEL_SPACE,
        *METRIC_ABLATIONS,
        ACSF_BATCHED,
        SAC_LN_BATCHED,
        ACSF_FUSED,
        SAC_LN_FUSED,
        ACSF_FASTLOOP,
        SAC_LN_FASTLOOP,
        *INPUT_VARIANTS,
        ACSF_LEARNED_STDIN,
        ACSF_LEARNED_ONLINE_STDIN,
        ACSF_LEARNED_STDIN_POSES,
        ACSF_LEARNED_ONLINE_STDIN_POSES,
        MW_ACSF_RESIDUAL_STDIN,
        MW_SAC_LN_STDIN,
        *RECIPE_ABLATIONS,
        SAC_HER_NO_LN_POSES,
        *RECIPE_LEARNED,
        *RECIPE_SCREENS,
    )
}
MW_SPLITS = ("reach-v3", "door-close-v3")  # the Meta-World recipe's eval.csv "split" column
REACHER_SPLITS, SPLIT_LABEL = ("train", "test"), {"train": "train", "test": "held-out"}
