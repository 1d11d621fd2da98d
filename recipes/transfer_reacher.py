"""Zero-shot transfer on the multi-goal reacher: inferred ``w`` (eq. 9) + GPI over ACSF's policies.

    python recipes/multigoal_reacher.py run_dir=runs/xfer agent=both   # train ACSF and SAC first
    python recipes/transfer_reacher.py run_dir=runs/xfer              # writes docs/results/transfer.md

For each held-out goal and each N: collect N transitions of the new task with uniformly random
actions, infer ``w`` from their eq. 8 features and rewards, and act with :class:`GPIPolicy` over
(a) the 8 train goals' policies ``pi(.|s, g_i)`` and (b) those plus a random cover of the goal
annulus. Baselines, given the true goal: the ACSF actor and goal-conditioned SAC. Then two
rewards that are not a goal, both linear in eq. 8's ``phi = (1, mu, ||mu||^2)``:

- ``mix``: ``a r_g1 + (1 - a) r_g2``. With eq. 8 this equals ``-||mu - m||^2 - const`` with
  ``m = a g1 + (1 - a) g2``: a goal in disguise, which only a hand derivation turns into a goal
  a goal-conditioned policy can be given; GPI needs ``w`` alone.
- ``direction``: ``r = u . mu``, ``w = (0, u, 0)``: reach as far as possible along ``u``. No goal
  has this reward; its optimum (full extension, radius 0.24) lies outside the goal set.

Config: ``transfer_reacher.yaml`` beside this file.

The pages it wrote and the command of each: ``docs/recipes/transfer_reacher.md``, Results.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDict
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import Compose, TransformedEnv

from acsf_torchrl import keys
from acsf_torchrl.envs import (
    REACHER_MAX_GOAL_RADIUS,
    REACHER_MIN_GOAL_RADIUS,
    REACHER_TEST_GOALS,
    REACHER_TRAIN_GOALS,
    FeatureRewardTransform,
    FeatureTransform,
    make_multigoal_reacher,
    reacher_annulus_goals,
    reacher_rollout_success,
)
from acsf_torchrl.modules import FeatureStandardizer, ReacherL2Features, ReacherL2TaskWeights
from acsf_torchrl.training.agent import get_device
from acsf_torchrl.training.records import append_csv
from acsf_torchrl.training.run_state import (
    checkpoint_sizes,
    find_checkpoint,
    load_agent,
    load_state,
)
from acsf_torchrl.transfer import (
    FixedTaskWeights,
    GPIPolicy,
    TwinSuccessorFeatures,
    collect_transitions,
    evaluate_episodes,
    infer_goal,
    infer_task_weights,
    zero_shot_transfer,
)


def task_env(cfg: DictConfig, goal: torch.Tensor, *, w: torch.Tensor | None, seed: int, device):
    """The reacher pinned to ``goal`` (success is measured there); reward ``phi . w`` if given."""
    base = make_multigoal_reacher(
        goals=goal[None],
        seed=seed,
        device=device,
        max_episode_steps=cfg.env.max_episode_steps,
        frame_skip=cfg.env.frame_skip,
    )
    transforms = [FeatureTransform(ReacherL2Features())]
    if w is not None:
        transforms.append(FeatureRewardTransform(task_weights=FixedTaskWeights(w)))
    return TransformedEnv(base, Compose(*transforms))


def w_of(goal: torch.Tensor) -> torch.Tensor:
    return ReacherL2TaskWeights()(TensorDict(goal=goal))[keys.TASK_WEIGHTS]


def goal_grid(step: float) -> torch.Tensor:
    """Goals on a square grid of spacing ``step``, kept where they lie in the reachable annulus."""
    axis = torch.arange(-REACHER_MAX_GOAL_RADIUS, REACHER_MAX_GOAL_RADIUS + step / 2, step)
    grid = torch.stack(torch.meshgrid(axis, axis, indexing="ij"), -1).reshape(-1, 2)
    radius = grid.norm(dim=-1)
    return grid[(radius >= REACHER_MIN_GOAL_RADIUS) & (radius <= REACHER_MAX_GOAL_RADIUS)]


class WithGoal(TensorDictModuleBase):
    """Runs a goal-conditioned policy on a goal of our choosing instead of the env's."""

    def __init__(self, policy: TensorDictModuleBase, goal: torch.Tensor) -> None:
        super().__init__()
        self.policy, self.goal = policy, goal
        self.in_keys = [k for k in policy.in_keys if k != keys.GOAL]
        self.out_keys = list(policy.out_keys)

    def forward(self, tensordict):
        inner = tensordict.select(*self.in_keys)
        inner.set(keys.GOAL, self.goal.expand(*inner.batch_size, -1).to(inner.device))
        return tensordict.update(self.policy(inner).select(*self.out_keys, strict=False))


@torch.no_grad()
def ranking_check(
    cfg, actor, gpi: GPIPolicy, task_goals: torch.Tensor, gamma: float, device
) -> dict:
    """Is GPI's ``Q_i`` right for a new task? At a seeded start state ``s0`` of each task goal:
    ``Q_i(s0, a_i) = psi(s0, a_i, g_i) . w(goal)`` of every library policy (its mean action
    ``a_i``) against the return that policy then earns on that task (deterministic, the last
    reward continued as its tail: the policy rests at its own goal by then)."""
    library, horizon = gpi.goals[0], cfg.env.max_episode_steps
    discount = gamma ** torch.arange(horizon, dtype=torch.float32)
    bias, agree, regret = [], [], []
    for ti, goal in enumerate(task_goals):
        gpi.set_task_weights(w_of(goal))
        env = task_env(cfg, goal, w=None, seed=cfg.seed + 500 + ti, device=device)
        q, mc = [], []
        for i, g in enumerate(library):
            env.set_seed(cfg.eval.seed)
            rollout = env.rollout(horizon, WithGoal(actor, g), auto_reset=True)
            r = rollout["next", "reward"].squeeze(-1).cpu()
            mc.append(float((discount[: len(r)] * r).sum() + gamma ** len(r) * r[-1] / (1 - gamma)))
            obs, action = rollout["observation"][:1], rollout["action"][:1]
            q.append(float(gpi.q_values(obs, action[None])[i, 0, 0]))
        q, mc = torch.tensor(q), torch.tensor(mc)
        bias.append(float((q - mc).mean()))
        agree.append(float(q.argmax() == mc.argmax()))
        regret.append(float(mc.max() - mc[q.argmax()]))
    mean = lambda xs: sum(xs) / len(xs)  # noqa: E731
    return {"Q - return": mean(bias), "argmax agrees": mean(agree), "regret": mean(regret)}


def summarise(rows: list[dict], group: tuple[str, ...]) -> list[dict]:
    """Mean of every float column over the rows sharing ``group``'s values, in first-seen order."""
    out: dict[tuple, list[dict]] = {}
    for row in rows:
        out.setdefault(tuple(row[k] for k in group), []).append(row)
    table = []
    for key, members in out.items():
        cols = [k for k in members[0] if isinstance(members[0][k], float)]
        table.append(
            dict(zip(group, key, strict=True))
            | {c: sum(m[c] for m in members) / len(members) for c in cols}
        )
    return table


def markdown(table: list[dict], columns: list[str]) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for row in table:
        cells = [
            f"{row[c]:.3f}" if isinstance(row.get(c), float) else str(row.get(c, ""))
            for c in columns
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


@hydra.main(version_base="1.3", config_path=".", config_name="transfer_reacher")
def main(cfg: DictConfig) -> None:
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    device = get_device(cfg.device)
    run_dir, start = Path(cfg.run_dir), time.perf_counter()
    spec = make_multigoal_reacher("test").action_spec.to(device)
    actor, loss, state = load_agent(
        run_dir / "acsf" / "checkpoint",
        action_spec=spec,
        task_weights=ReacherL2TaskWeights(),
        phi=ReacherL2Features(),  # read by psi's baseline, if the run has one
        device=device,
    )
    sac_actor, sac_critic = None, "no SAC checkpoint"
    sac_ckpt = Path(cfg.sac_run_dir) / "sac" / "checkpoint"
    if find_checkpoint(sac_ckpt) is not None:
        sac_actor, _, sac_state = load_agent(
            sac_ckpt, action_spec=spec, task_weights=None, device=device
        )
        sac_critic = f"{checkpoint_sizes(sac_state)['critic_activation']} in Q"
    # psi of standardised features: w is inferred from the raw eq. 8 features, GPI maps it
    scaler = state.get("feature_scaler")
    scaler = None if scaler is None else FeatureStandardizer.from_state_dict(scaler).to(device)
    critic = TwinSuccessorFeatures.from_loss(loss)
    cover = reacher_annulus_goals(cfg.gpi.cover_goals, seed=cfg.seed + 1)
    libraries = {"GPI, train goals (8)": REACHER_TRAIN_GOALS}
    if cfg.gpi.cover_goals:
        name = f"GPI, train + cover goals ({8 + cfg.gpi.cover_goals})"
        libraries[name] = torch.cat([REACHER_TRAIN_GOALS, cover])

    def gpi_over(
        goals: torch.Tensor, num_samples: int | None = None, top_k=-1, num_uniform: int = 0
    ) -> GPIPolicy:
        return GPIPolicy(
            actor,
            critic,
            goals.to(device),
            task_weights=torch.zeros(4),
            num_samples=cfg.gpi.num_samples if num_samples is None else num_samples,
            top_k=cfg.gpi.top_k if top_k == -1 else top_k,
            num_uniform=num_uniform,
            action_spec=spec,
            entropy_weight=cfg.gpi.entropy_weight,
            feature_standardizer=scaler,
        )

    gpis = {name: gpi_over(goals) for name, goals in libraries.items()}
    if cfg.gpi.alternative is not None:  # the same library, more actions scored across policies
        alt = cfg.gpi.alternative
        name = f"GPI, train goals (8), {alt.num_samples} samples + mean of the top {alt.top_k}"
        gpis[name] = gpi_over(REACHER_TRAIN_GOALS, alt.num_samples, alt.top_k)
    if cfg.gpi.uniform is not None:  # toward the argmax over every action, not only proposals
        dense = cfg.gpi.uniform
        kept = "all 8" if dense.top_k is None else f"the top {dense.top_k}"
        name = (
            f"GPI, train goals (8), {dense.num_samples} samples + mean of {kept} "
            f"+ {dense.num_uniform} uniform actions"
        )
        gpis[name] = gpi_over(
            REACHER_TRAIN_GOALS, dense.num_samples, dense.top_k, dense.num_uniform
        )
    candidates = goal_grid(cfg.inference.goal_grid_step)
    # every method's episodes: the run's length, from eval.seed on, the reacher's success rule
    scoring = {
        "max_steps": cfg.env.max_episode_steps,
        "seed": cfg.eval.seed,
        "success_fn": reacher_rollout_success,
    }

    def evaluate(env, policy, goal, episodes: int) -> dict:
        torch.manual_seed(cfg.seed)  # GPI's candidate samples: the same draw for every method
        return evaluate_episodes(env, policy, num_episodes=episodes, goal=goal, **scoring)

    def transfer(gpi, env, goal, n: int, episodes: int, data_seed: int) -> dict:
        env.set_seed(data_seed)  # the exploration data: the same for every library
        torch.manual_seed(data_seed)
        return zero_shot_transfer(
            gpi,
            env,
            num_transitions=n,
            p=cfg.inference.p,
            l2=cfg.inference.l2,
            reward_noise=cfg.inference.reward_noise,
            num_episodes=episodes,
            goal=goal,
            **scoring,
        )

    # --- held-out goals: baselines given the true goal, then inferred w + GPI for each N
    rows: list[dict] = []
    episodes = cfg.eval.episodes_per_goal
    for gi, goal in enumerate(REACHER_TEST_GOALS):
        env = task_env(cfg, goal, w=None, seed=cfg.seed + gi, device=device)
        baselines = [("ACSF actor, true goal", actor), ("SAC actor, true goal", sac_actor)]
        for name, policy in baselines:
            if policy is not None:
                rows.append({"method": name, "N": "-", **evaluate(env, policy, goal, episodes)})
        for n in cfg.inference.num_transitions:
            for name, gpi in gpis.items():
                out = transfer(gpi, env, goal, n, episodes, cfg.seed * 1000 + gi)
                w_error = float((out["w"].cpu() - w_of(goal)).norm())
                rows.append(
                    {
                        "method": name,
                        "N": n,
                        "return": out["return"],
                        "success": out["success"],
                        "r2": out["r2"],
                        "w_error": w_error,
                    }
                )
            # the same transitions, read as a goal: eq. 9 over the goals w(g) can express
            env.set_seed(cfg.seed * 1000 + gi)
            torch.manual_seed(cfg.seed * 1000 + gi)
            features, rewards = collect_transitions(env, n)
            inferred, _ = infer_goal(features, rewards, w_of, candidates)
            name = "ACSF actor, inferred goal"
            rows.append(
                {"method": name, "N": n, **evaluate(env, WithGoal(actor, inferred), goal, episodes)}
            )
            gpi = gpi_over(torch.cat([REACHER_TRAIN_GOALS, inferred[None]]))
            gpi.set_task_weights(
                infer_task_weights(features, rewards, p=cfg.inference.p, l2=cfg.inference.l2)[0]
            )
            rows.append(
                {
                    "method": "GPI, train goals + inferred goal (9)",
                    "N": n,
                    **evaluate(env, gpi, goal, episodes),
                }
            )
        singles = [evaluate(env, WithGoal(actor, g), goal, episodes) for g in REACHER_TRAIN_GOALS]
        best = max(singles, key=lambda m: m["return"])
        rows.append({"method": "best single train-goal policy (hindsight)", "N": "-", **best})
        print(f"held-out goal {gi}: done ({time.perf_counter() - start:.0f} s)", flush=True)
    held_out = summarise(rows, ("method", "N"))

    # --- does psi rank the library's policies right on a new task? (GPI needs that, not more)
    gpi = gpi_over(REACHER_TRAIN_GOALS)
    gamma = state["sizes"]["gamma"]
    ranking = [
        {"tasks": label, **ranking_check(cfg, actor, gpi, goals, gamma, device)}
        for label, goals in (
            ("train goals (own policy in the library)", REACHER_TRAIN_GOALS),
            ("held-out goals", REACHER_TEST_GOALS),
        )
    ]

    # --- rewards that are not a goal, linear in eq. 8's phi (so an inferred w expresses them)
    i1, i2 = cfg.nongoal.mix_goals
    g1, g2, a = REACHER_TRAIN_GOALS[i1], REACHER_TRAIN_GOALS[i2], cfg.nongoal.mix_weight
    angle = math.radians(cfg.nongoal.direction_deg)
    u = torch.tensor([math.cos(angle), math.sin(angle)])
    tasks = {  # name: (true w, where success is measured: the hand-derived optimum)
        f"mix {a} r(g{i1}) + {1 - a:.1f} r(g{i2})": (
            a * w_of(g1) + (1 - a) * w_of(g2),
            a * g1 + (1 - a) * g2,
        ),
        f"direction u . mu, u at {cfg.nongoal.direction_deg:.0f} deg": (
            torch.cat([torch.zeros(1), u, torch.zeros(1)]),
            0.215 * u,  # inside the goal annulus (0.22 would round past it),
        ),
    }
    nongoal: list[dict] = []
    n_ng, episodes = cfg.nongoal.num_transitions, cfg.nongoal.episodes
    for ti, (task, (w_true, goal)) in enumerate(tasks.items()):
        env = task_env(cfg, goal, w=w_true, seed=cfg.seed + 100 + ti, device=device)
        for name, gpi in gpis.items():
            out = transfer(gpi, env, goal, n_ng, episodes, cfg.seed * 1000 + 100 + ti)
            nongoal.append(
                {
                    "task": task,
                    "method": f"{name}, N={n_ng}",
                    "return": out["return"],
                    "success": out["success"],
                    "r2": out["r2"],
                }
            )
        singles = [evaluate(env, WithGoal(actor, g), goal, episodes) for g in REACHER_TRAIN_GOALS]
        best = max(singles, key=lambda m: m["return"])
        nongoal.append(
            {"task": task, "method": "best single train-goal policy (hindsight)", **best}
        )
        for label, policy in (("ACSF", actor), ("SAC", sac_actor)):
            if policy is not None:
                m = evaluate(env, WithGoal(policy, goal), goal, episodes)
                nongoal.append({"task": task, "method": f"{label} actor, hand-derived goal", **m})
        print(f"{task}: done ({time.perf_counter() - start:.0f} s)", flush=True)

    for row in rows:
        append_csv(
            Path(cfg.raw_csv),
            {k: row.get(k, "") for k in ("method", "N", "return", "success", "r2", "w_error")},
        )
    write_results(
        cfg, state, held_out, nongoal, ranking, cover, time.perf_counter() - start, sac_critic
    )


def training_seed(run_dir: str) -> str:
    """The seed a recipe run was trained with: from its run record, else from its checkpoint's
    settings (an agent copied without its run folder keeps only the latter)."""
    saved = Path(run_dir) / ".hydra" / "config.yaml"
    if saved.is_file():
        return str(OmegaConf.load(saved).seed)
    for ckpt_dir in sorted(Path(run_dir).glob("*/checkpoint")):
        if (found := find_checkpoint(ckpt_dir)) is not None:
            seed = load_state(found).get("settings", {}).get("seed")
            if seed is not None:
                return str(seed)
    return "unknown"


def write_results(
    cfg, state, held_out, nongoal, ranking, cover, seconds: float, sac_critic: str
) -> None:
    oracle = next(r for r in held_out if r["method"] == "ACSF actor, true goal")
    for row in held_out:
        row["success / ACSF true goal"] = (
            row["success"] / oracle["success"] if oracle["success"] else float("nan")
        )
    d = torch.cdist(REACHER_TEST_GOALS, REACHER_TRAIN_GOALS).min(-1).values
    near_train = f"min {d.min():.3f}, mean {d.mean():.3f}, max {d.max():.3f}"
    near = "no cover goals"
    if len(cover):
        d = torch.cdist(REACHER_TEST_GOALS, cover).min(-1).values
        near = f"min {d.min():.3f}, mean {d.mean():.3f}, max {d.max():.3f}"
    sizes = state["sizes"]
    # eq. 8 rescaled (feature_scaling.weight_l1): a scaler with method none, so said apart
    l1 = (state.get("settings") or {}).get("feature_scaling.weight_l1")
    weight_l1 = "" if l1 is None else f" (`feature_scaling.weight_l1={l1}`)"
    text = f"""# Zero-shot transfer on the multi-goal reacher

Written by `recipes/transfer_reacher.py` (do not edit by hand). Agents: ACSF from `{cfg.run_dir}`
(trained {state["frames"]} frames on the 8 train goals with hand-crafted eq. 8 features,
`psi_loss={sizes.get("psi_loss", "per_feature")}`, `feature_scaling={sizes.get("feature_scaling", "none")}`{weight_l1},
`layer_norm={sizes.get("layer_norm", False)}`, `psi_baseline={checkpoint_sizes(state)["psi_baseline"]}`,
`entropy_in={sizes["entropy_in"]}`, `twin_rule={sizes["twin_rule"]}`, hidden {list(sizes["num_cells"])},
training seed {training_seed(cfg.run_dir)}); SAC from `{cfg.sac_run_dir}` (the same sizes, {sac_critic},
training seed {training_seed(cfg.sac_run_dir)}). Transfer seed {cfg.seed}; evaluation poses seeded from
{cfg.eval.seed}; {cfg.eval.episodes_per_goal} deterministic episodes of {cfg.env.max_episode_steps} steps per held-out goal
(12 goals). Success: the finger within 0.05 of the goal over the last 10% of the episode.

For each held-out goal, `w` is inferred by `infer_task_weights` (eq. 9, p={cfg.inference.p}, l2={cfg.inference.l2},
reward noise {cfg.inference.reward_noise}) from N transitions of that task collected with uniformly random actions,
features from eq. 8's `phi = (1, mu, ||mu||^2)`; the policy never sees the goal. `GPIPolicy` scores
{cfg.gpi.num_samples} samples + the mean of each of the top {cfg.gpi.top_k} library policies per state by
`max_i min_twins psi(s, a, g_i)[:D] . w` (the top policies: those whose own mean action has the
highest `Q_i`; with one and no samples GPI acts with that policy's mean, judged by its own psi
only; the "samples + mean of the top k" row scores more actions under every kept policy's psi;
the "uniform actions" row adds actions drawn uniformly in the action box, which no library policy
proposes, so its argmax approaches GPI's over every action) (entropy weight {cfg.gpi.entropy_weight}: 1 scores
the soft Q the critic was trained on; 0 reads `psi[:D] . w` alone, whose `||mu||^2` part a critic
trained with `entropy_loss=in_q` leaves free to drift against `psi_H`, since every goal weighs
`||mu||^2` by -1; this critic: `entropy_loss={sizes.get("entropy_loss", "in_q")}`); with standardised
features `w` is mapped to psi's features by the run's `FeatureStandardizer`, the constant part dropped). Libraries: the 8 train goals'
policies `pi(.|s, g_i)` (distance from each held-out goal to its nearest train goal: {near_train}; success
needs 0.05, so a library policy that rests at its own goal fails every held-out goal, and GPI over
the train goals succeeds only where switching policies rests the finger elsewhere), and those plus {len(cover)} goals drawn uniformly in the reachable annulus
(seed {cfg.seed + 1}, independent of the held-out set; distance from each held-out goal to its nearest
cover goal: {near}).
"inferred goal" is eq. 9 over goals (`infer_goal`): of the goals on a grid of spacing
{cfg.inference.goal_grid_step} in the annulus, the one whose `w(g)` best explains the same N rewards; "GPI, train
goals + inferred goal" adds that goal's policy to the train library (USFA's candidate set: the new task's own
`w` beside the library's). "best single train-goal policy (hindsight)" is the best of the 8 `pi(.|s, g_i)`
on each held-out goal by return, picked with the true reward: the floor GPI's guarantee gives. `w_error` is `||w - w(g)||`; `r2` the fit's R^2 on the N transitions.

## Held-out goals

{markdown(held_out, ["method", "N", "return", "success", "success / ACSF true goal", "r2", "w_error"])}

## Does psi rank the library right on a new task?

GPI acts on `max_i Q_i`, so it needs each library policy's `Q_i = psi(s, a, g_i) . w` right
for the new `w`, not only for its own goal. At a seeded start state of each task goal, with the
task's true `w` (no inference): `Q - return` is the mean of `Q_i(s0, a_i)` (the mean action of
the 8 train-goal policies) minus the return each then earns on that task, deterministic, its
last reward continued as the tail; `argmax agrees` the share of tasks where the policy with
the highest `Q_i` is the one with the highest return; `regret` the return lost by picking by
`Q_i` at `s0`. On train goals the task's own policy is in the library. `Q_i` is GPI's (with
the entropy weight above), the return counts rewards only: with weight 1 `Q - return` holds the
entropy bonus too, and the ranking columns are what GPI's choice depends on.

{markdown(ranking, ["tasks", "Q - return", "argmax agrees", "regret"])}

## Rewards that are not a goal (N = {cfg.nongoal.num_transitions}, {cfg.nongoal.episodes} episodes each)

Both are linear in eq. 8's features, so an inferred `w` expresses them exactly. `mix` is
`a r_g1 + (1 - a) r_g2`, which with eq. 8 equals `-||mu - m||^2 - a(1-a)||g1 - g2||^2` with
`m = a g1 + (1 - a) g2`: success is measured at `m`, and the goal-conditioned actors are given `m`,
which a person derived by hand. `direction` is `r = u . mu`: no goal has this reward; success is
measured within 0.05 of the point at radius 0.215 along `u` (the finger reaches 0.24), and the
actors are given that point. "best single train-goal policy" is the best of the 8 `pi(.|s, g_i)`
by return, picked in hindsight (what GPI must at least match).

{markdown(nongoal, ["task", "method", "return", "success"])}

Total time: {seconds:.0f} s on CPU.
"""
    out = Path(cfg.results)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
