"""The recipes' tests import the recipe scripts (``recipes/*.py``) and the runner beside them.

Recipes are scripts, not a package: this is the one place their folder (and this one, for
``recipe_runner``) is put on ``sys.path``.
"""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
for folder in (HERE, HERE.parents[1] / "recipes"):
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))
