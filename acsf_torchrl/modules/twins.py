"""Twin critics in one batched pass: ``n`` stacked parameter sets of one MLP, one matmul per layer.

TorchRL's actor-critic losses keep their ``num_qvalue_nets`` critics as one network and a
parameter TensorDict stacked along a first dimension of size ``n``, and run them with
``vmap`` (or a Python loop, ``deactivate_vmap=True``). Either pays, per call, for swapping
the parameters into the module and for TensorDict bookkeeping: on a CPU at hidden 256 that
costs more than the matmuls (`docs/results/profile.md`). For the critics this package builds
(an MLP of ``Linear``, ``LayerNorm`` and elementwise activations) the same numbers come from
one ``baddbmm`` per layer on the stacked weights: :func:`stacked_forward`.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase
from torch import nn
from torch.nn import functional as F
from torchrl.modules import MLP

from acsf_torchrl.modules.input_mlp import InputMLP
from acsf_torchrl.modules.psi_baseline import BaselinedMLP

__all__ = ["ELEMENTWISE", "stacked_forward"]

#: activations applied entry by entry, hence the same on ``[n, N, h]`` as on each ``[N, h]``
ELEMENTWISE = (
    nn.ReLU,
    nn.Tanh,
    nn.ELU,
    nn.SiLU,
    nn.GELU,
    nn.LeakyReLU,
    nn.Mish,
    nn.Sigmoid,
    nn.Softplus,
    nn.Identity,
)

StackedForward = Callable[[TensorDictBase, TensorDictBase], TensorDictBase]


def _supported_layers(module: nn.Module) -> bool:
    if not isinstance(module, nn.Sequential) or getattr(module, "_reshape_out", False):
        return False
    for layer in module:
        if isinstance(layer, nn.LayerNorm):
            if len(layer.normalized_shape) != 1 or (
                layer.bias is None and layer.weight is not None
            ):
                return False
        elif not isinstance(layer, (nn.Linear, *ELEMENTWISE)):
            return False
    return True


def _concat(inputs: list[torch.Tensor]) -> torch.Tensor:
    return torch.cat(inputs, -1) if len(inputs) > 1 else inputs[0]


def stacked_forward(network: TensorDictModuleBase) -> StackedForward | None:
    """``f(tensordict, params) -> TensorDict``: ``network`` under each of ``params``'s ``n`` sets.

    ``params`` is ``network``'s parameter TensorDict stacked along a first dimension of size
    ``n`` (TorchRL's ``<name>_params`` of a loss with ``num_qvalue_nets=n``, detached or
    not); the result holds ``network``'s output key, shaped ``[n, *B, out]``, as
    ``vmap(network, (None, 0))`` would give it, gradients flowing to ``params`` and to the
    inputs. Supported: a :class:`~tensordict.nn.TensorDictModule` (not a subclass that
    changes ``forward``) with one output key around a TorchRL ``MLP`` (its inputs
    concatenated; an :class:`~acsf_torchrl.modules.input_mlp.InputMLP` prepares them its
    way; a :class:`~acsf_torchrl.modules.psi_baseline.BaselinedMLP` adds its baseline) or an
    ``nn.Sequential`` reading one key, made of ``Linear``,
    ``LayerNorm`` (one normalised dimension) and :data:`ELEMENTWISE` activations. Returns
    ``None`` for any other network: the caller keeps TorchRL's ``vmap``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from tensordict.nn import TensorDictModule
        >>> from torchrl.modules import MLP
        >>> def critic():
        ...     mlp = MLP(in_features=5, out_features=1, num_cells=[8], activation_class=torch.nn.ReLU)
        ...     return TensorDictModule(
        ...         mlp, in_keys=["observation", "action"], out_keys=["state_action_value"]
        ...     )
        >>> q = critic()
        >>> twins = TensorDict.from_modules(q, critic())  # as a loss stacks num_qvalue_nets=2
        >>> td = TensorDict({"observation": torch.randn(4, 3), "action": torch.randn(4, 2)}, [4])
        >>> out = stacked_forward(q)(td, twins)
        >>> out["state_action_value"].shape
        torch.Size([2, 4, 1])
        >>> with twins[1].to_module(q):
        ...     torch.allclose(out["state_action_value"][1], q(td.copy())["state_action_value"])
        True
    """
    if not isinstance(network, TensorDictModule) or len(network.out_keys) != 1:
        return None
    if type(network).forward is not TensorDictModule.forward:
        return None
    module, baseline, head, prefix = network.module, None, None, ("module",)
    if isinstance(module, BaselinedMLP):  # the MLP's pass, its head, then its baseline added
        module, baseline, head = module.mlp, module.baseline, module.head
        prefix = ("module", "mlp")
    if not _supported_layers(module):
        return None
    if len(network.in_keys) > 1 and not isinstance(module, MLP):
        return None  # only TorchRL's MLP concatenates several inputs
    in_keys, out_key = list(network.in_keys), network.out_keys[0]
    # inputs prepared as the module does; its standardising buffers read from each set in params
    # (a loss may keep the module's own on the meta device)
    raw_inputs = module.raw_inputs if isinstance(module, InputMLP) else _concat
    standardize = isinstance(module, InputMLP) and module.standardize
    # each layer's kind decided once here, not per call (this runs in every update)
    layers = [
        (
            "linear"
            if isinstance(layer, nn.Linear)
            else "layer_norm"
            if isinstance(layer, nn.LayerNorm)
            else "elementwise",
            (*prefix, name),
            layer,
        )
        for name, layer in module.named_children()
    ]

    def forward(tensordict: TensorDictBase, params: TensorDictBase) -> TensorDictBase:
        inputs = [tensordict.get(key) for key in in_keys]
        x = raw_inputs(inputs)
        n, batch = params.batch_size[0], x.shape[:-1]
        h = x.reshape(1, -1, x.shape[-1]).expand(n, -1, -1)  # [n, N, in], no copy
        if standardize:
            loc, scale = params.get((*prefix, "input_loc")), params.get((*prefix, "input_scale"))
            h = (h - loc.unsqueeze(1)) / scale.unsqueeze(1)
        for kind, name, layer in layers:
            if kind == "linear":
                weight = params.get((*name, "weight")).transpose(-1, -2)
                bias = params.get((*name, "bias"), None)
                h = (
                    torch.bmm(h, weight)
                    if bias is None
                    else torch.baddbmm(bias.unsqueeze(1), h, weight)
                )
            elif kind == "layer_norm":
                h = F.layer_norm(h, layer.normalized_shape, eps=layer.eps)
                if layer.weight is not None:  # the per-critic affine part
                    weight, bias = params.get((*name, "weight")), params.get((*name, "bias"))
                    h = torch.addcmul(bias.unsqueeze(1), h, weight.unsqueeze(1))
            else:
                h = layer(h)
        if head is not None:  # [n, N, out] against the goals' [N, out] frames
            h = head(h, inputs[-1].reshape(-1, inputs[-1].shape[-1]))
        if baseline is not None:  # [1, N, D] @ [n, D, out]: each set's copy of the buffers
            phi = baseline.features(baseline.pick(inputs))
            weight, bias = (params.get(("module", "baseline", b)) for b in ("weight", "bias"))
            h = h + torch.baddbmm(
                bias.unsqueeze(1), phi.reshape(1, -1, phi.shape[-1]).expand(n, -1, -1), weight
            )
        out = h.reshape(n, *batch, h.shape[-1])
        return TensorDict({out_key: out}, batch_size=[n, *batch], device=out.device)

    return forward
