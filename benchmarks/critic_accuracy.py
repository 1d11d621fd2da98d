"""How right is a trained critic? Its Q (ACSF: ``psi . w``) against Monte Carlo returns.

    python benchmarks/critic_accuracy.py            # every learning-benchmark run with a checkpoint
    python benchmarks/critic_accuracy.py RUN_DIR..  # only these (``benchmarks/runs/<name>_s<seed>``)
    python benchmarks/critic_accuracy.py --report-only  # only rewrite the page from saved results

For each reacher goal (train and held-out) it rolls the trained, stochastic policy out for
``HORIZON`` steps from a seeded start and compares, at the first ``STATES`` states, the
critic's value with the discounted soft return that followed: ``sum_k gamma^k r_k`` plus
SAC's entropy bonus ``sum_{k>=1} gamma^k (-alpha log pi(a_k | s_k))`` (with
``entropy_in="features"``, eq. 5, every ``psi_d`` carries that bonus, so Q carries it times
``sum(w)``, and the Monte Carlo targets do the same). Steps past the
episode limit of training are fine: truncation never stops bootstrapping, so the critic
estimates the infinite-horizon value, and ``gamma^(HORIZON - STATES)`` bounds what is cut.
For ACSF it also compares every component of ``psi`` with the discounted sum of that
feature, and the constant feature's ``psi_1`` with its exact value ``1 / (1 - gamma)``
and with what Polyak-averaged bootstrapping reaches after ``U`` updates from 0,
``(1 - (1 - tau (1 - gamma))^U) / (1 - gamma)``, to show how much of the error is plain
under-convergence; with standardised features it also reads ``Q`` with the closed-form part
(a dropped constant's and the features' offset's successor value) lagging that much. One
single-sample return per state: noisy per state, unbiased on average over the 2000 states of
a split.

It needs a run's checkpoint, which is not committed, so each run's numbers are saved beside
its ``eval.csv`` as ``<run>/critic_accuracy.json`` (committed) when first measured, and
recomputed only when the checkpoint has more frames than the saved numbers.
``docs/results/critic_accuracy.md`` lists every saved run, whichever runs this call measured.
``learning.py`` calls this script on each reacher run it finishes.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
from functools import partial
from pathlib import Path

import learning_plan as lp
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.envs.utils import ExplorationType, set_exploration_type

from acsf_torchrl import keys
from acsf_torchrl.envs import (
    REACHER_TEST_GOALS,
    REACHER_TRAIN_GOALS,
    make_multigoal_reacher,
)
from acsf_torchrl.modules import (
    FeatureStandardizer,
    ReacherL2Features,
    ReacherL2TaskWeights,
    ResidualTaskWeights,
)
from acsf_torchrl.objectives.functional import successor_q
from acsf_torchrl.training.features import load_features
from acsf_torchrl.training.run_state import find_checkpoint, load_agent, load_state

HORIZON, STATES = 600, 100
GOALS = {"train": REACHER_TRAIN_GOALS, "held-out": REACHER_TEST_GOALS}
FEATURE_NAMES = ("1", "mu_x", "mu_y", "norm(mu)^2")  # no "|": it would split a table cell
RESULT_NAME = "critic_accuracy.json"


def discounted_tail(x: torch.Tensor, gamma: float, n: int) -> torch.Tensor:
    """``out[t] = sum_{k >= t} gamma^(k - t) x[k]`` for the first ``n`` steps of ``x`` ``[T, ...]``."""
    out = torch.zeros_like(x)
    acc = torch.zeros_like(x[0])
    for t in range(x.shape[0] - 1, -1, -1):
        acc = x[t] + gamma * acc
        out[t] = acc
    return out[:n]


def soft_return(
    x: torch.Tensor,
    log_prob: torch.Tensor,
    *,
    alpha: float,
    gamma: float,
    n: int,
    bonus_weight: float | torch.Tensor = 1.0,
) -> torch.Tensor:
    """Discounted tail of ``x`` (``[T]`` or ``[T, D]``) plus SAC's entropy bonus, first ``n`` steps.

    ``out[t] = sum_{k>=t} gamma^(k-t) (x[k] + bonus_weight * gamma * (-alpha log pi[k+1]))``:
    the bonus of the next state, as in the TD target; ``bonus_weight`` is ``sum(w)`` for Q and
    1 for each ``psi_d`` under eq. 5, 1 for SAC's Q, 0 for entropy-free successor features.
    """
    bonus = -alpha * log_prob
    bonus = gamma * torch.cat([bonus[1:], bonus.new_zeros(1)])
    return discounted_tail(x + bonus_weight * bonus.reshape(-1, *[1] * (x.dim() - 1)), gamma, n)


def critic_q(loss, td: TensorDict, w: torch.Tensor | None = None, offset: float = 0.0):
    """What the actor maximises at ``td``'s states and actions: the smaller twin's Q ``[N]``.

    SAC's (``w`` None) or ACSF's ``psi . w`` (+ psi_H, + ``offset``: the closed-form value of
    the features a ``FeatureStandardizer`` dropped).
    """
    if w is None:
        q = loss._vmap_qnetworkN0(td, loss.qvalue_network_params)["state_action_value"]
        return q.squeeze(-1).min(0).values
    psi = loss._vmap_psi(td, loss.psi_network_params)[loss.tensor_keys.successor_features]
    return (successor_q(psi, w) + offset).min(0).values


def run_checkpoint(run_dir: Path) -> tuple[str, Path, Path | None]:
    """The run's agent ("sac" or "acsf"), its checkpoint folder and the complete one found there."""
    agent = "sac" if run_dir.name.startswith("sac") else "acsf"
    ckpt = run_dir / agent / "checkpoint"
    return agent, ckpt, find_checkpoint(ckpt)


def run_task_weights(state: dict, agent: str) -> tuple[TensorDictModule | None, nn.Module | None]:
    """The ``w(g)`` a reacher run's ACSF trained with and the raw phi its psi's baseline reads
    (``load_agent``'s ``task_weights`` and ``phi``), from its checkpoint ``state``: eq. 8's for
    hand-crafted features, the frozen pretrained ``w`` for learned ones (with the residual's
    weight 1 where the run had it); ``(None, None)`` for SAC. ``ValueError`` for anything else
    (Figure 2's regressed variants)."""
    if agent != "acsf":
        return None, None
    sizes = state["sizes"]
    features = sizes["features"]
    if features == "handcrafted":
        return ReacherL2TaskWeights(), ReacherL2Features()
    if features != "learned":
        raise ValueError(f"features={features!r}: expected handcrafted or learned (or SAC).")
    # the run names its phi / w file; benchmark files live in RUNS/features, wherever it ran
    name = Path(state.get("features_checkpoint") or lp.features_ckpt("reacher")).name
    residual = state.get("settings", {}).get("features_residual", False)
    dim = sizes["feature_dim"] - int(residual)  # the residual is one feature past phi's
    _, w_net, _ = load_features(lp.RUNS / "features" / name, dim, "cpu")
    # w' = (w, 1): Q = psi . w' counts the residual's successor too
    return (ResidualTaskWeights(w_net) if residual else w_net), None


@torch.no_grad()
def critic_vs_returns(run_dir: Path) -> dict | None:
    """Per split: the critic's Q against the Monte Carlo soft return (and psi per feature)."""
    torch.manual_seed(0)  # each run's rollouts the same, whichever runs are reported with it
    agent, ckpt, found = run_checkpoint(run_dir)
    if found is None:
        return None
    env = make_multigoal_reacher("train", max_episode_steps=HORIZON)
    # the features decide which w to rebuild the agent with, so read the sizes first
    saved = load_state(found)
    sizes = saved["sizes"]
    features = sizes["features"] if agent == "acsf" else None
    try:
        w_net, baseline_phi = run_task_weights(saved, agent)
    except ValueError:
        return None  # Figure 2's regressed variants: not in the benchmark
    phi_net = ReacherL2Features()  # the Monte Carlo features below
    actor, loss, state = load_agent(
        ckpt, action_spec=env.action_spec, task_weights=w_net, phi=baseline_phi
    )
    gamma = float(state["sizes"]["gamma"])
    # standardised features: Q = psi' . w' + the constant part's closed-form value (no
    # termination in the reacher); psi' has no per-feature Monte Carlo table here
    scaler = state.get("feature_scaler")
    scaler = None if scaler is None else FeatureStandardizer.from_state_dict(scaler)
    entropy_in = state["sizes"].get("entropy_in") if agent == "acsf" else None
    eq5 = entropy_in == "features"  # every psi_d carries the bonus, so Q carries it times sum(w)
    alpha = float(loss.log_alpha.exp())
    out = {"agent": agent, "frames": state["frames"], "updates": state["updates"], "splits": {}}
    out["twin_rule"] = state["sizes"].get("twin_rule") if agent == "acsf" else "min (SAC)"
    scaling = sizes.get("feature_scaling", "standardize")  # older runs: only standardize existed
    out["features"] = (features or "true reward") + (f", {scaling}" if scaler else "")
    out["entropy_in"] = entropy_in or "reward (SAC)"
    train_psi_1 = None  # psi_1's mean over the train goals' states (the train split runs first)
    # the fraction of its fixed point a Polyak-averaged TD recursion from 0 reaches after the
    # run's updates: what psi's learned parts reach, and the closed form (exact) does not
    tau = float(state.get("settings", {}).get("optim.tau", 0.005))
    reach = polyak_reach(state["updates"], gamma, tau) * (1 - gamma)
    for split, goals in GOALS.items():
        q_hat, q_mc, psi_err, psi_1, agree = [], [], [], [], []
        q_exact_1, q_same_1 = [], []
        q_lagged = []  # Q with the closed-form part lagging as the learned parts do
        parts = []  # per goal: each component's mean w_d (psi_d - MC_d) in the Q of the min twin
        slope_num, slope_den = [], []
        for i, goal in enumerate(goals):
            env.set_seed(1000 + i)
            start = env.reset(TensorDict(goal=goal), set_state=True)
            with set_exploration_type(ExplorationType.RANDOM):
                ro = env.rollout(HORIZON, actor, auto_reset=False, tensordict=start)
            log_prob = ro[keys.SAMPLE_LOG_PROB].reshape(-1)
            reward = ro["next", keys.REWARD].reshape(-1)
            soft = partial(soft_return, log_prob=log_prob, alpha=alpha, gamma=gamma, n=STATES)
            td = ro[:STATES].select(keys.OBSERVATION, keys.ACTION, keys.GOAL)
            if agent == "sac":
                q_mc.append(soft(reward))
                q_hat.append(critic_q(loss, td))
                continue
            w = w_net(TensorDict(goal=goal))[keys.TASK_WEIGHTS]
            offset = 0.0
            if scaler is not None:
                w, offset = scaler.standardize_weights(w), scaler.value_offset(w, gamma)
            q_mc.append(soft(reward, bonus_weight=w.sum() if eq5 else 1.0))
            psi = loss._vmap_psi(td, loss.psi_network_params)[loss.tensor_keys.successor_features]
            # psi . w (+ psi_H): what the actor maximises, per twin
            q_twins = successor_q(psi, w) + offset
            q_hat.append(q_twins.min(0).values)
            if scaler is not None:
                q_lagged.append((successor_q(psi, w) + reach * offset).min(0).values)
            # the twin the paper's rule takes (lower mean over psi's outputs) vs the lower-Q twin
            agree.append((psi.mean(-1).argmin(0) == q_twins.argmin(0)).float())
            if features != "handcrafted":
                continue
            phi = phi_net(ro.clone())["next", keys.FEATURES_LEAF]
            kept = torch.ones(phi.shape[-1], dtype=torch.bool)
            if scaler is not None:  # psi learns the kept, rescaled features only
                phi, kept = scaler.standardize_features(phi), scaler.kept
            mc = soft(phi, bonus_weight=1.0 if eq5 else 0.0)
            psi_d = psi[..., : phi.shape[-1]].mean(0)
            if entropy_in == "separate":  # Q = psi[:D] . w + psi_H: its error, part by part
                twin = q_twins.argmin(0)[None, :, None].expand(1, -1, psi.shape[-1])
                mc_h = soft(torch.zeros_like(reward))  # the entropy bonus alone, psi_H's target
                parts.append(q_error_parts(psi.gather(0, twin)[0], mc, mc_h, w).mean(0))
            psi_err.append((psi_d - mc).abs().mean(0))
            # the c of psi_d ~ c E[MC_d] (MC on psi, so the returns' noise does not bias it):
            # below 1 when psi lags its bootstrapped target
            slope_num.append(psi_d.pow(2).sum(0))
            slope_den.append((psi_d * mc).sum(0))
            if kept[0]:
                psi_1.append(psi[..., 0].mean())
                # Q with psi_1 at its exact value: how much of the error psi_1's lag makes
                exact = psi.clone()
                exact[..., 0] = 1 / (1 - gamma)
                q_exact_1.append((successor_q(exact, w) + offset).min(0).values)
                q_same_1.append((psi, w, offset))  # psi_1 held the same for every goal, below
        corr_within = within_goal_corr(q_hat, q_mc)
        level = goal_level(q_hat, q_mc)
        # each goal's level and radius: eq. 8 weighs psi_1 by -||g||^2, the goals' one varying w
        radius = [round(float(g.norm()), 4) for g in goals]
        bias = [(q - mc).mean().item() for q, mc in zip(q_hat, q_mc, strict=True)]
        lagged = {}
        if q_lagged:  # the same readings of the same states, the closed form times `reach`
            lagged = {
                "abs_err_lagged_offset": (torch.cat(q_lagged) - torch.cat(q_mc))
                .abs()
                .mean()
                .item(),
                "goal_level_lagged_offset": goal_level(q_lagged, q_mc),
            }
        q_hat, q_mc = torch.cat(q_hat), torch.cat(q_mc)
        row = {
            "corr_within": corr_within,
            "goal_level": level,
            "goal_bias": bias,
            "goal_radius": radius,
            "q_hat": q_hat.mean().item(),
            "q_mc": q_mc.mean().item(),
            "abs_err": (q_hat - q_mc).abs().mean().item(),
            "corr": torch.corrcoef(torch.stack([q_hat, q_mc]))[0, 1].item(),
            **lagged,
        }
        if agree:
            row["twin_agreement"] = torch.cat(agree).mean().item()
        if psi_err:  # per eq. 8 feature, None where psi has no component for it
            slots = iter(range(len(psi_err[0])))
            kept_slots = [next(slots) if k else None for k in kept.tolist()]
            err = torch.stack(psi_err).mean(0).tolist()
            slope = (torch.stack(slope_num).sum(0) / torch.stack(slope_den).sum(0)).tolist()
            row["psi_abs_err"] = [None if i is None else err[i] for i in kept_slots]
            row["psi_scale"] = [None if i is None else slope[i] for i in kept_slots]
            row["psi_1"] = torch.stack(psi_1).mean().item() if psi_1 else None
            if parts:  # over goals: abs of each component's per-goal mean error in Q
                level = torch.stack(parts).abs().mean(0).tolist()
                row["level_parts"] = [None if i is None else level[i] for i in kept_slots]
                row["level_parts"].append(level[-1])  # psi_H
            if q_exact_1:
                row["abs_err_exact_1"] = (torch.cat(q_exact_1) - q_mc).abs().mean().item()
                # psi_1 the same for every goal, at its mean over the train goals' states
                if train_psi_1 is None:
                    train_psi_1 = torch.stack([p[..., 0].mean() for p, _, _ in q_same_1]).mean()
                q_same = []
                for p, w, offset in q_same_1:
                    p = p.clone()
                    p[..., 0] = train_psi_1
                    q_same.append((successor_q(p, w) + offset).min(0).values)
                row["abs_err_same_1"] = (torch.cat(q_same) - q_mc).abs().mean().item()
        out["splits"][split] = row
    out["gamma"], out["tau"] = gamma, tau
    return out


def q_error_parts(psi: torch.Tensor, mc: torch.Tensor, mc_h: torch.Tensor, w: torch.Tensor):
    """``[N, D + 1]``: ``w_d (psi_d - MC_d)`` per feature, then ``psi_H - MC_H``; they sum to
    the error of ``Q = psi[:D] . w + psi_H`` against ``MC . w + MC_H``.

    Examples:
        >>> psi, mc = torch.tensor([[2.0, 1.0, 3.0]]), torch.tensor([[1.0, 1.0]])
        >>> q_error_parts(psi, mc, torch.tensor([1.0]), torch.tensor([1.0, 2.0]))
        tensor([[1., 0., 2.]])
    """
    error = torch.cat([psi[..., :-1] - mc, (psi[..., -1] - mc_h).unsqueeze(-1)], -1)
    return error * torch.cat([w, w.new_ones(1)])


def within_goal_corr(q_hat: list[torch.Tensor], q_mc: list[torch.Tensor]) -> float:
    """The mean over goals of corr(Q, MC) over each goal's states: blind to a bias per goal,
    which the pooled corr counts against the critic (a goal's Q all too high lowers it)."""
    return statistics.mean(
        torch.corrcoef(torch.stack([q, mc]))[0, 1].item() for q, mc in zip(q_hat, q_mc, strict=True)
    )


def goal_level(q_hat: list[torch.Tensor], q_mc: list[torch.Tensor]) -> float:
    """The error's level per goal: the mean over goals of abs(mean over its states of Q - MC),
    ``mean abs(Q - MC)`` itself when every goal's error is one constant, 0 when none has a bias."""
    return statistics.mean(abs((q - mc).mean().item()) for q, mc in zip(q_hat, q_mc, strict=True))


def polyak_reach(updates: int, gamma: float, tau: float = 0.005) -> float:
    """psi_1 after ``updates`` Polyak-averaged TD updates from 0 (online net exact each step)."""
    return (1 - (1 - tau * (1 - gamma)) ** updates) / (1 - gamma)


def checkpoint_frames(run_dir: Path) -> int | None:
    found = run_checkpoint(run_dir)[2]
    return None if found is None else int(load_state(found)["frames"])


def measure(run_dir: Path, *, again: bool = False) -> dict | None:
    """The run's saved numbers, (re)measured first when its checkpoint is newer than them
    (``again``: also when it is as new, to fill in what older measurements lacked)."""
    saved = run_dir / RESULT_NAME
    old = json.loads(saved.read_text()) if saved.is_file() else None
    frames = checkpoint_frames(run_dir)
    if frames is None or (
        old is not None and (old["frames"] > frames or (old["frames"] == frames and not again))
    ):
        return old
    got = critic_vs_returns(run_dir)
    if got is None:
        return old
    tmp = saved.with_name(saved.name + ".tmp")
    tmp.write_text(json.dumps(got, indent=1) + "\n")
    os.replace(tmp, saved)  # a crash mid-write keeps the previous numbers
    print(run_dir.name, {s: round(v["abs_err"], 3) for s, v in got["splits"].items()})
    return got


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="*", type=Path, help="run folders to measure (default: all)")
    parser.add_argument("--out", type=Path, default=lp.RESULTS / "critic_accuracy.md")
    parser.add_argument("--report-only", action="store_true", help="measure nothing")
    parser.add_argument(
        "--again", action="store_true", help="measure runs whose checkpoint was measured already"
    )
    parser.add_argument(
        "--runs-root", type=Path, default=lp.RUNS, help="where the page's runs are looked up"
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    all_runs = sorted(
        p
        for p in args.runs_root.glob("*_s[0-9]*")
        if p.is_dir() and not p.name.startswith("mw_")  # Meta-World: no eq. 8 features, other env
    )
    if not args.report_only:
        for run_dir in args.runs or all_runs:
            if run_dir.name.startswith("mw_"):
                print(f"{run_dir.name}: a Meta-World run (no reacher goals to roll out): skipped")
                continue
            measure(run_dir, again=args.again)
    results = {
        p.name: json.loads((p / RESULT_NAME).read_text())
        for p in all_runs
        if (p / RESULT_NAME).is_file()
    }
    if not results:
        print("no run with a checkpoint or saved numbers found")
        return
    from critic_accuracy_report import write_report  # it reads this module's constants

    write_report(results, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
