"""Meta-World reach + door-close, trained jointly: ACSF vs goal-conditioned SAC, success per task.

    python recipes/metaworld_multitask.py                         # ACSF, both tasks jointly
    python recipes/metaworld_multitask.py agent=both              # ACSF then SAC, one plot
    python recipes/metaworld_multitask.py env.tasks=[door-close-v3]  # one task alone
    python recipes/metaworld_multitask.py features=learned features_checkpoint=<phi/w .pt> feature_dim=16

The training loop is the one the reacher recipe runs (:func:`acsf_torchrl.training.loop.train`);
Meta-World's envs, features and evaluation are :func:`acsf_torchrl.training.metaworld.metaworld_setup`,
shared with ``transfer_metaworld.py``.
"""

from __future__ import annotations

import functools
from pathlib import Path

import hydra
from omegaconf import DictConfig

from acsf_torchrl.training.loop import run
from acsf_torchrl.training.metaworld import metaworld_setup


@hydra.main(version_base="1.3", config_path=".", config_name="metaworld_multitask")
def main(cfg: DictConfig) -> None:
    run(cfg, functools.partial(metaworld_setup, recipes=Path(__file__).parent))


if __name__ == "__main__":
    main()
