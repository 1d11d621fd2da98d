"""Actor-Critic Successor Features as TorchRL components.

Subpackages: :mod:`acsf_torchrl.envs` (environments, transforms, experts),
:mod:`acsf_torchrl.modules` (phi, w, psi, actor), :mod:`acsf_torchrl.objectives`
(the SF-SAC loss); key names in :mod:`acsf_torchrl.keys`.
"""

from __future__ import annotations

__version__ = "0.1.0"
