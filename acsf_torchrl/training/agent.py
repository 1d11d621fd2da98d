"""The agents a recipe trains, built from plain sizes: SF-SAC or SAC, their buffer, the device.

:func:`make_agent_and_loss` is the one factory of a trained agent: the training loop calls
it with the config's sizes and :func:`~acsf_torchrl.training.run_state.load_agent` with the
sizes a checkpoint saved, so a reloaded agent is the one that was trained.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import warnings
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torchrl.data import (
    HERReplayBuffer,
    LazyMemmapStorage,
    LazyTensorStorage,
    TensorDictReplayBuffer,
)
from torchrl.envs import EnvBase
from torchrl.objectives import LossModule

from acsf_torchrl import keys
from acsf_torchrl.modules import SuccessorFeatureNet, calibrate_inputs, make_actor
from acsf_torchrl.modules.feature_scaling import FeatureStandardizer, random_transitions
from acsf_torchrl.modules.psi_baseline import SuccessorBaseline, state_features
from acsf_torchrl.modules.psi_head import PSI_HEADS, GoalCentredHead, QAlignedHead
from acsf_torchrl.objectives import BatchedSACLoss, SFSACLoss
from acsf_torchrl.training.relabel import Hindsight

__all__ = [
    "ACTIVATIONS",
    "AGENTS",
    "BASELINE_FEATURES",
    "PSI_BASELINES",
    "STORAGES",
    "TaskSetup",
    "activation_class",
    "get_device",
    "make_agent_and_loss",
    "make_replay_buffer",
    "psi_baseline_for",
    "sample_batches",
]

AGENTS = ("acsf", "sac")
# where make_replay_buffer keeps the transitions: on the device, or in memory-mapped files
STORAGES = ("memory", "memmap")
# `network.psi_baseline`: which of psi's inputs its baseline's state is read from (SuccessorBaseline)
PSI_BASELINES = {"none": None, "goal": "goal", "state": "observation"}
# the features a baseline can be built from: phi of the next observation alone (eq. 8's)
BASELINE_FEATURES = ("handcrafted",)
# names `network.activation` accepts (TorchRL's SAC recipe: relu)
ACTIVATIONS = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh, "elu": torch.nn.ELU}


@dataclasses.dataclass
class TaskSetup:
    """What a recipe's environment family gives the shared training loop.

    Attributes:
        observation_dim, goal_dim, feature_dim: input sizes and ``D``.
        make_train_env: builds the training env (without feature transform: the loop adds it),
            on CPU in the recipes: the collector moves its data to the run's device.
        evaluate: ``actor -> {split: {metric: value}}``, deterministic.
        phi: features attached at every step (None: ``online_phi`` computes them at update time).
        task_weights: ``w`` for the loss (None: read ``"task_weights"`` from the batch).
        train_task_weights: whether the loss trains ``w`` (Figure 2: phi fixed, w regressed).
        online_phi: a phi trained by reward regression during RL (Figure 2: w fixed, phi regressed).
        train_goals: the goals training samples from, for goal relabelling (None: not offered).
        goal_space: ``(n, seed) -> [n, goal_dim]`` goals drawn from the family's whole goal
            space, for relabelling with goals no episode trained on (None: not offered).
        goal_offset: ``(start, stop)`` of the observation's entries the goal is for, for
            ``network.goal_offset`` and for the goal a step reached (None: not offered).
        goal_reward: the env's reward of a transition for the goal it carries, ``[*B, 1]``, for
            relabelling with reached goals (:mod:`~acsf_torchrl.training.relabel`; None: not offered).
    """

    observation_dim: int
    goal_dim: int
    feature_dim: int
    make_train_env: Callable[[], EnvBase]
    evaluate: Callable[[TensorDictModule], dict[str, dict[str, float]]]
    phi: TensorDictModule | None
    task_weights: TensorDictModule | None
    train_task_weights: bool = False
    online_phi: TensorDictModule | None = None
    train_goals: torch.Tensor | None = None
    goal_space: Callable[[int, int], torch.Tensor] | None = None
    goal_offset: tuple[int, int] | None = None
    goal_reward: Callable[[TensorDictBase], torch.Tensor] | None = None

    def input_options(self, network: Any) -> dict[str, Any]:
        """``make_agent_and_loss``'s input options from a ``network`` config section:
        ``goal_offset`` (a list, or None) and ``standardize_inputs``."""
        offset = None
        if network.get("goal_offset", False):
            if self.goal_offset is None:
                raise ValueError(
                    "network.goal_offset=true, but this env family does not say which observation "
                    "entries the goal is for: expected network.goal_offset=false."
                )
            offset = list(self.goal_offset)
        return {
            "goal_offset": offset,
            "standardize_inputs": network.get("standardize_inputs", False),
        }

    def input_batch(self, network: Any, *, seed: int) -> TensorDictBase | None:
        """The random transitions ``network.standardize_inputs`` takes its statistics from
        (``network.input_frames`` of a fresh training env, seeded by ``seed``), else None."""
        if not network.get("standardize_inputs", False):
            return None
        return random_transitions(self.make_train_env(), network.input_frames, seed=seed)


def psi_baseline_for(setting: str | None, agent: str, features: str) -> str:
    """What ``network.psi_baseline`` gives this run: ``"auto"`` is ``"goal"`` for ACSF on
    features a baseline can be built from (:data:`BASELINE_FEATURES`), else ``"none"``; SAC has
    no psi, hence no baseline; a config without the setting (None) has none.

    Examples:
        >>> psi_baseline_for("auto", "acsf", "handcrafted"), psi_baseline_for("auto", "acsf", "learned")
        ('goal', 'none')
    """
    if agent != "acsf" or setting is None:
        return "none"
    if setting == "auto":
        return "goal" if features in BASELINE_FEATURES else "none"
    return setting


def get_device(name: str | None) -> torch.device:
    """The device ``device=`` names: ``"auto"`` (or empty) is CUDA when there is one, else CPU.

    Examples:
        >>> get_device("cpu")
        device(type='cpu')
    """
    if name in (None, "", "auto"):
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    device = torch.device(name)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device={name!r} was asked for but CUDA is not available here.")
    return device


def _psi_head(
    name: str,
    task_weights: TensorDictModule | None,
    train_task_weights: bool,
    feature_scaler: FeatureStandardizer | None,
    entropy_in: str,
) -> QAlignedHead | GoalCentredHead | None:
    """``make_agent_and_loss``'s ``psi_head``: None for ``"plain"``, else the head on the
    closed-form ``w(g)`` the loss uses (refused, by name, where the loss's ``w`` is another)."""
    if name not in PSI_HEADS:
        raise ValueError(f"psi_head must be one of {PSI_HEADS}, got {name!r}.")
    if name == "plain":
        return None
    if task_weights is None or train_task_weights or feature_scaler is not None:
        raise ValueError(
            f"psi_head={name!r} reads the loss's w(g) in psi: it needs fixed task weights of the "
            f"goal (task_weights given, train_task_weights=False) and raw features "
            f"(feature_scaler=None); got task_weights={type(task_weights).__name__}, "
            f"train_task_weights={train_task_weights}, feature_scaler={feature_scaler!r}."
        )
    if list(task_weights.in_keys) != [keys.GOAL]:
        raise ValueError(
            f"psi_head={name!r} needs task weights of the goal alone; these read "
            f"{list(task_weights.in_keys)}."
        )
    head = QAlignedHead if name == "q_aligned" else GoalCentredHead
    return head(task_weights.module, extra=int(entropy_in == "separate"))


def make_agent_and_loss(
    agent: str,
    *,
    observation_dim: int,
    goal_dim: int,
    action_spec: Any,
    feature_dim: int,
    task_weights: TensorDictModule | None = None,
    train_task_weights: bool = False,
    num_cells: Sequence[int] = (256, 256),
    twin_rule: str = "q",
    entropy_in: str = "separate",
    alpha_init: float = 0.05,
    gamma: float = 0.99,
    device: torch.device | str = "cpu",
    activation: str = "relu",
    critic_activation: str | None = None,
    psi_loss: str = "task_metric",
    entropy_loss: str = "in_q",
    layer_norm: bool = False,
    goal_offset: Sequence[int] | None = None,
    standardize_inputs: bool = False,
    input_batch: TensorDictBase | None = None,
    deactivate_vmap: bool = False,
    psi_baseline: str = "none",
    psi_head: str = "plain",
    phi: TensorDictModule | None = None,
    feature_scaler: FeatureStandardizer | None = None,
) -> tuple[TensorDictModule, LossModule]:
    """Actor and loss for ``agent``: SF-SAC on the features, or SAC on the true reward.

    The defaults are ``recipes/multigoal_reacher.yaml``'s (the recommended critic), but for
    what needs the recipe around it: ``standardize_inputs`` (the ``input_batch`` it calibrates
    on), ``psi_baseline`` (``phi``) and ``psi_loss`` (``"task_metric"``: the recipe's ``"q"``
    relies on its goal relabelling); the arguments of a loss option are
    :class:`~acsf_torchrl.objectives.SFSACLoss`'s.

    Both use the same actor and critic sizes, activations (``critic_activation``, default
    ``activation``, is the critic's: psi or Q) and ``layer_norm`` (the critic's hidden layers,
    psi or Q) and ``goal_offset`` (actor and critic also read ``goal - observation[start:stop]``,
    :class:`~acsf_torchrl.modules.InputMLP`) and ``standardize_inputs`` (actor and critic
    standardise their inputs, with the statistics of ``input_batch``'s transitions when it is
    given, else ``0`` / ``1`` until a state dict restores them), so ACSF and SAC compare on
    equal terms; SAC is TorchRL's ``SACLoss`` as
    :class:`~acsf_torchrl.objectives.BatchedSACLoss`. ``deactivate_vmap`` (TorchRL's loss
    argument, for both losses) runs the twin critics in a Python loop; ``False`` runs them in
    one batched pass (:func:`~acsf_torchrl.modules.twins.stacked_forward`): the same networks
    and arithmetic up to float rounding, a choice of speed only. ``psi_baseline`` (ACSF only,
    :data:`PSI_BASELINES`) starts psi at the successor features of staying at the goal
    (``"goal"``) or where the agent is (``"state"``), ``phi'(x) / (1 - gamma)``
    (:class:`~acsf_torchrl.modules.psi_baseline.SuccessorBaseline`), from ``phi`` (the run's
    raw features, of the next observation alone) and ``feature_scaler`` (the loss's, if any).
    ``psi_head`` (ACSF only, :data:`~acsf_torchrl.modules.psi_head.PSI_HEADS`): ``"q_aligned"``
    reads psi's MLP outputs in the goal's Q frame
    (:class:`~acsf_torchrl.modules.psi_head.QAlignedHead`), ``"goal_centred"`` in eq. 8's frame
    moved to the goal (:class:`~acsf_torchrl.modules.psi_head.GoalCentredHead`), both from
    ``task_weights`` in closed form (eq. 8's). Returns the actor and the loss module.
    """
    if agent not in AGENTS:
        raise ValueError(f"unknown agent {agent!r}: expected one of {AGENTS}.")
    act_cls = activation_class(activation)
    critic_cls = activation_class(critic_activation or activation)
    # the actor's TanhNormal bounds are the spec's tensors: on the device (a CPU env's spec too)
    action_spec = action_spec.to(device)
    action_dim = action_spec.shape[-1]
    num_cells = list(num_cells)
    goal_offset = tuple(goal_offset) if goal_offset is not None else None
    actor = make_actor(
        observation_dim,
        goal_dim,
        action_spec=action_spec,
        num_cells=num_cells,
        activation=act_cls,
        goal_offset=goal_offset,
        standardize_inputs=standardize_inputs,
    )
    # one critic shape and one set of loss options for both agents: equal terms
    critic_options = {
        "num_cells": num_cells,
        "activation": critic_cls,
        "layer_norm": layer_norm,
        "goal_offset": goal_offset,
        "standardize_inputs": standardize_inputs,
    }

    def calibrated(network: TensorDictModule) -> TensorDictModule:
        # before the loss copies parameters and buffers: its twins and targets share the statistics
        if standardize_inputs and input_batch is not None:
            calibrate_inputs(network, input_batch)
        return network

    loss_options = {"alpha_init": alpha_init, "deactivate_vmap": deactivate_vmap}
    if agent == "acsf":
        baseline = None
        if psi_baseline not in PSI_BASELINES:
            raise ValueError(
                f"psi_baseline must be one of {tuple(PSI_BASELINES)}, got {psi_baseline!r}."
            )
        if PSI_BASELINES[psi_baseline] is not None:
            if phi is None:
                raise ValueError(
                    f"psi_baseline={psi_baseline!r} needs the run's phi (raw, of the next "
                    "observation) to build psi's baseline from: got phi=None."
                )
            baseline = SuccessorBaseline(
                state_features(phi),
                feature_scaler.loc.numel() if feature_scaler is not None else feature_dim,
                gamma=gamma,
                scaler=feature_scaler,
                extra=int(entropy_in == "separate"),
                reads=PSI_BASELINES[psi_baseline],
            )
        psi = SuccessorFeatureNet(
            observation_dim,
            action_dim,
            goal_dim,
            feature_dim,
            entropy_component=entropy_in == "separate",
            baseline=baseline,
            head=_psi_head(psi_head, task_weights, train_task_weights, feature_scaler, entropy_in),
            **critic_options,
        )
        loss = SFSACLoss(
            calibrated(actor),
            calibrated(psi),
            task_weight_network=task_weights,
            train_task_weights=train_task_weights,
            twin_rule=twin_rule,
            entropy_in=entropy_in,
            psi_loss=psi_loss,
            entropy_loss=entropy_loss,
            **loss_options,
        )
    else:
        # psi's own MLP with one output: the same activation (MLP's default Tanh is not psi's)
        # and the same layer norm
        critic = SuccessorFeatureNet(observation_dim, action_dim, goal_dim, 1, **critic_options)
        qvalue = TensorDictModule(
            critic.module,
            in_keys=[keys.OBSERVATION, keys.ACTION, keys.GOAL],
            out_keys=["state_action_value"],
        )
        loss = BatchedSACLoss(
            calibrated(actor),
            calibrated(qvalue),
            num_qvalue_nets=2,
            loss_function="l2",
            **loss_options,
        )
    loss.make_value_estimator(gamma=gamma)
    return actor.to(device), loss.to(device)


def activation_class(name: str) -> type[torch.nn.Module]:
    """The ``torch.nn`` activation class ``network.activation`` names."""
    if name not in ACTIVATIONS:
        raise ValueError(f"unknown activation {name!r}: expected one of {tuple(ACTIVATIONS)}.")
    return ACTIVATIONS[name]


def make_replay_buffer(
    size: int,
    batch_size: int,
    device: torch.device,
    *,
    transform: Any = None,
    storage: str = "memory",
    scratch_dir: str | os.PathLike | None = None,
    hindsight: Hindsight | None = None,
) -> TensorDictReplayBuffer:
    """TorchRL's replay buffer of ``size`` transitions; ``transform`` applies to samples.

    ``storage`` (:data:`STORAGES`): ``"memory"`` keeps the transitions on ``device``
    (``LazyTensorStorage``); ``"memmap"`` in files under ``scratch_dir``
    (``LazyMemmapStorage``, on CPU: a buffer larger than RAM), its samples moved to
    ``device`` after ``transform``. The memmap files are created at the first ``extend``;
    TorchRL refuses to write over files already in ``scratch_dir``. With ``hindsight``
    (:class:`~acsf_torchrl.training.relabel.Hindsight`, not with ``transform``) it is an
    ``HERReplayBuffer``: every extended transition gets the goal it reached, and that share
    of each sample a reached goal and its reward.

    Examples:
        >>> import tempfile
        >>> from tensordict import TensorDict
        >>> rb = make_replay_buffer(
        ...     100, 4, torch.device("cpu"), storage="memmap", scratch_dir=tempfile.mkdtemp()
        ... )
        >>> _ = rb.extend(TensorDict({"x": torch.arange(10.0)}, [10]))
        >>> type(rb.storage).__name__, rb.sample().batch_size
        ('LazyMemmapStorage', torch.Size([4]))
    """
    if storage not in STORAGES:
        raise ValueError(f"unknown replay storage {storage!r}: expected one of {STORAGES}.")
    if storage == "memmap" and scratch_dir is None:
        raise ValueError("storage='memmap' needs a scratch_dir for its files.")
    options: dict[str, Any] = {"batch_size": batch_size, "transform": transform}
    kind = TensorDictReplayBuffer
    if hindsight is not None:
        if transform is not None:
            raise ValueError(
                "make_replay_buffer: hindsight relabels on its own: expected no transform."
            )
        options.update(hindsight.buffer_options(), transform=hindsight.achieved_goal_transform())
        kind = HERReplayBuffer
    if storage == "memory":
        return kind(storage=LazyTensorStorage(size, device=device), **options)
    buffer = kind(storage=LazyMemmapStorage(size, scratch_dir=scratch_dir, device="cpu"), **options)
    if device.type != "cpu":  # as TorchRL's SAC recipe: samples go to the device
        buffer.append_transform(functools.partial(_to_device, device=device))
    return buffer


def sample_batches(
    buffer: TensorDictReplayBuffer, count: int, *, per_call: int = 64
) -> Iterator[TensorDictBase]:
    """``count`` batches of ``buffer``'s batch size, drawn ``per_call`` batches at a time.

    One ``buffer.sample(k * batch_size)`` then split into ``k`` batches costs one gather over
    the storage's entries instead of ``k`` (``docs/results/throughput.md``). With TorchRL's
    default ``RandomSampler`` (indices drawn with replacement) each batch is distributed as
    one ``buffer.sample()`` of the same buffer: the buffer must not change between the
    batches of one call (the training loop extends it only before its updates); its transform
    runs on the ``k`` batches together. An ``HERReplayBuffer`` relabels the first rows of what
    it draws: those are shuffled before the split, so each batch holds its share. Not for a
    sampler whose state the updates change (priorities updated between batches).

    Examples:
        >>> from tensordict import TensorDict
        >>> rb = make_replay_buffer(100, 4, torch.device("cpu"))
        >>> _ = rb.extend(TensorDict({"x": torch.arange(10.0)}, [10]))
        >>> [b.batch_size for b in sample_batches(rb, 3, per_call=2)]
        [torch.Size([4]), torch.Size([4]), torch.Size([4])]
    """
    size = buffer.batch_size
    if size is None:
        raise ValueError("sample_batches needs a replay buffer built with a batch_size.")
    if per_call < 1:
        raise ValueError(f"per_call must be >= 1, got {per_call}.")
    while count > 0:
        k = min(count, per_call)
        with warnings.catch_warnings():  # TorchRL warns once that k * size is not its batch size
            warnings.filterwarnings("ignore", "Got conflicting batch_sizes", UserWarning)
            samples = buffer.sample(k * size)
        if k > 1 and isinstance(buffer, HERReplayBuffer):  # it relabels the first rows it draws
            samples = samples[torch.randperm(k * size, device=samples.device)]
        yield from samples.split(size)
        count -= k


def _to_device(batch: TensorDictBase, *, device: torch.device) -> TensorDictBase:
    return batch.to(device)
