"""Deprecated: the checkpoint io moved to :mod:`acsf_torchrl.checkpoint`.

``from acsf_torchrl.utils import save_checkpoint`` keeps working, with a
``DeprecationWarning``; import from :mod:`acsf_torchrl.checkpoint` instead.
"""

from __future__ import annotations

import warnings

from acsf_torchrl.checkpoint import *  # noqa: F403
from acsf_torchrl.checkpoint import __all__  # noqa: F401

warnings.warn(
    "acsf_torchrl.utils is deprecated: import from acsf_torchrl.checkpoint instead.",
    DeprecationWarning,
    stacklevel=2,
)
