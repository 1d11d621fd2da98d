"""The page ``critic_accuracy.py`` writes, ``docs/results/critic_accuracy.md``, from the numbers it
saved per run (``<run>/critic_accuracy.json``): the tables, each with the text that reads it.
"""

from __future__ import annotations

import statistics
from pathlib import Path

from critic_accuracy import FEATURE_NAMES, HORIZON, STATES, polyak_reach


def write_report(results: dict[str, dict], out: Path) -> None:
    lines = [
        "# Critic accuracy",
        "",
        "Written by `benchmarks/critic_accuracy.py` (see its docstring for the method). Trained",
        "agents of the learning benchmark (`benchmarks/runs/`), stochastic policy, one rollout",
        f"of {HORIZON} steps per goal, the first {STATES} states each. `Q` is what the actor",
        "maximises (the smaller twin); `MC` the discounted soft return that followed.",
        "",
        "`same twin`: how often the paper's rule (lower mean of psi) picks the lower-Q twin",
        "(0.5 = a coin flip for Q).",
        "",
        "`corr within goals`: the mean over goals of corr(Q, MC) over each goal's states, blind",
        "to a bias per goal (the pooled corr counts it); `level per goal`: the mean over goals",
        "of abs(mean of Q - MC over the goal's states), the part of `mean abs(Q - MC)` that is a",
        "bias per goal (equal to it when all of the error is); – where the run was measured",
        "before they were.",
        "",
        "| run | frames | features | twin rule | entropy in | split | mean Q | mean MC | mean abs(Q - MC) | level per goal | corr(Q, MC) over states | corr within goals | same twin |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in results.items():
        for split, s in r["splits"].items():
            lines.append(
                f"| {name}{' *' if 'source' in r else ''} | {r['frames'] / 1000:g}k | {r['features']} | {r['twin_rule']} | {r['entropy_in']} | {split} | "
                f"{s['q_hat']:.2f} | {s['q_mc']:.2f} | {s['abs_err']:.2f} | "
                + (f"{s['goal_level']:.2f} | " if "goal_level" in s else "– | ")
                + f"{s['corr']:.2f} | "
                + (f"{s['corr_within']:.2f} | " if "corr_within" in s else "– | ")
                + (f"{s['twin_agreement']:.2f} |" if "twin_agreement" in s else "– |")
            )
    acsf = {n: r for n, r in results.items() if "psi_abs_err" in next(iter(r["splits"].values()))}
    if acsf:
        lines += [
            "",
            "## psi per feature (hand-crafted features, eq. 8)",
            "",
            "Mean abs(psi_d - MC_d) per feature (of the features psi learns: standardised ones",
            "where the run standardised them); `scale` is `sum psi_d^2 / sum psi_d MC_d` over all",
            "states, the `c` of `psi_d = c E[MC_d]` (fitted as MC on psi, so the noise of single",
            "returns does not bias it; 1: the right scale; below 1: psi lags its bootstrapped target).",
            "`psi_1` is the constant feature's successor feature (exact: 1 / (1 - gamma); \"closed",
            'form" where the run dropped the constant), next to what Polyak-averaged bootstrapping',
            "from 0 reaches after the run's updates at its tau; `abs(Q - MC), psi_1 exact`: the",
            "critic's error with psi_1 set to its exact value in both twins; `..., psi_1 one`: with",
            "psi_1 set to its mean over the train goals' states, the same for every goal (– where",
            "not measured).",
            "",
            "| run | split | "
            + " | ".join(f"err {f}" for f in FEATURE_NAMES)
            + " | "
            + " | ".join(f"scale {f}" for f in FEATURE_NAMES[1:])
            + " | psi_1 | exact | Polyak after U updates | abs(Q - MC), psi_1 exact | ..., psi_1 one |",
            "|---|---|" + "---|" * (2 * len(FEATURE_NAMES) - 1) + "---|---|---|---|---|",
        ]
        cell = lambda v, fmt: "–" if v is None else format(v, fmt)  # noqa: E731
        for name, r in acsf.items():
            for split, s in r["splits"].items():
                errs = " | ".join(cell(e, ".2f") for e in s["psi_abs_err"])
                slopes = s.get("psi_scale", [None] * len(FEATURE_NAMES))[1:]
                psi_1 = "closed form" if s["psi_1"] is None else f"{s['psi_1']:.1f}"
                lines.append(
                    f"| {name}{' *' if 'source' in r else ''} | {split} | {errs} | "
                    f"{' | '.join(cell(v, '.2f') for v in slopes)} | {psi_1} | "
                    f"{1 / (1 - r['gamma']):.1f} | "
                    f"{polyak_reach(r['updates'], r['gamma'], r.get('tau', 0.005)):.1f} "
                    f"(U = {r['updates']}, tau {r.get('tau', 0.005):g}) | "
                    f"{cell(s.get('abs_err_exact_1'), '.2f')} | "
                    f"{cell(s.get('abs_err_same_1'), '.2f')} |"
                )
    lines += level_by_radius(results) + level_by_part(results) + lagged_offset(results)
    sources = sorted({r["source"] for r in results.values() if "source" in r})
    if sources:
        lines += ["", *(f"\\* {source}." for source in sources)]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")


def level_by_radius(results: dict[str, dict]) -> list[str]:
    """A table of the mean of Q - MC over the goals of each radius, for the runs measured so."""
    rows = {n: r for n, r in results.items() if "goal_bias" in next(iter(r["splits"].values()))}
    if not rows:
        return []
    radii = sorted(
        {x for r in rows.values() for s in r["splits"].values() for x in s["goal_radius"]}
    )
    lines = [
        "",
        "## The level per goal, by the goal's radius",
        "",
        "Mean over the goals of one radius (`||g||`, the train goals at 0.10 and 0.18) of the",
        "mean of Q - MC over their states: eq. 8 weighs `psi_1` by `-||g||^2`, so an error of",
        "`psi_1` that the features of a fixed weight (`||mu||^2`, `psi_H`) make up for at the",
        "train radii comes back in proportion to how far `||g||^2` is from theirs.",
        "",
        "| run | split | " + " | ".join(f"r = {x:.2f}" for x in radii) + " |",
        "|---|---|" + "---|" * len(radii),
    ]
    for name, r in rows.items():
        for split, s in r["splits"].items():
            by = {x: [] for x in radii}
            for x, b in zip(s["goal_radius"], s["goal_bias"], strict=True):
                by[x].append(b)
            cells = " | ".join(f"{statistics.mean(v):+.2f}" if v else "" for v in by.values())
            lines.append(f"| {name} | {split} | {cells} |")
    return lines


def level_by_part(results: dict[str, dict]) -> list[str]:
    """A table of each psi component's share of the level per goal, for the runs measured so."""
    rows = {n: r for n, r in results.items() if "level_parts" in next(iter(r["splits"].values()))}
    if not rows:
        return []
    lines = [
        "",
        "## The level per goal, part by part (hand-crafted features, `entropy_in=separate`)",
        "",
        "`Q - MC = sum_d w_d (psi_d - MC_d) + (psi_H - MC_H)` for the twin `Q` takes: per",
        "component, the mean over goals of abs(its per-goal mean over the goal's states), beside",
        "the `level per goal` of `Q` itself. Parts much larger than the level cancel each other:",
        "eq. 8 weighs `||mu||^2` by -1 and `psi_H` by 1 for every goal, so a loss that sees only",
        "`Q` (`loss.entropy_loss=in_q`) lets the two drift by opposite amounts on the train",
        "goals, and they need not cancel on the held-out ones (`loss.entropy_loss=own` regresses",
        "`psi_H` on its own). A dropped constant feature's closed form is no part (its error is",
        "the Monte Carlo sum's truncation, near 0).",
        "",
        "| run | split | level per goal | " + " | ".join(FEATURE_NAMES) + " | psi_H |",
        "|---|---|---|" + "---|" * (len(FEATURE_NAMES) + 1),
    ]
    cell = lambda v: "–" if v is None else f"{v:.2f}"  # noqa: E731
    for name, r in rows.items():
        for split, s in r["splits"].items():
            parts = " | ".join(cell(v) for v in s["level_parts"])
            lines.append(f"| {name} | {split} | {s['goal_level']:.2f} | {parts} |")
    return lines


def lagged_offset(results: dict[str, dict]) -> list[str]:
    """A table of the error with the closed-form part lagging as the learned parts do."""
    rows = {
        n: r
        for n, r in results.items()
        if "abs_err_lagged_offset" in next(iter(r["splits"].values()))
    }
    if not rows:
        return []
    lines = [
        "",
        "## The closed form against the learned parts' lag (standardised features)",
        "",
        "With a `FeatureStandardizer`, `Q = psi' . w' + c(g)`: `c(g) = loc . w / (1 - gamma)` is",
        "the closed-form successor value of the features' offset (a dropped constant's in it), one",
        "number per goal, the same for every state and action (so neither the actor's gradient,",
        "nor the twin the loss takes, nor GPI's choice among policies for one `w` depends on it).",
        "psi' is bootstrapped from 0 towards its fixed point and reaches a fraction `reach` of it,",
        "`tau (1 - gamma)` per update (Polyak's recursion, the `Polyak after U updates` column",
        "above); `c(g)` is exact from the start. Where the learned part lags and `c(g)` does not,",
        "`Q`'s per-goal level is off by about `(reach - 1)` times the learned part's value. `c(g)",
        "lagged`: the same readings with `c(g)` times `reach`, the whole of `Q` lagging alike, as",
        "SAC's one output does.",
        "",
        "| run | split | tau | reach | mean abs(Q - MC) | ..., c(g) lagged | level per goal | ..., c(g) lagged |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, r in rows.items():
        reach = polyak_reach(r["updates"], r["gamma"], r["tau"]) * (1 - r["gamma"])
        for split, s in r["splits"].items():
            lines.append(
                f"| {name} | {split} | {r['tau']:g} | {reach:.3f} | {s['abs_err']:.2f} | "
                f"{s['abs_err_lagged_offset']:.2f} | {s['goal_level']:.2f} | "
                f"{s['goal_level_lagged_offset']:.2f} |"
            )
    return lines
