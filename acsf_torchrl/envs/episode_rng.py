"""The RNG states that drew the current episode, so that a resumed run redraws it."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.envs import Transform

__all__ = ["EpisodeRNGTransform"]

# a torch.Generator, or a function returning a numpy Generator (gymnasium replaces its
# ``np_random`` when reseeded, so it is looked up at every use)
RNG = torch.Generator | Callable[[], np.random.Generator]


class EpisodeRNGTransform(Transform):
    """Keeps the states of an env's RNGs as they were before the last reset drew the episode.

    An episode's initial state comes from RNGs stepped at reset (a gymnasium env's
    ``np_random``, the generator of a :class:`~acsf_torchrl.envs.TaskWeightsTransform`, ...).
    A checkpoint written between episodes has already drawn the next one; given to a new env
    by :meth:`set_rng_state`, :meth:`get_rng_state` makes its first reset draw that same
    episode, as the reacher's own
    :meth:`~acsf_torchrl.envs.reacher.MultiGoalReacherEnv.get_rng_state` does. Put it last in
    the env's transforms, so that every draw of a reset has happened when it reads them.

    Args:
        rngs: name -> a ``torch.Generator``, or a function returning a numpy ``Generator``.

    Examples:
        >>> from torchrl.envs import TransformedEnv, Compose
        >>> from torchrl.testing.mocking_classes import ContinuousActionVecMockEnv
        >>> from acsf_torchrl.envs import TaskWeightsTransform
        >>> def make(seed):
        ...     draws = torch.Generator().manual_seed(seed)
        ...     return TransformedEnv(ContinuousActionVecMockEnv(), Compose(
        ...         TaskWeightsTransform([[1.0], [2.0], [3.0], [4.0]], generator=draws),
        ...         EpisodeRNGTransform({"task_weights": draws})))
        >>> env = make(0)
        >>> firsts = [env.reset()["task_weights"] for _ in range(3)]
        >>> other = make(5)
        >>> other.transform[-1].set_rng_state(env.transform[-1].get_rng_state())
        >>> torch.equal(other.reset()["task_weights"], firsts[-1])
        True
    """

    def __init__(self, rngs: Mapping[str, RNG]):
        super().__init__(in_keys=[], out_keys=[])
        for name, rng in rngs.items():
            if not (isinstance(rng, torch.Generator) or callable(rng)):
                raise TypeError(
                    f"rngs[{name!r}] is a {type(rng).__name__}: expected a torch.Generator or a "
                    "function returning a numpy Generator."
                )
        self.rngs = dict(rngs)
        self._before: dict[str, Any] | None = None
        self._after: dict[str, Any] | None = None

    def _read(self) -> dict[str, Any]:
        return {
            name: rng.get_state() if isinstance(rng, torch.Generator) else rng().bit_generator.state
            for name, rng in self.rngs.items()
        }

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase):
        # nothing draws between resets: the state after one is the state the next one starts from
        self._before, self._after = self._after, self._read()
        return tensordict_reset

    def get_rng_state(self) -> dict[str, Any]:
        """The RNG states before the last reset (now, before any): tensors and plain values."""
        return self._before if self._before is not None else self._read()

    def set_rng_state(self, state: Mapping[str, Any]) -> None:
        """Sets every RNG to ``state`` (from :meth:`get_rng_state`): the next reset redraws."""
        if set(state) != set(self.rngs):
            raise ValueError(
                f"an RNG state for {sorted(state)} but this env's RNGs are {sorted(self.rngs)}."
            )
        for name, rng in self.rngs.items():
            if isinstance(rng, torch.Generator):
                rng.set_state(state[name])
            else:
                rng().bit_generator.state = state[name]
        self._before, self._after = None, dict(state)
