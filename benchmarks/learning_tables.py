"""The learning report's tables: success and return per method and budget, mean ± std over
seeds, and the paper's claims checked on them."""

from __future__ import annotations

import math

from learning_plan import REACHER_SPLITS, SPLIT_LABEL


def mean_at(results, name: str, frames: int, split: str, metric: str = "success"):
    """Mean over the seeds of ``name`` evaluated at ``frames`` on ``split``, and their number."""
    vals = [
        r[(frames, split)][metric] for r in results.get(name, {}).values() if (frames, split) in r
    ]
    return (sum(vals) / len(vals), len(vals)) if vals else (None, 0)


def window_mean(results, name: str, first: int, last: int, split: str, metric: str = "success"):
    """Mean of ``name``'s ``metric`` on ``split`` over every evaluation from ``first`` to ``last``
    frames and over the seeds that reached ``last``, and that number of seeds."""
    seeds = [r for r in results.get(name, {}).values() if (last, split) in r]
    vals = [
        row[metric] for r in seeds for (f, s), row in r.items() if s == split and first <= f <= last
    ]
    return (sum(vals) / len(vals), len(seeds)) if vals else (None, 0)


def stats(values: list[float]) -> tuple[float, float]:
    mean = sum(values) / len(values)
    var = sum((v - mean) ** 2 for v in values) / (len(values) - 1) if len(values) > 1 else 0.0
    return mean, math.sqrt(var)


def cell(values: list[float], digits: int) -> str:
    if not values:
        return "–"
    mean, std = stats(values)
    return f"{mean:.{digits}f} ± {std:.{digits}f}" if len(values) > 1 else f"{mean:.{digits}f}"


def table(
    results, names: list[str], frames: int, splits: tuple[str, ...] = REACHER_SPLITS
) -> list[str]:
    """Markdown rows: return and success per split at ``frames`` (mean ± std over seeds, n)."""
    heads = [f"{SPLIT_LABEL.get(sp, sp)} {m}" for sp in splits for m in ("return", "success")]
    lines = [
        "| method | n (seeds) | " + " | ".join(heads) + " |",
        "|---|---|" + "---|" * len(heads),
    ]
    for name in names:
        seeds = [
            s
            for s, rows in results.get(name, {}).items()
            if all((frames, sp) in rows for sp in splits)
        ]
        if not seeds:
            continue
        rows = results[name]
        cells = [
            cell([rows[s][(frames, split)][metric] for s in seeds], digits)
            for split in splits
            for metric, digits in (("return", 1), ("success", 2))
        ]
        lines.append(
            f"| {name} | {len(seeds)} ({','.join(map(str, sorted(seeds)))}) | "
            + " | ".join(cells)
            + " |"
        )
    return lines if len(lines) > 2 else []


def tables(
    results, names: list[str], report_frames: list[int], splits: tuple[str, ...] = REACHER_SPLITS
) -> list[str]:
    lines = []
    for frames in report_frames:
        rows = table(results, names, frames, splits)
        if rows:
            lines += [f"### {frames / 1000:g}k frames", "", *rows, ""]
    return lines


def agreement(
    results,
    frames: int,
    split: str,
    *,
    wants: str,
    names: tuple[str, str] = ("acsf_handcrafted", "sac"),
) -> list[str]:
    """A claim of the paper on ``split`` checked on the runs of ``names`` (ACSF, SAC) at ``frames``.

    ``wants="equal"``: ACSF should match SAC; ``"better"``: ACSF should beat it. A difference
    counts only when it exceeds the larger of the two spreads over seeds (and at least 0.05
    success or 0.1 return): with 3 seeds a rough screen, not a significance test.
    """

    def summary_of(name: str, metric: str) -> tuple[float, float, int] | None:
        vals = [
            r[(frames, split)][metric]
            for r in results.get(name, {}).values()
            if (frames, split) in r
        ]
        return (*stats(vals), len(vals)) if vals else None

    parts, verdicts, ns = [], [], []
    for metric, floor, digits in (("success", 0.05, 2), ("return", 0.1, 1)):
        a, s = summary_of(names[0], metric), summary_of(names[1], metric)
        if a is None or s is None:
            continue
        diff, tol = a[0] - s[0], max(a[1], s[1], floor)
        verdict = "no resolvable difference"
        if abs(diff) > tol:
            verdict = "ACSF better" if diff > 0 else "SAC better"
        verdicts.append(verdict)
        ns += [a[2], s[2]]
        parts.append(
            f"{metric} ACSF {a[0]:.{digits}f} ± {a[1]:.{digits}f} (n={a[2]}) vs SAC "
            f"{s[0]:.{digits}f} ± {s[1]:.{digits}f} (n={s[2]}): {verdict}"
        )
    if not parts:
        return []
    differences = sorted(set(verdicts) - {"no resolvable difference"})
    if wants == "equal":
        summary = "agrees" if not differences else f"differs ({', '.join(differences)})"
    elif all(v == "ACSF better" for v in verdicts):
        summary = "agrees"
    elif "ACSF better" in verdicts:
        summary = "partly agrees"
    elif "SAC better" in verdicts:
        summary = "disagrees (SAC better)"
    else:
        summary = "not confirmed (no resolvable difference)"
    if min(ns) < 2:
        summary += ", single seed: no spread to judge by"
    where = "" if split in REACHER_SPLITS else f" {split}"
    return [f"  - {frames / 1000:g}k frames{where}: **{summary}**; " + "; ".join(parts) + "."]
