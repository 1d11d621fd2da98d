"""Runs ``recipes/multigoal_reacher.py`` with a training env whose reward turns NaN (a robustness case).

    python robustness_nan_env.py nan_after=<steps> <hydra overrides...>

After ``<steps>`` steps of the training env (the one the recipe seeds; its evaluation envs
are left healthy) every reward is NaN: a broken env or reward function. The recipe itself
is unchanged: only the env factory ``make_multigoal_reacher`` is wrapped.
"""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

import torch
from torchrl.envs import Transform, TransformedEnv

import acsf_torchrl.envs
import acsf_torchrl.envs.reacher

RECIPE = Path(__file__).resolve().parents[1] / "recipes" / "multigoal_reacher.py"


class NaNRewardAfter(Transform):
    """Makes every reward NaN after ``steps`` env steps."""

    def __init__(self, steps: int):
        super().__init__()
        self.steps, self.seen = steps, 0

    def _step(self, tensordict, next_tensordict):
        self.seen += 1
        if self.seen > self.steps:
            next_tensordict.set("reward", torch.full_like(next_tensordict["reward"], float("nan")))
        return next_tensordict


def main() -> None:
    (arg,) = [a for a in sys.argv[1:] if a.startswith("nan_after=")]
    steps = int(arg.removeprefix("nan_after="))
    make = acsf_torchrl.envs.make_multigoal_reacher

    def make_broken(*args, seed=None, **kwargs):
        env = make(*args, seed=seed, **kwargs)
        # the recipe seeds its training env; evaluation envs get seed=None
        return env if seed is None else TransformedEnv(env, NaNRewardAfter(steps))

    # both homes of the name: the recipe (or the package's training loop) may import either
    acsf_torchrl.envs.make_multigoal_reacher = make_broken
    acsf_torchrl.envs.reacher.make_multigoal_reacher = make_broken
    sys.argv = [str(RECIPE), *(a for a in sys.argv[1:] if a != arg)]
    runpy.run_path(sys.argv[0], run_name="__main__")


if __name__ == "__main__":
    main()
