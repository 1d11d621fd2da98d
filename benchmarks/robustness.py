"""Runs every hostile case of ``robustness_cases.py`` and writes ``docs/results/robustness.md``.

    PYTHONPATH=. MUJOCO_GL=disable python benchmarks/robustness.py

One row per case: what was tried, the outcome category it got and the message it got.
The cases are the ones ``tests/benchmarks/test_robustness.py`` checks. Exits 1 when a
case gets another outcome than the catalogue expects (the page is written all the same).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from collections import Counter
from pathlib import Path

import torch

from benchmarks.robustness_actions import BAD, CATEGORIES, ROOT, Outcome, Workspace
from benchmarks.robustness_cases import CASES, Case

PAGE = ROOT / "docs" / "results" / "robustness.md"
GROUPS = {
    "api": "Bad inputs to the public API",
    "config": "Config values (the recipe's command line)",
    "checkpoint": "Damaged checkpoints (`resume=true` on a finished tiny run) and data files",
    "training": "NaN in training",
}
MAX_MESSAGE = 400


def cell(text: str, scratch: Path) -> str:
    """One table cell: scratch paths shortened, pipes escaped, one line."""
    text = " ".join(text.replace(str(scratch), "<tmp>").split())
    if len(text) > MAX_MESSAGE:
        text = text[: MAX_MESSAGE - 3] + "..."
    return text.replace("|", "\\|")


def report(results: list[tuple[Case, Outcome]], scratch: Path) -> str:
    counts = Counter(outcome.category for _, outcome in results)
    summary = ", ".join(f"{counts[c]} {c}" for c in CATEGORIES)
    lines = [
        "# Robustness: the hostile cases of issue 15 and what they get now",
        "",
        "Written by `benchmarks/robustness.py` from the case catalogue "
        "`benchmarks/robustness_cases.py`; `tests/benchmarks/test_robustness.py` runs the "
        "same cases and asserts each outcome. Recipe cases run `recipes/multigoal_reacher.py` "
        "through its command line on tiny sizes; `<tmp>` is the scratch folder of the run.",
        "",
        "Outcomes: **clear error** (refused, naming the value and what was expected), "
        "**answer + warning**, **correct result** (a legitimate input, handled), "
        "**refused + fallback** (a damaged checkpoint refused by name, `checkpoint.old` "
        "resumed), **confusing error** (stopped, but the message does not say what is wrong), "
        "and the three that must not occur: **silent garbage**, **data lost**, **code execution**.",
        "",
        f"**{len(results)} cases: {summary}.**",
    ]
    for group, title in GROUPS.items():
        lines += [
            "",
            f"## {title}",
            "",
            "| case | tried | outcome | message |",
            "|---|---|---|---|",
        ]
        for case, outcome in results:
            if case.group == group:
                message = cell(outcome.message, scratch)
                if case.note:
                    message += f" *({cell(case.note, scratch)})*"
                lines.append(
                    f"| `{case.name}` | {cell(case.tried, scratch)} | {outcome.category} | {message} |"
                )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=PAGE, help="the page to write")
    args = parser.parse_args()
    torch.set_num_threads(1)  # tiny nets on a shared 2-core machine
    results = []
    with tempfile.TemporaryDirectory() as scratch:
        workspace = Workspace(Path(scratch))
        for case in CASES:
            outcome = case.run(workspace)
            mark = "ok" if outcome.category == case.expected else f"EXPECTED {case.expected}"
            print(f"{case.name:32s} {outcome.category:18s} {mark}", flush=True)
            results.append((case, outcome))
        args.out.write_text(report(results, Path(scratch)))
    print(f"wrote {args.out}")
    bad = [c.name for c, o in results if o.category in BAD or o.category != c.expected]
    if bad:
        print("unexpected outcomes: " + ", ".join(bad), file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
