"""The command line the benchmarks that run a plan of recipe runs share (``learning.py``,
``halfcheetah.py``): rewrite the report only, list the plan, or a dry run of tiny runs."""

from __future__ import annotations

import argparse


def plan_parser(doc: str, *, dry_run: str) -> argparse.ArgumentParser:
    """A parser with ``--report-only``, ``--list`` and ``--dry-run FRAMES`` (``dry_run``: its help),
    ``doc`` (the script's docstring, its usage lines kept as written) as its description."""
    parser = argparse.ArgumentParser(
        description=doc, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--report-only", action="store_true", help="only rewrite the report")
    parser.add_argument("--list", action="store_true", help="print the plan and progress")
    parser.add_argument("--dry-run", type=int, default=None, metavar="FRAMES", help=dry_run)
    return parser
