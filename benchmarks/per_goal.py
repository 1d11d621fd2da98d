"""Success per reacher goal over many start poses: where a learning curve's misses are.

    python benchmarks/per_goal.py RUN_DIR..       # measure these runs' checkpoints, rewrite the page
    python benchmarks/per_goal.py --report-only   # only rewrite the page from the saved results

``learning.md`` evaluates one deterministic episode per goal at each point of a curve, so a
seed's held-out success moves in steps of 1/12 and the mean of 3 seeds in steps of 1/36. This
evaluates a trained checkpoint (``RUN_DIR/<agent>/checkpoint``: hand-crafted or learned
features, or SAC) on every train and held-out goal from ``POSES`` start poses each (episode ``i`` of a
goal after ``env.set_seed(EVAL_SEED + i)``: poses no learning-curve evaluation starts from),
with the deterministic policy, the run's episode length and the recipe's success rule and
final distance. It also reads the critic (Q, ACSF's ``psi . w``, the smaller twin): the
``Q gap`` at the last state of each goal's first episode, how much more Q the best action
of a 21 x 21 grid over the action box has than the policy's action, and the success of the
critic-greedy policy (:class:`CriticGreedy`: at every step the action of the policy's and
the grid's with the highest Q; ``GREEDY_POSES`` poses per goal). A policy that stops short
of a goal with a gap near 0 does so where its critic sees nothing better; with a gap, the
critic rates another action higher, and the greedy policy's success says whether acting on
it reaches the goal (the actor lags a right critic) or not (the critic is wrong off the
policy's actions).
Results are saved per run in ``docs/results/per_goal.json`` (checkpoints
are not committed: a run measured once stays on the page); the page groups them by method
(the run name without its ``_s<seed>``): per ring of goals the success rate over seeds and
poses, its standard error over seeds, the mean final distance, then every goal.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import statistics
from pathlib import Path

import torch
from critic_accuracy import critic_q, run_task_weights
from tensordict import TensorDict
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from acsf_torchrl import keys
from acsf_torchrl.envs import REACHER_TEST_GOALS, REACHER_TRAIN_GOALS, make_multigoal_reacher
from acsf_torchrl.evaluation import evaluate_reacher
from acsf_torchrl.modules import FeatureStandardizer
from acsf_torchrl.training.run_state import find_checkpoint, load_agent, load_state

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results" / "per_goal.json"
PAGE = ROOT / "docs" / "results" / "per_goal.md"
POSES, EVAL_SEED = 10, 2000
#: the actions the critic is read at, at the end of an episode: a 21 x 21 grid over [-1, 1]^2
ACTION_GRID = torch.cartesian_prod(torch.linspace(-1, 1, 21), torch.linspace(-1, 1, 21))
#: start poses per goal of the critic-greedy policy (441 critic calls a step: slower)
GREEDY_POSES = 3
SPLITS = {"train": REACHER_TRAIN_GOALS, "held-out": REACHER_TEST_GOALS}


def method_and_seed(run_name: str) -> tuple[str, int]:
    """``"acsf_metric_ln_s2"`` -> ``("acsf_metric_ln", 2)``, or a ``ValueError``.

    Examples:
        >>> method_and_seed("sac_ln_s0")
        ('sac_ln', 0)
    """
    method, sep, seed = run_name.rpartition("_s")
    if not (sep and method and seed.isdigit()):
        raise ValueError(f"run {run_name!r}: expected a learning-benchmark name <method>_s<seed>.")
    return method, int(seed)


class CriticGreedy(TensorDictModuleBase):
    """Acts by the critic alone: the action of ``{pi(s)} + ACTION_GRID`` with the highest Q.

    Q is the smaller twin's (ACSF: ``psi . w(g)``, with the rescaled ``w`` and the dropped
    features' closed-form value where the run standardised its features).
    """

    def __init__(self, actor, loss, w_net, scaler, gamma: float) -> None:
        super().__init__()
        self.in_keys, self.out_keys = [keys.OBSERVATION, keys.GOAL], [keys.ACTION]
        self.actor, self.loss, self.w_net = actor, loss, w_net
        self.scaler, self.gamma = scaler, gamma

    def candidates(self, td: TensorDict) -> tuple[torch.Tensor, torch.Tensor]:
        """At one state ``td``: the policy's action (first) and the grid's, and their Q."""
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            policy_action = self.actor(td.select(*self.in_keys).clone())[keys.ACTION]
        actions = torch.cat([policy_action[None], ACTION_GRID])
        n, goal = actions.shape[0], td[keys.GOAL]
        batch = TensorDict(
            {
                keys.OBSERVATION: td[keys.OBSERVATION].expand(n, -1),
                keys.ACTION: actions,
                keys.GOAL: goal.expand(n, -1),
            },
            [n],
        )
        w, offset = None, 0.0
        if self.w_net is not None:
            w = self.w_net(TensorDict(goal=goal))[keys.TASK_WEIGHTS]
            if self.scaler is not None:
                offset = self.scaler.value_offset(w, self.gamma)
                w = self.scaler.standardize_weights(w)
        return actions, critic_q(self.loss, batch, w, offset)

    def forward(self, td: TensorDict) -> TensorDict:
        actions, q = self.candidates(td)
        td[keys.ACTION] = actions[q.argmax()]
        return td


@torch.no_grad()
def measure(run_dir: Path, *, poses: int = POSES) -> dict:
    """Per goal of each split: success rate and mean final distance over ``poses`` episodes."""
    method_and_seed(run_dir.name)  # refused before any rollout
    agent = "sac" if run_dir.name.startswith("sac") else "acsf"
    ckpt = run_dir / agent / "checkpoint"
    found = find_checkpoint(ckpt)
    if found is None:
        raise FileNotFoundError(f"no checkpoint in {ckpt}")
    state = load_state(found)
    try:
        w_net, phi = run_task_weights(state, agent)
    except ValueError as err:
        raise ValueError(f"run {run_dir.name}: {err}") from None
    settings = state["settings"]
    steps = int(settings["env.max_episode_steps"])
    env = make_multigoal_reacher(
        max_episode_steps=steps, frame_skip=int(settings["env.frame_skip"])
    )
    actor, loss, _ = load_agent(ckpt, action_spec=env.action_spec, task_weights=w_net, phi=phi)
    scaler = state.get("feature_scaler")
    scaler = None if scaler is None else FeatureStandardizer.from_state_dict(scaler)
    gamma = float(state["sizes"]["gamma"])

    greedy = CriticGreedy(actor, loss, w_net, scaler, gamma)

    def q_gap(goal: torch.Tensor) -> float:
        """max over ACTION_GRID of Q(s_T, a) - Q(s_T, pi(s_T)) at the first pose's last state."""
        env.set_seed(EVAL_SEED)
        start = env.reset(TensorDict(goal=goal), set_state=True)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            last = env.rollout(steps, actor, auto_reset=False, tensordict=start)[-1]["next"]
        _, q = greedy.candidates(last.select(*actor.in_keys))
        return float(q[1:].max() - q[0])

    # pose i of a goal after env.set_seed(EVAL_SEED + i): one episode per copy of the goal
    episodes = functools.partial(evaluate_reacher, env, max_steps=steps, seed=EVAL_SEED)
    out = {"frames": state["frames"], "poses": poses, "seed": EVAL_SEED, "splits": {}}
    for split, goals in SPLITS.items():
        rows = []
        for goal in goals:
            m = episodes(actor, goal.expand(poses, -1))
            greedy_success = episodes(greedy, goal.expand(GREEDY_POSES, -1))["success"]
            rows.append(
                {"goal": goal.tolist(), **m, "q_gap": q_gap(goal), "greedy_success": greedy_success}
            )
        out["splits"][split] = rows
    return out


def ring(goal: list[float]) -> float:
    return round(math.hypot(*goal), 2)


def summarise(runs: dict[str, dict]) -> dict[str, dict]:
    """Per method: per (split, ring) and per split the success over seeds and poses, its
    standard error over seeds (None with one seed) and the mean final distance."""
    by_method: dict[str, list[dict]] = {}
    for name, result in sorted(runs.items(), key=lambda item: method_and_seed(item[0])):
        by_method.setdefault(method_and_seed(name)[0], []).append(result)
    table = {}
    for method, results in by_method.items():
        cells = {}
        for split in SPLITS:
            groups = {(split, "all"): lambda row: True}
            for r in sorted({ring(row["goal"]) for row in results[0]["splits"][split]}):
                groups[(split, r)] = lambda row, r=r: ring(row["goal"]) == r
            for key, keep in groups.items():
                per_seed = [[row for row in res["splits"][split] if keep(row)] for res in results]
                success = [statistics.mean(row["success"] for row in rows) for rows in per_seed]
                cells[key] = {
                    "success": statistics.mean(success),
                    "stderr": statistics.stdev(success) / math.sqrt(len(success))
                    if len(success) > 1
                    else None,
                    "final_distance": statistics.mean(
                        row["final_distance"] for rows in per_seed for row in rows
                    ),
                    **{
                        k: statistics.mean(row[k] for rows in per_seed for row in rows)
                        for k in ("q_gap", "greedy_success")
                    },
                }
        first = results[0]
        if bad := [
            r
            for r in results
            if (r["frames"], r["poses"], r["seed"])
            != (first["frames"], first["poses"], first["seed"])
        ]:
            raise ValueError(
                f"method {method!r}: its seeds were measured at different frames, poses or "
                f"evaluation seeds ({[(r['frames'], r['poses'], r['seed']) for r in [first, *bad]]}); "
                "expected one setting per method."
            )
        table[method] = {
            "seeds": len(results),
            **{k: first[k] for k in ("frames", "poses", "seed")},
            "cells": cells,
        }
    return table


def write_page(runs: dict[str, dict], out: Path = PAGE) -> None:
    table = summarise(runs)
    methods = list(table)
    keys_ = list(next(iter(table.values()))["cells"]) if table else []
    lines = [
        "# Success per goal",
        "",
        "Written by `benchmarks/per_goal.py` (its docstring has the method): trained checkpoints",
        "of the learning benchmark's runs, `poses` start poses per goal (seeds from `seed` on),",
        "deterministic policy. A cell is the success rate over seeds and poses, ± its standard",
        "error over seeds where there are several, the mean final distance to the goal `d`",
        "(success: within 0.05 over the last 10 steps), the mean `Q gap` at the first pose's",
        "last state (max over a 21 x 21 action grid of Q minus Q of the policy's action) and",
        "the success of the critic-greedy policy (`greedy`: the highest-Q action of the grid and",
        "the policy's at every step, from the first 3 poses).",
        "",
        "| method | seeds | frames | poses | seed |",
        "|---|---|---|---|---|",
        *(
            f"| {m} | {t['seeds']} | {t['frames'] / 1000:g}k | {t['poses']} | {t['seed']} |"
            for m, t in table.items()
        ),
        "",
        "| split | ring (radius) | " + " | ".join(methods) + " |",
        "|---|---|" + "---|" * len(methods),
    ]
    for split, r in keys_:
        cells = []
        for m in methods:
            c = table[m]["cells"].get((split, r))
            if c is None:
                cells.append("–")
                continue
            err = "" if c["stderr"] is None else f" ± {c['stderr']:.2f}"
            cells.append(
                f"{c['success']:.2f}{err}, d {c['final_distance']:.3f}, gap {c['q_gap']:.3f}, "
                f"greedy {c['greedy_success']:.2f}"
            )
        lines.append(f"| {split} | {r} | " + " | ".join(cells) + " |")
    lines += ["", "## Every goal", ""]
    lines += ["| run | split | goal (x, y) | success | final distance | Q gap | greedy |"]
    lines.append("|---" * 7 + "|")
    for name, result in sorted(runs.items(), key=lambda item: method_and_seed(item[0])):
        for split, rows in result["splits"].items():
            for row in rows:
                x, y = (round(v, 3) + 0.0 for v in row["goal"])  # no "-0.000"
                lines.append(
                    f"| {name} | {split} | ({x:.3f}, {y:.3f}) | {row['success']:.2f} | "
                    f"{row['final_distance']:.3f} | {row['q_gap']:.3f} | {row['greedy_success']:.2f} |"
                )
    out.write_text("\n".join(lines) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="*", type=Path, help="run folders with a checkpoint")
    parser.add_argument("--report-only", action="store_true", help="only rewrite the page")
    args = parser.parse_args()
    if args.report_only == bool(args.runs):
        parser.error("pass run folders, or --report-only alone.")
    torch.set_num_threads(1)
    saved = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    for run_dir in args.runs:
        saved[run_dir.name] = measure(run_dir)
        RESULTS.write_text(json.dumps(saved, indent=1) + "\n")  # each run kept as it finishes
        print(f"measured {run_dir.name}", flush=True)
    write_page(saved)
    print(f"wrote {PAGE}")


if __name__ == "__main__":
    main()
