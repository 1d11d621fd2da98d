"""A loss's network run with its parameter TensorDict bound in once, not swapped in per call."""

from __future__ import annotations

import contextlib
import copy
from collections.abc import Iterator

import torch
from tensordict import TensorDictBase
from torch import nn


class BoundModule:
    """A copy of a loss's network with the loss's parameters set in for good.

    A ``LossModule`` keeps each network as a copy on the meta device and swaps its parameter
    TensorDict in for every call (``params.to_module(network)``); on a CPU that swap and its
    undoing cost about 0.1 ms per call, several times per update. Optimisers and target
    updates change ``params``' tensors in place, so a copy of the module holding those very
    tensors computes the same numbers, gradients included, without the swap. The copy is
    made again when ``params``' tensors are replaced (``loss.to(...)``, ``loss.double()``);
    an in-place load (``load_state_dict``) writes into the bound tensors; ``network``'s
    train / eval mode is followed. The copy is no submodule of the loss: no parameter is
    counted twice.
    """

    def __init__(self) -> None:
        self._tensors: tuple = ()
        self._module: nn.Module | None = None

    @contextlib.contextmanager
    def __call__(self, network: nn.Module, params: TensorDictBase) -> Iterator[nn.Module]:
        """``with bound(network, params) as module:`` ``network`` under ``params``."""
        if torch.compiler.is_compiling():  # dynamo traces the swap; a cached module breaks it
            with params.to_module(network, preserve_module_state=False):
                yield network
            return
        tensors = tuple(params.values(True, True))
        if (
            self._module is None
            or len(tensors) != len(self._tensors)
            or any(a is not b for a, b in zip(tensors, self._tensors, strict=True))
        ):
            module = copy.deepcopy(network)
            params.to_module(module)
            self._tensors, self._module = tensors, module
        if self._module.training != network.training:  # network.train() / .eval() reach the copy
            self._module.train(network.training)
        yield self._module
