"""The benchmarks' tests import the benchmark scripts (``benchmarks/*.py``), which import each
other as ``python benchmarks/<script>.py`` lets them (their folder is ``sys.path[0]``): this is
the one place that folder is put on ``sys.path`` for the tests.
"""

import sys
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"
if str(BENCHMARKS) not in sys.path:
    sys.path.insert(0, str(BENCHMARKS))
