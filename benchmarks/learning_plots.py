"""Learning-curve PNGs of the learning benchmark (mean over seeds, min-max band), one per table
of ``learning_report.py``."""

from __future__ import annotations

from pathlib import Path

from learning_plan import REACHER_SPLITS, SPLIT_LABEL


def plot(
    results, names: list[str], out: Path, title: str, splits: tuple[str, ...] = REACHER_SPLITS
) -> Path | None:
    """Mean (line) and min-max over seeds (band) of return and success, one column per split."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for n in names if results.get(n)]
    if not names:
        return None
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    for col, split in enumerate(splits):
        for row, metric in enumerate(("return", "success")):
            ax = axes[row][col]
            for name in names:
                seeds = results[name]
                frames = sorted({f for rows in seeds.values() for (f, s) in rows if s == split})
                xs, means, lows, highs, ns = [], [], [], [], []
                for f in frames:
                    vals = [
                        rows[(f, split)][metric] for rows in seeds.values() if (f, split) in rows
                    ]
                    xs.append(f)
                    means.append(sum(vals) / len(vals))
                    lows.append(min(vals))
                    highs.append(max(vals))
                    ns.append(len(vals))
                (line,) = ax.plot(xs, means, marker=".", label=f"{name} (n≤{max(ns)})")
                ax.fill_between(xs, lows, highs, color=line.get_color(), alpha=0.2)
            ax.set_title(f"{SPLIT_LABEL.get(split, split)}: {metric}")
            ax.grid(alpha=0.3)
            if row == 1:
                ax.set_xlabel("frames")
    axes[0][0].legend(fontsize=8)
    fig.suptitle(f"{title} (line: mean over seeds, band: min-max)")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out
