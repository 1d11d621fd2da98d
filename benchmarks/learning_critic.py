"""The learning report's critic diagnostics: what each critic believes (from the training
logs) and how far it is from the Monte Carlo returns (``critic_accuracy.json`` per run)."""

from __future__ import annotations

import csv
import json
from collections import defaultdict
from pathlib import Path

import learning_results
from learning_plan import METHODS
from learning_tables import cell


def _last_scalar(run_dir: Path, name: str, *, frames: int, window: int = 2000) -> float | None:
    """Mean of a logged training scalar over the last ``window`` frames up to ``frames``."""
    paths = sorted(run_dir.glob(f"logs/*/scalars/train/{name}.csv"))
    if not paths:
        return None
    with paths[0].open() as f:
        rows = [(int(float(r[0])), float(r[1])) for r in csv.reader(f) if r]
    tail = [v for step, v in rows if frames - window < step <= frames]
    return sum(tail) / len(tail) if tail else None


def critic_values(names: list[str], frames: int) -> dict[str, dict[str, list[float]]]:
    """Per method, one entry per seed: the critic's value estimate ``-loss_actor``, alpha,
    entropy and the bound ``alpha * H / (1 - gamma)``, averaged over the last 2k frames
    before ``frames`` (from the recipe's CSV logs)."""
    out: dict[str, dict[str, list[float]]] = {}
    for name in names:
        vals: dict[str, list[float]] = defaultdict(list)
        for _, run_dir in learning_results.seed_dirs(name):
            agent_dir = run_dir / METHODS[name].agent
            got = {
                k: _last_scalar(agent_dir, k, frames=frames)
                for k in ("loss_actor", "alpha", "entropy")
            }
            if all(v is not None for v in got.values()):
                vals["q"].append(-got["loss_actor"])
                vals["alpha"].append(got["alpha"])
                vals["entropy"].append(got["entropy"])
                vals["bound"].append(got["alpha"] * got["entropy"] / (1 - 0.99))
        if vals:
            out[name] = dict(vals)
    return out


def critic_diagnostics(values: dict[str, dict[str, list[float]]]) -> list[str]:
    """The critic's own value estimate at the end, against what rewards <= 0 allow.

    ``-loss_actor = Q(s, pi(s)) - alpha * log pi`` is logged by both losses; rewards are
    ``-||finger - goal||^2 <= 0``, so the soft Q is at most the entropy bonus
    ``alpha * H / (1 - gamma)``: an estimate far above that is overestimation.
    """
    if not values:
        return []
    lines = [
        "| method | n | -loss_actor (≈ Q + alpha H) | alpha | entropy H | bound alpha H / (1 - gamma) |",
        "|---|---|---|---|---|---|",
    ]
    for name, v in values.items():
        lines.append(
            f"| {name} | {len(v['q'])} | {cell(v['q'], 2)} | {cell(v['alpha'], 4)} | "
            f"{cell(v['entropy'], 2)} | {cell(v['bound'], 2)} |"
        )
    return lines


def overestimation_note(values: dict[str, dict[str, list[float]]]) -> list[str]:
    """Names the methods whose critics sit far above the bound (by more than 0.5 on average)."""

    def excess(v: dict[str, list[float]]) -> float:
        return sum(q - b for q, b in zip(v["q"], v["bound"], strict=True)) / len(v["q"])

    over = [n for n, v in values.items() if excess(v) > 0.5]
    if not over:
        return []
    fine = [n for n in values if n not in over]
    return [
        "Overestimation: the value estimates of "
        + ", ".join(f"`{n}` (n={len(values[n]['q'])})" for n in over)
        + " lie far above what rewards `<= 0` allow, while "
        + (
            ", ".join(f"`{n}`" for n in fine) + " stay near the bound."
            if fine
            else "no other method has logs at this budget."
        ),
        "Why, measured in [critic accuracy](critic_accuracy.md): the paper's twin rule",
        "chooses by a component Q hardly depends on ([concepts: which twin builds the",
        "target](../concepts.md#the-options-and-why-they-differ)).",
        "",
    ]


def critic_error(name: str, frames: int = 100_000) -> float | None:
    """Mean ``|Q - MC|`` over splits and seeds of ``name`` (``critic_accuracy.json`` files),
    of the agents measured after ``frames`` (a seed stopped earlier is left out)."""
    errs = []
    for _, run_dir in learning_results.seed_dirs(name):
        path = run_dir / "critic_accuracy.json"
        if path.is_file():
            got = json.loads(path.read_text())
            if got.get("frames", frames) == frames:
                errs += [s["abs_err"] for s in got["splits"].values()]
    return sum(errs) / len(errs) if errs else None
