"""SF-SAC: Soft Actor-Critic whose critic learns successor features (paper 3.2.1, A.1, Alg. 1)."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import ClassVar

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.nn import ProbabilisticTensorDictSequential, TensorDictModule, dispatch
from tensordict.utils import NestedKey
from torch import Tensor
from torchrl.data import Composite, TensorSpec
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives import LossModule
from torchrl.objectives.sac import compute_rsample_log_prob
from torchrl.objectives.utils import (
    ValueEstimators,
    _vmap_func,  # private in TorchRL (SACLoss uses it): pinned by tests/test_private_names.py
    dispatch_value_estimator,
    distance_loss,
)

from acsf_torchrl import keys
from acsf_torchrl.objectives._checks import check_batch, check_keys, check_psi, warn_entropy_scale
from acsf_torchrl.objectives._sac_args import (
    CRITIC_LOSS_KEYS,
    SCALAR_OUTPUT_MODES,
    log_alpha_bounds,
    refuse_sac_only_arguments,
    resolve_psi_network,
)

__all__ = ["SFSACLoss"]

TWIN_RULES = ("feature_mean", "q", "elementwise")
ENTROPY_PLACEMENTS = ("features", "separate")
PSI_LOSSES = ("per_feature", "q", "task_metric")


class SFSACLoss(LossModule):
    r"""The ACSF loss: SAC with a twin successor-feature critic ``psi`` and ``Q = psi . w``.

    The critic regresses ``psi(s, a, g)`` (a ``D``-vector) on the features
    ``phi(s, a, s')`` instead of the reward (eq. 12-13)::

        y = phi + gamma * (1 - terminated) * (psi_target(s', a', g) - alpha * log pi(a'|s', g))
        a' ~ pi(.|s', g)

    and the actor maximises ``min_i psi_i(s, a~, g) . w(g) - alpha * log pi(a~|s, g)`` with the
    reparameterisation trick (Algorithm 1). Temperature tuning is SAC's. With ``D = 1``,
    ``phi = r``, ``w = 1``, ``entropy_in="features"`` and ``twin_rule="elementwise"`` every
    loss and gradient equals :class:`torchrl.objectives.SACLoss` with ``loss_function="l2"``.

    Which configuration to use: ``psi_loss="task_metric"``, ``twin_rule="q"``,
    ``entropy_in="separate"`` and a psi with ``layer_norm=True``, the recipe default; the
    features may also be standardised with :class:`~acsf_torchrl.modules.FeatureStandardizer`.
    The class defaults are the paper's critic (``psi_loss="per_feature"``,
    ``twin_rule="feature_mean"``), kept exactly. How each option learns and how accurate its
    critic is are measured in ``docs/results/learning.md`` (curves, and one change from the
    default at a time) and ``docs/results/critic_accuracy.md``. With learned features the actor
    maximises ``phi . w``, not the env's reward: it finds the states where the reward model is
    too high unless the model fits the reward where the agent goes, which takes more pretraining
    data than a good held-out R^2 suggests (``docs/results/reward_fit.md``).

    Twin selection (``twin_rule``), used to build the target from the ``num_qvalue_nets`` targets:

    - ``"feature_mean"`` (paper, 3.2.1): the twin whose psi has the lower mean over features.
      It is pessimistic in Q only when ``w`` weighs the features alike. With the reacher's
      eq. 8 (``phi = (1, mu, ||mu||^2)``, ``w = (-||g||^2, 2g, -1)``) the mean is dominated
      by ``psi_1 ~ 1 / (1 - gamma)``, the constant feature's, which is action-independent and
      weighs little in Q: the rule then chooses by a component Q hardly depends on, so the
      chosen twin need not have the lower Q and the target is not pessimistic in Q (the
      measured bias: ``docs/results/critic_accuracy.md``).
    - ``"q"``: the twin with the lower ``psi . w`` (GPI-PD, controllable_agent): SAC's clipped
      double Q, in Q.
    - ``"elementwise"``: the element-wise minimum per feature (mixes twins across features).
      It is pessimistic in Q only where ``w >= 0``: a feature with a negative weight (eq. 8's
      ``-||g||^2`` and ``-1``) takes its *optimistic* value, and the mixed target can exceed
      every twin's Q (measured in ``docs/results/critic_accuracy.md``). It is SAC's minimum
      only for ``D = 1``, ``w = 1``.

    The actor always uses the lower ``Q_i = psi_i . w`` (Algorithm 1's ``min_i Q``).
    Entropy placement (``entropy_in``):

    - ``"features"`` (paper, eq. 5): ``-alpha * log pi`` is added to *every* component of the
      target, so ``Q = psi . w`` carries the entropy bonus scaled by ``sum(w)``. It is the soft Q
      of the task only when ``sum(w) = 1`` (the paper's convex combinations); otherwise the
      effective temperature is ``alpha * sum(w)`` (negative when ``sum(w) < 0``), and ``psi``
      mixes dynamics with the policy's entropy, which a new ``w`` inherits. The first batch
      with ``sum(w)`` away from 1 gets a ``UserWarning`` saying so (it stays the class default
      to keep the paper's numerics and the ``D = 1`` reduction to ``SACLoss``).
    - ``"separate"``: ``psi`` has ``D + 1`` outputs (``SuccessorFeatureNet(...,
      entropy_component=True)``); the first ``D`` are entropy-free successor features of
      ``phi``, the last one ``psi_H`` learns the discounted entropy bonus alone, with a fixed
      weight of 1, so ``Q = psi[:D] . w + psi_H`` is the true soft Q for *any* ``w``.

    Task weights come from ``task_weight_network`` (frozen by default: its parameters are
    buffers; with ``train_task_weights=True`` they are trained by ``loss_task_weights``, the
    eq. 9 least-squares fit ``(phi . w - r)^2`` on ``("next", "reward")``) or, without a
    network, from the ``"task_weights"`` entry of the batch. psi and the actor always see
    ``w`` detached. Features are read from ``("next", "features")`` (attach them with a
    transform or :class:`~acsf_torchrl.modules.FeatureNet`). The next goal is read from
    ``("next", "goal")`` and falls back on ``"goal"`` (the task does not change in a step).

    The psi loss (``psi_loss``) decides how the error ``e = psi - y`` of each twin is weighed.
    The actor only ever sees ``Q = psi . w`` (with ``psi_H`` weighted 1 for ``"separate"``),
    a small difference of large terms: what matters is ``e . w``, not ``e`` per feature.

    - ``"per_feature"`` (paper, eq. 12): ``mean_k e_k^2``, the identity metric. With eq. 8's
      features it spends most of the critic on ``psi_1 ~ 1 / (1 - gamma)`` and on the ``mu``
      components, which ``w`` weighs little (how ACSF then learns:
      ``docs/results/learning.md``).
    - ``"q"``: own-task TD in Q space, ``(e . w)^2`` (``loss_function`` applies to
      ``psi . w - y . w``), as the ``q_loss`` of controllable_agent's SF agent. It trains only
      the direction of psi that the batch's own task uses.
    - ``"task_metric"``: ``((e . w)^2 + e^T M e) / 2`` with ``M = E_g[w(g) w(g)^T]``, the
      error in Q averaged over tasks: the own task, plus every other task weighed by how often
      it occurs, so psi stays right for the other goals that transfer and GPI evaluate it on.
      ``task_metric=None`` estimates ``M`` from the batch (``W^T W / B``: unbiased for the
      replay's task distribution, free, and it follows that distribution when it changes);
      pass a ``[D', D']`` tensor for a known goal distribution (``D' = D + 1`` with a separate
      entropy component, whose weight is 1). ``"l2"`` only (a quadratic form).

    With ``D = 1``, ``w = 1`` every option reduces to SAC's squared TD error: ``"q"`` and
    ``"per_feature"`` exactly (for every ``loss_function``), ``"task_metric"`` too (its two
    halves coincide). The loss is summed over twins (what ``SACLoss`` and pytorch_sac do for
    Q; eq. 12's factor 1/2 is dropped, as in SAC). Inputs
    are checked first: a missing key raises ``KeyError``; an empty batch, a ``D`` of psi, phi
    and w that disagree, or a NaN / inf in any floating input (observations, actions, goals,
    features, weights, reward) raises ``ValueError``; a ``terminated`` that is not
    ``torch.bool`` or a floating input whose dtype is not the networks' raises ``TypeError``;
    nothing is written to the input before that. Under ``torch.compile`` the NaN check is an async assert
    inside the graph (a ``RuntimeError`` with the same message), so the forward compiles
    without graph breaks. Only the priority key (``"td_error"``, the largest twin's L2 norm
    of ``psi - y`` for ``"per_feature"``, of ``|psi . w - y . w|`` otherwise) is written to the
    input tensordict.

    A drop-in for :class:`torchrl.objectives.SACLoss`: its constructor arguments are accepted
    where they mean something here (``qvalue_network=`` is the psi network, ``delay_qvalue``,
    ``min_alpha`` / ``max_alpha``, ``separate_losses``, ``use_prioritized_weights``,
    ``skip_done_states``, ``reduction="none"``, ...), the others are refused by name with the
    reason; the critic is also reachable as ``qvalue_network`` / ``qvalue_network_params`` /
    ``target_qvalue_network_params``, and ``critic_loss_key="loss_qvalue"`` names the critic's
    loss as ``SACLoss`` does. Every argument and output is mapped in
    ``docs/sacloss_migration.md``. One default differs on purpose: ``loss_function="l2"``
    (``SACLoss``: ``"smooth_l1"``), since eq. 12 regresses psi in squared error and
    ``psi_loss="task_metric"`` is a quadratic form that needs it.

    Args:
        actor_network: a probabilistic actor (:func:`~acsf_torchrl.modules.make_actor` or
            TorchRL's ``ProbabilisticActor``).
        psi_network: one successor feature critic (:class:`~acsf_torchrl.modules.SuccessorFeatureNet`,
            or a TorchRL ``ValueOperator`` with ``D`` outputs), or a list of
            ``num_qvalue_nets`` of them; one critic is copied ``num_qvalue_nets`` times,
            freshly initialised, stacked and run with vmap.
        value_network: SAC v1's ``V(s)``: only ``None`` (SF-SAC is SAC v2), refused otherwise.

    Keyword Args:
        qvalue_network: ``psi_network`` under ``SACLoss``'s name (pass one of the two).
        task_weight_network: ``w(g)``; ``None`` reads ``"task_weights"`` from the batch.
        train_task_weights: train ``task_weight_network`` with ``loss_task_weights``.
        num_qvalue_nets: number of psi twins.
        twin_rule: ``"feature_mean"``, ``"q"`` or ``"elementwise"``, see above.
        entropy_in: ``"features"`` or ``"separate"``, see above.
        psi_loss: ``"per_feature"``, ``"q"`` or ``"task_metric"``, see above.
        task_metric: ``M`` for ``psi_loss="task_metric"``; ``None`` estimates it per batch.
        loss_function: distance for the psi regression: ``"l2"``, ``"l1"`` or ``"smooth_l1"``.
        alpha_init: initial temperature.
        min_alpha: lower bound of alpha (``None`` or ``0``: none), clamped as in ``SACLoss``.
        max_alpha: upper bound of alpha (``None``: none).
        fixed_alpha: keep alpha at ``alpha_init`` (``loss_alpha`` then carries no gradient).
        target_entropy: ``"auto"`` (``-action_dim``, from ``action_spec`` or the actor's spec)
            or a number.
        action_spec: the action spec, when the actor has none.
        delay_actor: only ``False``: the next action comes from the online actor, as in
            ``SACLoss`` without a value network (where a target actor is never read).
        delay_qvalue: keep target psi parameters (updated by ``SoftUpdate``); ``False``
            bootstraps on the online psi, detached.
        delay_value: accepted for ``SACLoss``'s sake; there is no value network to delay.
        separate_losses: parameters psi shares with the actor are trained by ``loss_actor``
            only (``SACLoss``'s meaning).
        use_prioritized_weights: ``"auto"`` / ``True`` weigh the batch by its
            ``priority_weight`` entry when present; ``False`` ignores it.
        skip_done_states: run the actor and target psi only on next states that bootstrap:
            it reads ``terminated`` (``SACLoss`` reads ``done``, which also skips truncated
            states whose target still needs psi). Data-dependent shapes: under
            ``torch.compile`` it splits the graph.
        reduction: ``"mean"`` or ``"sum"`` over the batch, or ``"none"`` (per-sample losses,
            an output with the batch's shape).
        scalar_output_mode: with ``reduction="none"``: ``"exclude"`` the scalar diagnostics
            or keep them as ``"non_tensor"`` entries (``None`` warns and excludes, as ``SACLoss``).
        critic_loss_key: the output name of the psi loss, ``"loss_psi"`` or ``"loss_qvalue"``.
        deactivate_vmap: loop over the twins instead of vmap.
        gamma: refused, as in ``SACLoss``: set it with ``make_value_estimator(gamma=...)``.
        priority_key: refused, as in ``SACLoss``: use ``set_keys(priority=...)``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.objectives import SoftUpdate
        >>> from acsf_torchrl.modules import SuccessorFeatureNet, TaskWeightNet, make_actor
        >>> from acsf_torchrl.objectives import SFSACLoss
        >>> actor = make_actor(3, 2, action_dim=2, num_cells=(16,))
        >>> psi = SuccessorFeatureNet(3, 2, 2, 4, num_cells=(16,))
        >>> loss = SFSACLoss(actor, psi, task_weight_network=TaskWeightNet(2, 4))
        >>> loss.make_value_estimator(gamma=0.9)
        >>> updater = SoftUpdate(loss, tau=0.005)
        >>> batch = TensorDict({
        ...     "observation": torch.randn(8, 3), "action": torch.rand(8, 2), "goal": torch.randn(8, 2),
        ...     "next": {"observation": torch.randn(8, 3), "features": torch.randn(8, 4),
        ...              "terminated": torch.zeros(8, 1, dtype=torch.bool)},
        ... }, batch_size=[8])
        >>> out = loss(batch)
        >>> sorted(out.keys())
        ['alpha', 'entropy', 'loss_actor', 'loss_alpha', 'loss_psi', 'psi_td_error', 'q_value']
        >>> sum(v for k, v in out.items() if k.startswith("loss_")).backward()
        >>> batch["td_error"].shape
        torch.Size([8])
        >>> updater.step()
    """

    @dataclass
    class _AcceptedKeys:
        """Tensordict keys the loss reads and writes (change them with ``set_keys``).

        Attributes:
            action: the action (and where the resampled action goes).
            goal: the task description; ``("next", goal)`` falls back on it.
            features: ``phi``, read under ``"next"``.
            task_weights: ``w``, read from the batch when there is no ``task_weight_network``.
            successor_features: the psi network's output.
            log_prob: the actor's log-probability key.
            reward: the reward, read under ``"next"`` (only for ``loss_task_weights`` and NaN checks).
            terminated: bootstrapping stops on it only (never on truncation), read under ``"next"``.
            priority: where the priority for prioritised replay is written.
            priority_weight: importance weights of prioritised replay, if present.
        """

        action: NestedKey = keys.ACTION
        goal: NestedKey = keys.GOAL
        features: NestedKey = keys.FEATURES_LEAF
        task_weights: NestedKey = keys.TASK_WEIGHTS
        successor_features: NestedKey = keys.SUCCESSOR_FEATURES
        log_prob: NestedKey = keys.SAMPLE_LOG_PROB
        reward: NestedKey = keys.REWARD
        terminated: NestedKey = keys.TERMINATED
        priority: NestedKey = keys.PRIORITY
        priority_weight: NestedKey = keys.PRIORITY_WEIGHT

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys
    default_value_estimator = ValueEstimators.TD0
    SUPPORTED_VALUE_ESTIMATORS: ClassVar[tuple[ValueEstimators, ...]] = (ValueEstimators.TD0,)

    actor_network: TensorDictModule
    actor_network_params: TensorDictParams
    target_actor_network_params: TensorDictParams
    psi_network: TensorDictModule
    psi_network_params: TensorDictParams
    target_psi_network_params: TensorDictParams
    task_weight_network: TensorDictModule | None
    task_weight_network_params: TensorDictParams | None
    target_task_weight_network_params: TensorDictParams | None

    def __init__(
        self,
        actor_network: ProbabilisticTensorDictSequential,
        psi_network: TensorDictModule | list[TensorDictModule] | None = None,
        value_network: TensorDictModule | None = None,
        *,
        qvalue_network: TensorDictModule | list[TensorDictModule] | None = None,
        task_weight_network: TensorDictModule | None = None,
        train_task_weights: bool = False,
        num_qvalue_nets: int = 2,
        twin_rule: str = "feature_mean",
        entropy_in: str = "features",
        psi_loss: str = "per_feature",
        task_metric: Tensor | None = None,
        loss_function: str = "l2",
        alpha_init: float = 1.0,
        min_alpha: float | None = None,
        max_alpha: float | None = None,
        fixed_alpha: bool = False,
        target_entropy: str | float = "auto",
        action_spec: TensorSpec | None = None,
        delay_actor: bool = False,
        delay_qvalue: bool = True,
        delay_value: bool = True,
        separate_losses: bool = False,
        use_prioritized_weights: str | bool = "auto",
        skip_done_states: bool = False,
        reduction: str = "mean",
        scalar_output_mode: str | None = None,
        critic_loss_key: str = "loss_psi",
        deactivate_vmap: bool = False,
        gamma: float | None = None,
        priority_key: str | None = None,
    ) -> None:
        psi_network = resolve_psi_network(psi_network, qvalue_network)
        refuse_sac_only_arguments(
            value_network=value_network,
            delay_actor=delay_actor,
            gamma=gamma,
            priority_key=priority_key,
        )
        del delay_value  # SACLoss's option for its value network, which SF-SAC has not
        for name, value, allowed in (
            ("twin_rule", twin_rule, TWIN_RULES),
            ("entropy_in", entropy_in, ENTROPY_PLACEMENTS),
            ("psi_loss", psi_loss, PSI_LOSSES),
            ("reduction", reduction, ("mean", "sum", "none")),
            ("scalar_output_mode", scalar_output_mode, SCALAR_OUTPUT_MODES),
            ("critic_loss_key", critic_loss_key, CRITIC_LOSS_KEYS),
        ):
            if value not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, got {value!r}.")
        if psi_loss == "task_metric" and loss_function != "l2":
            raise ValueError(
                f"psi_loss='task_metric' is a quadratic form: it needs loss_function='l2', "
                f"got {loss_function!r} (psi_loss='q' accepts any distance)."
            )
        if task_metric is not None and psi_loss != "task_metric":
            raise ValueError(
                f"task_metric is only used by psi_loss='task_metric', not {psi_loss!r}."
            )
        if reduction == "none" and scalar_output_mode is None:
            warnings.warn(  # SACLoss's behaviour: per-sample losses leave no room for scalars
                "SFSACLoss with reduction='none' leaves the scalar diagnostics (alpha, entropy, "
                "q_value, psi_td_error) out of its output; pass scalar_output_mode='exclude' to "
                "silence this or 'non_tensor' to keep them as non-tensor entries.",
                UserWarning,
                stacklevel=2,
            )
            scalar_output_mode = "exclude"
        super().__init__()
        self.twin_rule, self.entropy_in, self.reduction = twin_rule, entropy_in, reduction
        self.psi_loss, self.critic_loss_key = psi_loss, critic_loss_key
        self.scalar_output_mode, self.skip_done_states = scalar_output_mode, skip_done_states
        self.use_prioritized_weights = use_prioritized_weights
        self.delay_actor, self.delay_qvalue = False, delay_qvalue
        self._entropy_scale_checked = entropy_in != "features"
        if task_metric is not None:
            task_metric = torch.as_tensor(task_metric, dtype=torch.float32)
            if task_metric.ndim != 2 or task_metric.shape[0] != task_metric.shape[1]:
                raise ValueError(
                    f"task_metric must be a square [D', D'] matrix, got shape {tuple(task_metric.shape)}."
                )
            if not torch.allclose(task_metric, task_metric.T, atol=1e-6):
                raise ValueError("task_metric must be symmetric (a second moment E[w w^T]).")
        self.register_buffer("task_metric", task_metric)
        self.num_qvalue_nets, self.loss_function = num_qvalue_nets, loss_function
        self.deactivate_vmap, self.train_task_weights = deactivate_vmap, train_task_weights
        self.convert_to_functional(actor_network, "actor_network")
        # separate_losses: parameters psi shares with the actor are trained by loss_actor only
        shared = list(actor_network.parameters()) if separate_losses else None
        self.convert_to_functional(
            psi_network,
            "psi_network",
            num_qvalue_nets,
            create_target_params=delay_qvalue,
            compare_against=shared,
        )
        psi_reference = psi_network[0] if isinstance(psi_network, (list, tuple)) else psi_network
        if task_weight_network is None:
            if train_task_weights:
                raise ValueError("train_task_weights=True needs a task_weight_network.")
            self.__dict__["task_weight_network"] = None
            self.task_weight_network_params = None
        else:
            self.convert_to_functional(task_weight_network, "task_weight_network")
            if not train_task_weights:  # frozen: keep the weights as buffers, not parameters
                frozen = self.task_weight_network_params.apply(lambda p: p.data.clone())
                self.task_weight_network_params = TensorDictParams(frozen, no_convert=True)
        device = next(self.parameters()).device
        if fixed_alpha:
            self.register_buffer("log_alpha", torch.tensor(math.log(alpha_init), device=device))
        else:
            self.log_alpha = torch.nn.Parameter(torch.tensor(math.log(alpha_init), device=device))
        low, high = log_alpha_bounds(min_alpha, max_alpha)
        for name, bound in (("min_log_alpha", low), ("max_log_alpha", high)):
            self.register_buffer(
                name, None if bound is None else torch.tensor(bound, device=device)
            )
        self.register_buffer(
            "target_entropy",
            torch.tensor(self._target_entropy(target_entropy, action_spec), device=device),
        )
        self._make_vmap()
        self.set_keys(
            log_prob=getattr(actor_network, "log_prob_keys", [keys.SAMPLE_LOG_PROB])[0],
            action=getattr(actor_network, "dist_sample_keys", [keys.ACTION])[0],
            successor_features=psi_reference.out_keys[0],
        )
        if task_weight_network is not None:
            self.set_keys(task_weights=task_weight_network.out_keys[0])

    # SACLoss's names for the critic, so optimisers and updaters written for it find psi
    @property
    def qvalue_network(self) -> TensorDictModule:
        """The psi network under SACLoss's name."""
        return self.psi_network

    @property
    def qvalue_network_params(self) -> TensorDictParams:
        """The stacked twin psi parameters under SACLoss's name."""
        return self.psi_network_params

    @property
    def target_qvalue_network_params(self) -> TensorDictParams:
        """The target psi parameters under SACLoss's name."""
        return self.target_psi_network_params

    def _target_entropy(self, target_entropy: str | float, action_spec: TensorSpec | None) -> float:
        if target_entropy != "auto":
            return float(target_entropy)
        spec = action_spec if action_spec is not None else getattr(self.actor_network, "spec", None)
        if spec is None:
            raise ValueError("target_entropy='auto' needs an action_spec or an actor with a spec.")
        if isinstance(spec, Composite):
            spec = spec[self.tensor_keys.action]
        return -float(spec.shape[-1:].numel())

    def _make_vmap(self) -> None:
        self._vmap_psi = _vmap_func(
            self.psi_network,
            (None, 0),
            randomness=self.vmap_randomness,
            pseudo_vmap=self.deactivate_vmap,
        )

    def make_value_estimator(
        self, value_type: ValueEstimators | None = None, **hyperparams
    ) -> None:
        """Set the discount: ``make_value_estimator(gamma=0.99)``; only TD(0) is supported."""
        value_type, hp = self._prepare_value_estimator_kwargs(value_type, **hyperparams)
        if value_type is not None:
            supported = self.SUPPORTED_VALUE_ESTIMATORS
            dispatch_value_estimator(self, value_type, supported=supported, **hp)

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        pass  # the estimator only holds gamma; the target is computed in _psi_target

    @property
    def in_keys(self) -> list[NestedKey]:
        """Every key the loss reads (the next goal is optional, it falls back on the goal)."""
        k = self.tensor_keys
        root = dict.fromkeys([*self.actor_network.in_keys, *self.psi_network.in_keys])
        root = [key for key in root if key != k.action]
        found = [k.action, *root, ("next", k.features), ("next", k.terminated)]
        found += [("next", key) for key in root if key != k.goal]
        if self.task_weight_network is None:
            found.append(k.task_weights)
        else:
            found += self.task_weight_network.in_keys
        if self.train_task_weights:
            found.append(("next", k.reward))
        return list(dict.fromkeys(found))

    @property
    def out_keys(self) -> list[str]:
        """The entries of the output: ``loss_*`` (trainable) and detached diagnostics.

        ``select_out_keys("loss_actor", "loss_psi")`` keeps only those, as with ``SACLoss``.
        """
        if self.__dict__.get("_out_keys") is None:
            losses = [self.critic_loss_key, "loss_actor", "loss_alpha"]
            losses += ["loss_task_weights"] if self.train_task_weights else []
            return [*losses, "alpha", "entropy", "q_value", "psi_td_error"]
        return self._out_keys

    @out_keys.setter
    def out_keys(self, values: list[str]) -> None:
        self._out_keys = list(values)

    @property
    def _alpha(self) -> Tensor:
        if self.min_log_alpha is not None or self.max_log_alpha is not None:
            self.log_alpha.data.clamp_(self.min_log_alpha, self.max_log_alpha)  # as SACLoss
        return self.log_alpha.detach().exp()

    # LossModule's protected helpers, as SACLoss uses them: pinned by tests/test_private_names.py
    def _reduce(self, loss: Tensor, tensordict: TensorDictBase) -> Tensor:
        weights = self._maybe_get_priority_weight(tensordict)
        return self._reduce_loss(loss, tensordict=tensordict, weights=weights)

    def _task_weights(self, tensordict: TensorDictBase) -> Tensor:
        if self.task_weight_network is None:
            return tensordict.get(self.tensor_keys.task_weights)
        td_w = tensordict.select(*self.task_weight_network.in_keys)
        with self.task_weight_network_params.to_module(
            self.task_weight_network, preserve_module_state=False
        ):
            return self.task_weight_network(td_w).get(self.task_weight_network.out_keys[0])

    def _check_inputs(self, tensordict: TensorDictBase) -> tuple[Tensor, Tensor]:
        check_keys(tensordict, self.in_keys)
        phi = tensordict.get(("next", self.tensor_keys.features))
        w = self._task_weights(tensordict)
        check_batch(
            tensordict, phi, w, self.tensor_keys, in_keys=self.in_keys, dtype=self.log_alpha.dtype
        )
        if not self._entropy_scale_checked and not torch.compiler.is_compiling():
            self._entropy_scale_checked = True  # once: a sync per batch would cost every update
            warn_entropy_scale(w)
        return phi, w

    # ---- the SF math --------------------------------------------------------------------------
    def _q(self, psi: Tensor, w: Tensor) -> Tensor:
        """``Q = psi . w`` (eq. 4), plus the entropy component for ``entropy_in="separate"``."""
        d = w.shape[-1]
        return (psi[..., :d] * w).sum(-1) + (psi[..., d] if psi.shape[-1] > d else 0.0)

    def _select_twin(self, psi: Tensor, w: Tensor) -> Tensor:
        """One ``[*B, D']`` psi out of the ``[n, *B, D']`` twins, by ``twin_rule``."""
        if self.twin_rule == "elementwise":
            return psi.min(0).values
        # Section 3.2.1 takes the twin with the lower *mean* over features, Algorithm 1 writes a
        # *sum* over d: the same twin (mean = sum / D).
        score = psi.mean(-1) if self.twin_rule == "feature_mean" else self._q(psi, w)
        return psi.take_along_dim(score.argmin(0)[None, ..., None], dim=0)[0]

    def _next_value(self, next_td: TensorDictBase, phi: Tensor) -> Tensor:
        """``[n, *B, D']`` psi_target(s', a') plus the entropy bonus, with ``a' ~ pi(.|s')``."""
        k = self.tensor_keys
        with (
            set_exploration_type(ExplorationType.RANDOM),
            self.actor_network_params.to_module(self.actor_network, preserve_module_state=False),
        ):
            next_action, next_log_prob = compute_rsample_log_prob(
                self.actor_network.get_dist(next_td.select(*self.actor_network.in_keys))
            )
        next_td.set(k.action, next_action)
        next_td = next_td.select(*self.psi_network.in_keys)
        next_psi = self._vmap_psi(next_td, self.target_psi_network_params).get(k.successor_features)
        check_psi(next_psi, phi, psi_key=k.successor_features, entropy_in=self.entropy_in)
        bonus = -self._alpha * next_log_prob.unsqueeze(-1)  # [*B, 1]
        if self.entropy_in == "features":  # eq. 5: the bonus enters every feature
            return next_psi + bonus
        return next_psi + torch.cat([torch.zeros_like(phi), bonus], -1)

    @torch.no_grad()
    def _psi_target(self, tensordict: TensorDictBase, phi: Tensor, w: Tensor) -> Tensor:
        k = self.tensor_keys
        next_td = tensordict.get("next").copy()
        if next_td.get(k.goal, None) is None and tensordict.get(k.goal, None) is not None:
            next_td.set(k.goal, tensordict.get(k.goal))
        terminated = tensordict.get(("next", k.terminated))
        if self.skip_done_states:  # the actor and psi run on the states that bootstrap only
            live = ~terminated.squeeze(-1)
            d_out = phi.shape[-1] + int(self.entropy_in == "separate")
            next_value = phi.new_zeros((self.num_qvalue_nets, *live.shape, d_out))
            if live.any():
                next_value[:, live] = self._next_value(next_td[live], phi[live])
        else:
            next_value = self._next_value(next_td, phi)
        if self.entropy_in == "features":
            target_phi = phi
        else:  # the bonus is the last, separate component (its phi is 0)
            target_phi = torch.cat([phi, torch.zeros_like(phi[..., :1])], -1)
        not_terminated = (~terminated).int()
        # eq. 12-13: y = phi + gamma (1 - d) (psi_target(s', a', g) - alpha log pi(a'|s', g)).
        # The paper's eq. 13 writes psi(s, a) inside the target: a typo, it must be
        # psi_target(s', a') with a' ~ pi(.|s', g), as in Algorithm 1 and SAC.
        gamma = self.value_estimator.gamma
        return target_phi + gamma * not_terminated * self._select_twin(next_value, w)

    def _metric(self, w_q: Tensor) -> Tensor:
        """``M = E_g[w w^T]``, ``[D', D']``: the given ``task_metric`` or the batch's ``W^T W / B``."""
        if self.task_metric is not None:
            if self.task_metric.shape[-1] != w_q.shape[-1]:
                raise ValueError(
                    f"SFSACLoss: task_metric has shape {tuple(self.task_metric.shape)} but Q weighs "
                    f"{w_q.shape[-1]} psi components: it must be [{w_q.shape[-1]}, {w_q.shape[-1]}]."
                )
            return self.task_metric
        flat = w_q.reshape(-1, w_q.shape[-1])
        return flat.T @ flat / flat.shape[0]

    def _psi_loss(
        self, tensordict: TensorDictBase, phi: Tensor, w: Tensor
    ) -> tuple[Tensor, Tensor]:
        target = self._psi_target(tensordict, phi, w)
        td_psi = tensordict.select(*self.psi_network.in_keys)
        psi = self._vmap_psi(td_psi, self.psi_network_params)[self.tensor_keys.successor_features]
        if self.psi_loss == "per_feature":  # eq. 12
            loss = distance_loss(psi, target.expand_as(psi), loss_function=self.loss_function)
            td_error = (psi - target).detach().norm(dim=-1).max(0).values
            return self._reduce(loss.mean(-1).sum(0), tensordict), td_error
        # Q space: psi_H (the separate entropy component) has the fixed weight 1
        w_q = torch.cat([w, torch.ones_like(w[..., :1])], -1) if psi.shape[-1] > w.shape[-1] else w
        q, q_target = (psi * w_q).sum(-1), (target * w_q).sum(-1)
        loss = distance_loss(q, q_target.expand_as(q), loss_function=self.loss_function)
        if self.psi_loss == "task_metric":
            error = psi - target
            loss = 0.5 * (loss + torch.einsum("...i,ij,...j->...", error, self._metric(w_q), error))
        td_error = (q - q_target).detach().abs().max(0).values
        return self._reduce(loss.sum(0), tensordict), td_error

    def _actor_loss(self, tensordict: TensorDictBase, w: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        with (
            set_exploration_type(ExplorationType.RANDOM),
            self.actor_network_params.to_module(self.actor_network, preserve_module_state=False),
        ):
            dist = self.actor_network.get_dist(tensordict.select(*self.actor_network.in_keys))
            action, log_prob = compute_rsample_log_prob(dist)
        td_q = tensordict.select(*self.psi_network.in_keys, strict=False)
        td_q.set(self.tensor_keys.action, action)
        # Algorithm 1 evaluates the actor's Q with psi_target; like SAC and pytorch_sac (which
        # the paper extends) we use the online psi, detached, so the actor trains psi not at all.
        psi = self._vmap_psi(td_q, self.psi_network_params.detach())
        q = self._q(psi.get(self.tensor_keys.successor_features), w).min(0).values
        loss = self._reduce(self._alpha * log_prob - q, tensordict)
        return loss, log_prob.detach(), q.detach()

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Compute the losses; writes only the priority key into ``tensordict``."""
        phi, w_graph = self._check_inputs(tensordict)
        w = w_graph.detach()
        loss_psi, td_error = self._psi_loss(tensordict, phi, w)
        loss_actor, log_prob, q = self._actor_loss(tensordict, w)
        loss_alpha = self._reduce(-self.log_alpha * (log_prob + self.target_entropy), tensordict)
        out = {self.critic_loss_key: loss_psi, "loss_actor": loss_actor, "loss_alpha": loss_alpha}
        if self.train_task_weights:  # eq. 9 with p = 2: fit w to the reward, phi fixed
            reward = tensordict.get(("next", self.tensor_keys.reward)).squeeze(-1)
            residual = (phi.detach() * w_graph).sum(-1) - reward
            out["loss_task_weights"] = self._reduce(residual.pow(2), tensordict)
        tensordict.set(self.tensor_keys.priority, td_error)
        scalars = {
            "alpha": self._alpha,
            "entropy": -log_prob.mean(),
            "q_value": q.mean(),
            "psi_td_error": td_error.mean(),
        }
        if self.reduction != "none":
            return TensorDict({**out, **scalars}, batch_size=[])
        td_out = TensorDict(out, batch_size=tensordict.batch_size)  # per-sample losses
        if self.scalar_output_mode == "non_tensor":
            for name, value in scalars.items():
                td_out.set_non_tensor(name, value)
        return td_out
