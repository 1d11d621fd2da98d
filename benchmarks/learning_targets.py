"""The recipe default's targets (issue 13), each checked on the learning runs' mean success over
seeds and on ``critic_accuracy.md``'s critic error: one list per pair of ACSF and SAC methods."""

from __future__ import annotations

import statistics

from learning_critic import critic_error
from learning_plan import REACHER_SPLITS, SPLIT_LABEL
from learning_tables import mean_at

# success means over seeds are sums of 1/(12 k)ths (k poses per goal): ties come out of another
# summation order a few ulps apart, and are ties
TIE = 1e-9
#: the seeds the targets are judged on (the issue's 3); more seeds of a method show in its tables
TARGET_SEEDS = (0, 1, 2)
#: the seeds the default's targets are read on again, once all of them reach 100k (stage 35)
MORE_SEEDS = (0, 1, 2, 3, 4)


def at_least(a: float, b: float) -> bool:
    """``a >= b`` with equal means (within :data:`TIE`) counted as ties."""
    return a >= b - TIE


def gap_in_se(results, acsf: str, sac: str, frames: int, split: str = "test") -> float | None:
    """``acsf``'s mean minus ``sac``'s at ``frames``, in standard errors of that difference (the
    seeds' sample variances); None with fewer than 2 seeds or no spread in either."""
    a, b = (
        [r[(frames, split)]["success"] for r in results.get(n, {}).values() if (frames, split) in r]
        for n in (acsf, sac)
    )
    if len(a) < 2 or len(b) < 2:
        return None
    se2 = sum(statistics.variance(v) / len(v) for v in (a, b))
    return (statistics.fmean(a) - statistics.fmean(b)) / se2**0.5 if se2 > 0 else None


def _below(results, acsf: str, sac: str, f: int, a: float, b: float) -> str:
    gap = gap_in_se(results, acsf, sac, f)
    return f"{f // 1000}k ({a:.2f} vs {b:.2f}" + ("" if gap is None else f", {-gap:.1f} SE") + ")"


def targets(
    results, acsf: str, sac: str, learned: tuple[str, ...], *, seeds: tuple[int, ...] = TARGET_SEEDS
) -> list[str]:
    """The default's targets (mean success over ``seeds``), each met or missed, with its
    numbers."""
    results = {n: {s: r for s, r in v.items() if s in seeds} for n, v in results.items()}

    def at(name, frames, split):
        return mean_at(results, name, frames, split)

    lines = []

    def check(label: str, ok: bool | None, detail: str) -> None:
        verdict = "not measured yet" if ok is None else ("met" if ok else "**missed**")
        lines.append(f"- {label}: {verdict}{' (' + detail + ')' if detail else ''}.")

    for frames in (50_000, 100_000):
        (a, na), (b, nb) = at(acsf, frames, "train"), at(sac, frames, "train")
        ok = None if a is None or b is None else at_least(a, b)
        detail = "" if ok is None else f"{a:.2f} (n={na}) vs {b:.2f} (n={nb})"
        check(f"train-goal success at {frames // 1000}k >= `{sac}`'s", ok, detail)
    evals = sorted({f for r in results.get(acsf, {}).values() for (f, sp) in r if sp == "test"})
    evals = [f for f in evals if 10_000 <= f <= 100_000 and at(sac, f, "test")[0] is not None]
    pairs = [(f, at(acsf, f, "test")[0], at(sac, f, "test")[0]) for f in evals]
    worse = [(f, a, b) for f, a, b in pairs if not at_least(a, b)]
    # the rest of the evaluations beside the ones below: whether the misses are a trend
    rest = (
        f"; above at {sum(not at_least(b, a) for _, a, b in pairs)},"
        f" equal at {sum(at_least(a, b) and at_least(b, a) for _, a, b in pairs)};"
        f" mean over the {len(pairs)}: {sum(a for _, a, _ in pairs) / len(pairs):.3f} vs "
        f"{sum(b for *_, b in pairs) / len(pairs):.3f}"
        if pairs
        else ""
    )
    check(
        f"held-out success >= `{sac}`'s at every evaluation from 10k to 100k",
        None if not evals or evals[-1] < 100_000 else not worse,
        f"{len(evals)} evaluations, up to {evals[-1] // 1000}k; below at "
        + (", ".join(_below(results, acsf, sac, f, a, b) for f, a, b in worse) or "none")
        + rest
        if evals
        else "",
    )
    a, n = at(acsf, 100_000, "test")
    check(
        "held-out success at 100k >= 0.9",
        None if a is None else a >= 0.9,
        "" if a is None else f"{a:.2f} (n={n})",
    )
    for split in REACHER_SPLITS:
        frames = sorted({f for r in results.get(acsf, {}).values() for (f, sp) in r if sp == split})
        final, n = at(acsf, 100_000, split)
        best = max((at(acsf, f, split)[0] for f in frames if f < 100_000), default=None)
        ok = None if final is None or best is None else at_least(final, best - 0.1)
        detail = "" if ok is None else f"{final:.2f} at 100k, best before {best:.2f} (n={n})"
        check(
            f"no decay on {SPLIT_LABEL[split]} goals (100k within 0.1 of the best before)",
            ok,
            detail,
        )
    for name in learned:
        (a, na), (b, nb) = at(name, 100_000, "test"), at(sac, 100_000, "test")
        ok = None if a is None or b is None else at_least(a, b)
        detail = "" if ok is None else f"{a:.2f} (n={na}) vs {b:.2f} (n={nb})"
        check(f"learned features (`{name}`): held-out success at 100k >= `{sac}`'s", ok, detail)
    ea, eb = critic_error(acsf), critic_error(sac)
    ok = None if ea is None or eb is None else ea <= 2 * eb
    detail = "" if ok is None else f"mean abs(Q - MC) {ea:.2f} vs {eb:.2f}, `critic_accuracy.md`"
    check(f"critic error at 100k at most 2x `{sac}`'s", ok, detail)
    return lines
