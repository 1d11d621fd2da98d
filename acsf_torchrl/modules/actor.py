"""The goal-conditioned SAC actor (a TorchRL ProbabilisticActor with a TanhNormal head), and
the policy a collector runs it as (:func:`sampling_policy`)."""

from __future__ import annotations

import weakref
from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import (
    InteractionType,
    NormalParamExtractor,
    TensorDictModule,
    TensorDictModuleBase,
    interaction_type,
)
from tensordict.utils import NestedKey
from torch import Tensor, nn
from torchrl.data import Bounded, Composite
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import ProbabilisticActor, TanhNormal
from torchrl.objectives.sac import compute_rsample_log_prob

from acsf_torchrl import keys
from acsf_torchrl.modules.input_mlp import check_goal_offset, make_mlp
from acsf_torchrl.modules.tanh_normal import LazyTanhNormal, tanh_normal_rsample_log_prob

__all__ = [
    "GaussianHead",
    "SamplingPolicy",
    "actor_rsample_log_prob",
    "make_actor",
    "sampling_policy",
]


class GaussianHead(nn.Module):
    """An MLP over concatenated inputs that outputs a Gaussian's ``(loc, scale)``.

    Args:
        in_features: size of the concatenated input.
        action_dim: size of the action.

    Keyword Args:
        scale_lb: lower bound of the scale (after the softplus mapping).
        num_cells: hidden layer sizes.
        activation: activation class between layers.
        goal_offset: ``(start, stop)`` of the observation's entries the goal is for: the
            MLP (an :class:`~acsf_torchrl.modules.input_mlp.InputMLP`) also reads
            ``goal - observation[..., start:stop]``; the first input must be the
            observation, the last the goal. ``in_features`` does not count it.
        standardize_inputs: the MLP standardises its inputs with fixed statistics (``InputMLP``).

    Examples:
        >>> import torch
        >>> head = GaussianHead(5, 2, num_cells=(8,))
        >>> loc, scale = head(torch.randn(4, 3), torch.randn(4, 2))
        >>> loc.shape, bool((scale > 0).all())
        (torch.Size([4, 2]), True)
    """

    def __init__(
        self,
        in_features: int,
        action_dim: int,
        *,
        scale_lb: float = 1e-4,
        num_cells: Sequence[int] = (1024, 1024),
        activation: type[nn.Module] = nn.ReLU,
        goal_offset: Sequence[int] | None = None,
        standardize_inputs: bool = False,
    ) -> None:
        super().__init__()
        goal_dim = goal_offset[1] - goal_offset[0] if goal_offset is not None else 0
        self.mlp = make_mlp(
            in_features,
            2 * action_dim,
            num_cells,
            activation,
            goal_offset=goal_offset,
            goal_dim=goal_dim,
            standardize=standardize_inputs,
        )
        self.extractor = NormalParamExtractor(scale_lb=scale_lb)

    def forward(self, *inputs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Concatenate ``inputs`` on the last dimension and return ``(loc, scale)``."""
        return self.extractor(self.mlp(*inputs))


def make_actor(
    observation_dim: int,
    goal_dim: int,
    *,
    action_spec: Bounded | None = None,
    action_dim: int | None = None,
    low: float | torch.Tensor = -1.0,
    high: float | torch.Tensor = 1.0,
    num_cells: Sequence[int] = (1024, 1024),
    activation: type[nn.Module] = nn.ReLU,
    goal_offset: Sequence[int] | None = None,
    standardize_inputs: bool = False,
    observation_key: NestedKey = keys.OBSERVATION,
    goal_key: NestedKey = keys.GOAL,
    action_key: NestedKey = keys.ACTION,
) -> ProbabilisticActor:
    """Build the SAC actor ``pi(a | s, g)``: a TanhNormal over ``(observation, goal)``.

    ``goal_dim=0`` builds a goal-free actor ``pi(a | s)`` that reads the observation only.

    The actor samples with ``return_log_prob=True`` (the log-probability is written
    next to the action, ``"action_log_prob"`` by default) and carries the action
    spec, so :class:`~acsf_torchrl.objectives.SFSACLoss` can infer the target entropy.

    Args:
        observation_dim: size of the last dimension of the observation.
        goal_dim: size of the last dimension of the goal; ``0`` for a goal-free env.

    Keyword Args:
        action_spec: a bounded action spec; if given, ``action_dim``, ``low`` and
            ``high`` are read from it.
        action_dim: size of the action, when no ``action_spec`` is given.
        low: lower action bound, when no ``action_spec`` is given.
        high: upper action bound, when no ``action_spec`` is given.
        num_cells: hidden layer sizes (Table 1: 1024).
        activation: activation class between layers.
        goal_offset: ``(start, stop)``: the actor also reads ``goal - observation[..., start:stop]``,
            the goal relative to the point it is for (:class:`GaussianHead`).
        standardize_inputs: standardise the actor's inputs with fixed statistics
            (:func:`~acsf_torchrl.modules.input_mlp.calibrate_inputs` sets them).
        observation_key: key of ``s``.
        goal_key: key of ``g``.
        action_key: where the action is written.

    Returns:
        A :class:`torchrl.modules.ProbabilisticActor`.

    Raises:
        ValueError: if neither ``action_spec`` nor ``action_dim`` is given.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from acsf_torchrl.modules import make_actor
        >>> actor = make_actor(3, 2, action_dim=2, num_cells=(16,))
        >>> actor.in_keys
        ['observation', 'goal']
        >>> td = actor(TensorDict(
        ...     {"observation": torch.randn(5, 3), "goal": torch.randn(5, 2)}, batch_size=[5]))
        >>> td["action"].shape, td["action_log_prob"].shape
        (torch.Size([5, 2]), torch.Size([5]))
        >>> bool(td["action"].abs().max() <= 1)
        True
        >>> make_actor(17, 0, action_dim=6, num_cells=(16,)).in_keys  # goal-free
        ['observation']
    """
    if action_spec is None:
        if action_dim is None:
            raise ValueError("make_actor needs an action_spec or an action_dim.")
        action_spec = Bounded(low=low, high=high, shape=(action_dim,))
    action_dim = action_spec.shape[-1]
    if goal_dim < 0:
        raise ValueError(f"goal_dim must be >= 0 (0: goal-free), got {goal_dim}.")
    if goal_offset is not None:
        check_goal_offset(goal_offset, goal_dim)
    head = GaussianHead(
        observation_dim + goal_dim,
        action_dim,
        num_cells=num_cells,
        activation=activation,
        goal_offset=goal_offset,
        standardize_inputs=standardize_inputs,
    )
    in_keys = [observation_key, goal_key] if goal_dim else [observation_key]
    module = TensorDictModule(head, in_keys=in_keys, out_keys=["loc", "scale"])
    unit_box = bool((action_spec.space.low == -1).all() and (action_spec.space.high == 1).all())
    return ProbabilisticActor(
        module,
        in_keys=["loc", "scale"],
        out_keys=[action_key],
        spec=action_spec,
        distribution_class=LazyTanhNormal if unit_box else TanhNormal,
        distribution_kwargs={"low": action_spec.space.low, "high": action_spec.space.high},
        return_log_prob=True,
    )


class SamplingPolicy(TensorDictModuleBase):
    """A :func:`make_actor` actor as a collector runs it: the same random actions, drawn directly.

    Under ``ExplorationType.RANDOM`` (what TorchRL's collectors set) it writes the action the
    actor would sample, the same numbers from the same RNG state: ``torch.normal(loc, scale)``
    as the actor's ``Normal`` draws it, TorchRL's safe tanh (clamped to ``1 - resolution``),
    then the map onto the action bounds. It skips building the ``TanhNormal`` and scoring the
    sample, and writes neither ``loc``, ``scale`` nor the log-probability, which no loss here
    reads from the replay buffer; at batch 1 on a CPU those cost more than the network
    (``docs/results/throughput.md``). Under any other exploration type (evaluation's
    deterministic one, or none set) it runs the actor itself. It holds the actor, so both
    share their parameters and the actor's weights are the policy's.
    Build it with :func:`sampling_policy`.
    """

    def __init__(self, actor: ProbabilisticActor) -> None:
        super().__init__()
        self.actor = actor
        head, prob = actor.module[0], actor.module[-1]
        self.in_keys = list(head.in_keys)
        self.out_keys = [prob.out_keys[0]]
        # the action's spec, as the actor's: a collector reads the policy's output keys from it
        self.spec = Composite({self.out_keys[0]: actor.spec[self.out_keys[0]]})
        low = torch.as_tensor(prob.distribution_kwargs.get("low", -1.0))
        high = torch.as_tensor(prob.distribution_kwargs.get("high", 1.0))
        # TanhNormal maps tanh's (-1, 1) onto the bounds only when they are not (-1, 1)
        self.bounded = bool((high != 1.0).any() or (low != -1.0).any())
        self.register_buffer("center", (high + low) / 2)
        self.register_buffer("half_width", (high - low) / 2)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if interaction_type() is not InteractionType.RANDOM:
            return self.actor(tensordict)
        head = self.actor.module[0].module
        loc, scale = head(*(tensordict.get(key) for key in self.in_keys))
        limit = 1.0 - torch.finfo(loc.dtype).resolution
        action = torch.normal(loc, scale).tanh().clamp(-limit, limit)
        if self.bounded:
            action = self.center + self.half_width * action
        return tensordict.set(self.out_keys[0], action)


def sampling_policy(actor: TensorDictModuleBase) -> TensorDictModuleBase:
    """The policy a collector should run for ``actor``: a :class:`SamplingPolicy` for an actor
    :func:`make_actor` built (a :class:`GaussianHead` under a ``TanhNormal`` with at most
    ``low`` / ``high`` arguments), ``actor`` itself for any other.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.envs.utils import ExplorationType, set_exploration_type
        >>> actor = make_actor(3, 2, action_dim=2, num_cells=(16,))
        >>> policy = sampling_policy(actor)
        >>> td = TensorDict({"observation": torch.randn(5, 3), "goal": torch.randn(5, 2)}, [5])
        >>> with set_exploration_type(ExplorationType.RANDOM):
        ...     _ = torch.manual_seed(0)
        ...     a = actor(td.clone())["action"]
        ...     _ = torch.manual_seed(0)
        ...     out = policy(td.clone())
        >>> torch.equal(out["action"], a), "action_log_prob" in out.keys()
        (True, False)
    """
    return SamplingPolicy(actor) if _gaussian_head_actor(actor) else actor


def _gaussian_head_actor(actor: TensorDictModuleBase) -> bool:
    """Whether ``actor`` is a :class:`GaussianHead` under a ``TanhNormal`` with at most
    ``low`` / ``high`` arguments (what :func:`make_actor` builds)."""
    modules = getattr(actor, "module", None)
    if not isinstance(actor, ProbabilisticActor) or len(modules) != 2:
        return False
    head, prob = modules[0], modules[1]
    return (
        type(head) is TensorDictModule
        and isinstance(head.module, GaussianHead)
        and list(head.out_keys) == ["loc", "scale"]
        and list(prob.in_keys) == ["loc", "scale"]
        and prob.distribution_class in (TanhNormal, LazyTanhNormal)
        and set(prob.distribution_kwargs) <= {"low", "high"}
    )


def actor_rsample_log_prob(
    actor: TensorDictModuleBase, tensordict: TensorDictBase
) -> tuple[Tensor, Tensor]:
    """An action drawn from ``actor`` at ``tensordict`` with pathwise gradients, and its log-prob.

    The numbers, gradients and RNG draws of TorchRL's
    ``compute_rsample_log_prob(actor.get_dist(tensordict))`` under ``ExplorationType.RANDOM``
    (what ``SACLoss`` does twice per update). For a :func:`make_actor` actor on the
    ``(-1, 1)`` action box it computes them from the head's ``(loc, scale)`` directly
    (:func:`~acsf_torchrl.modules.tanh_normal.tanh_normal_rsample_log_prob`), without the
    actor's ``get_dist`` and its distribution (``docs/results/profile.md``); any other actor,
    and any call under ``torch.compile``, goes through TorchRL. Nothing is written into
    ``tensordict``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.envs.utils import ExplorationType, set_exploration_type
        >>> from torchrl.objectives.sac import compute_rsample_log_prob
        >>> actor = make_actor(3, 2, action_dim=2, num_cells=(16,))
        >>> td = TensorDict({"observation": torch.randn(5, 3), "goal": torch.randn(5, 2)}, [5])
        >>> _ = torch.manual_seed(0)
        >>> action, log_prob = actor_rsample_log_prob(actor, td)
        >>> _ = torch.manual_seed(0)
        >>> with set_exploration_type(ExplorationType.RANDOM):
        ...     ref_action, ref_log_prob = compute_rsample_log_prob(actor.get_dist(td))
        >>> torch.equal(action, ref_action), torch.equal(log_prob, ref_log_prob)
        (True, True)
    """
    # compiled: TorchRL's path, traced (the check below reads tensors and keys a dict by module)
    if torch.compiler.is_compiling() or not _unit_box_gaussian_head(actor):
        with set_exploration_type(ExplorationType.RANDOM):
            return compute_rsample_log_prob(actor.get_dist(tensordict.select(*actor.in_keys)))
    head = actor.module[0]
    return tanh_normal_rsample_log_prob(*head.module(*(tensordict.get(k) for k in head.in_keys)))


# per actor: whether actor_rsample_log_prob may skip TorchRL's TanhNormal
_UNIT_BOX: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _unit_box_gaussian_head(actor: TensorDictModuleBase) -> bool:
    # decided once per actor: a loss asks twice per update
    found = _UNIT_BOX.get(actor)
    if found is None:
        found = _gaussian_head_actor(actor)
        if found:
            kwargs = actor.module[-1].distribution_kwargs
            low = torch.as_tensor(kwargs.get("low", -1.0))
            high = torch.as_tensor(kwargs.get("high", 1.0))
            found = bool((low == -1.0).all() and (high == 1.0).all())
        _UNIT_BOX[actor] = found
    return found
