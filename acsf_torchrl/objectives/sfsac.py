"""SF-SAC: Soft Actor-Critic whose critic learns successor features (paper 3.2.1, A.1, Alg. 1)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.nn import ProbabilisticTensorDictSequential, TensorDictModule, dispatch
from tensordict.utils import NestedKey
from torch import Tensor
from torchrl.data import TensorSpec
from torchrl.objectives import LossModule
from torchrl.objectives.utils import (  # private in TorchRL (SACLoss uses both): pinned by
    _cache_values,  # tests/test_private_names.py
    _vmap_func,
)

from acsf_torchrl import keys
from acsf_torchrl.modules.actor import actor_rsample_log_prob
from acsf_torchrl.modules.twins import stacked_forward
from acsf_torchrl.objectives._bound import BoundModule
from acsf_torchrl.objectives._checks import (
    as_task_metric,
    check_batch,
    check_keys,
    check_options,
    check_psi,
    warn_entropy_scale,
)
from acsf_torchrl.objectives._sac_args import (
    SACLossProtocol,
    log_alpha_bounds,
    refuse_sac_only_arguments,
    resolve_psi_network,
)
from acsf_torchrl.objectives.functional import psi_td_loss, select_twin, successor_q

__all__ = ["SFSACLoss"]


class SFSACLoss(SACLossProtocol, LossModule):
    r"""The ACSF loss: SAC with a twin successor-feature critic ``psi`` and ``Q = psi . w``.

    The critic regresses ``psi(s, a, g)`` (a ``D``-vector) on the features
    ``phi(s, a, s')`` instead of the reward (eq. 12-13)::

        y = phi + gamma * (1 - terminated) * (psi_target(s', a', g) - alpha * log pi(a'|s', g))
        a' ~ pi(.|s', g)

    and the actor maximises ``min_i psi_i(s, a~, g) . w(g) - alpha * log pi(a~|s, g)`` with the
    reparameterisation trick (Algorithm 1). Temperature tuning is SAC's. With ``D = 1``,
    ``phi = r``, ``w = 1``, ``entropy_in="features"`` and ``twin_rule="elementwise"`` every
    loss and gradient equals :class:`torchrl.objectives.SACLoss` with ``loss_function="l2"``.

    Which configuration to use: ``twin_rule="q"`` and ``entropy_in="separate"``;
    ``psi_loss="q"`` when the replay relabels goals with reached ones (HER: each batch's goals
    are already spread, the recipe default), else ``psi_loss="task_metric"``, which keeps psi
    right for the task distribution's other goals too. Around the loss, the recipe also starts
    psi at the successor features of resting on the goal
    (``SuccessorFeatureNet(baseline=SuccessorBaseline(..., reads="goal"))``), standardises the
    inputs of psi and the actor (``standardize_inputs=True``, ``calibrate_inputs``) and, with
    HER, keeps LayerNorm out of psi (``layer_norm=False``: it learned faster without; on raw
    inputs without HER ``layer_norm=True`` helped). The class
    defaults are the paper's critic (``psi_loss="per_feature"``, ``twin_rule="feature_mean"``),
    kept exactly. For GPI, score the soft ``Q`` or train with ``entropy_loss="own"``. Why the
    options differ and what each measured: ``docs/concepts.md`` (numbers in ``docs/results/``).

    Options (``e = psi - y`` is one twin's error; ``Q = psi . w``, plus ``psi_H`` weighted 1
    with ``entropy_in="separate"``):

    - ``twin_rule``, the target twin: ``"feature_mean"`` (paper, 3.2.1) the one with the lower
      mean of psi over features (Algorithm 1's sum: the same twin); ``"q"`` the one with the
      lower ``Q``, SAC's clipped double Q; ``"elementwise"`` the minimum per feature, mixing
      twins (SAC's minimum only for ``D = 1``, ``w = 1``); the actor uses the lower ``Q_i``.
    - ``entropy_in``: ``"features"`` (paper, eq. 5) adds ``-alpha * log pi`` to every component
      of the target, so ``Q`` carries the bonus times ``sum(w)`` (the first batch with
      ``sum(w)`` away from 1 warns); ``"separate"`` gives psi ``D + 1`` outputs
      (``SuccessorFeatureNet(..., entropy_component=True)``), the last one ``psi_H`` learning
      the bonus alone, so ``Q`` is the soft Q for any ``w``.
    - ``psi_loss``: ``"per_feature"`` (paper, eq. 12) ``mean_k e_k^2``; ``"q"`` own-task TD
      in Q space, ``(e . w)^2`` (``loss_function`` applies to ``psi . w - y . w``, as
      controllable_agent's ``q_loss``); ``"task_metric"`` ``((e . w)^2 + e^T M e) / 2`` with
      ``M = E_g[w(g) w(g)^T]``: ``task_metric=None`` estimates ``M`` per batch as ``W^T W / B``
      (unbiased for the replay's task distribution, and it follows that distribution), or pass
      a ``[D', D']`` tensor for a known goal distribution; ``"l2"`` only (a quadratic form).
      With ``D = 1``, ``w = 1`` every option is SAC's squared TD error. The loss is summed
      over twins (as ``SACLoss``; eq. 12's factor 1/2 is dropped, as in SAC).
    - ``entropy_loss`` (Q-space losses, separate ``psi_H``): ``"in_q"`` counts ``psi_H``'s error in
      ``Q``'s; ``"own"`` adds ``(e_H)^2`` to the features' loss instead (see ``psi_td_loss``).

    Task weights come from ``task_weight_network`` (frozen by default: its parameters are
    buffers; ``train_task_weights=True`` trains them by ``loss_task_weights``, eq. 9's fit
    ``(phi . w - r)^2`` on ``("next", "reward")``) or, without one, from the batch's
    ``"task_weights"``; psi and the actor see ``w`` detached. Features are read from
    ``("next", "features")``; the next goal from ``("next", "goal")``, else ``"goal"``.

    Inputs are checked before anything is written: a missing key raises ``KeyError``; an
    empty batch, disagreeing ``D`` of psi, phi and w, or a NaN / inf in any floating input
    ``ValueError`` (under ``torch.compile``: an async assert, a ``RuntimeError`` with the same
    message, so the forward compiles without graph breaks); a ``terminated`` that is not
    ``torch.bool`` or a floating dtype other than the networks' ``TypeError``. Only the
    priority key (``"td_error"``: the largest twin's ``|e|`` for ``"per_feature"``, its
    ``|e . w|`` otherwise) is written to the input.

    A drop-in for :class:`torchrl.objectives.SACLoss`: its arguments are accepted where they
    mean something here (``qvalue_network=`` is the psi network, ``delay_qvalue``,
    ``min_alpha`` / ``max_alpha``, ``separate_losses``, ...) and refused by name otherwise; the
    critic is also ``qvalue_network`` / ``qvalue_network_params`` /
    ``target_qvalue_network_params``, and ``critic_loss_key="loss_qvalue"`` names its loss as
    ``SACLoss`` does (every argument and output: ``docs/sacloss_migration.md``). One default
    differs on purpose: ``loss_function="l2"`` (``SACLoss``: ``"smooth_l1"``), since eq. 12
    regresses psi in squared error and ``"task_metric"`` needs it.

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
        entropy_loss: ``"in_q"`` or ``"own"`` (``entropy_in="separate"`` only), see above.
        task_metric: ``M`` for ``psi_loss="task_metric"``; ``None`` estimates it per batch.
        loss_function: distance for the psi regression: ``"l2"``, ``"l1"`` or ``"smooth_l1"``.
        alpha_init: initial temperature.
        min_alpha: lower bound of alpha (``None`` or ``0``: none), clamped as in ``SACLoss``.
        max_alpha: upper bound of alpha (``None``: none).
        fixed_alpha: keep alpha at ``alpha_init`` (``loss_alpha`` then carries no gradient).
        target_entropy: ``"auto"`` (``-action_dim`` of the action spec) or a number.
        action_spec: the action spec, when the actor has none.
        delay_actor: only ``False``: the online actor acts in the target, as in ``SACLoss``.
        delay_qvalue: keep target psi parameters (updated by ``SoftUpdate``); ``False``
            bootstraps on the online psi, detached.
        delay_value: accepted for ``SACLoss``'s sake; there is no value network to delay.
        separate_losses: parameters psi shares with the actor train by ``loss_actor`` only.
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
        deactivate_vmap: loop over the twins (``False``: an MLP psi runs them as one batched
            matmul per layer, ``twins.stacked_forward``; any other psi under TorchRL's vmap).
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
        entropy_loss: str = "in_q",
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
        super().__init__()
        self.twin_rule, self.entropy_in, self.reduction = twin_rule, entropy_in, reduction
        self.psi_loss, self.critic_loss_key = psi_loss, critic_loss_key
        self.entropy_loss, self.loss_function = entropy_loss, loss_function
        self.scalar_output_mode, self.skip_done_states = scalar_output_mode, skip_done_states
        self.scalar_output_mode = check_options(self, task_metric)  # before any network is kept
        self.use_prioritized_weights = use_prioritized_weights
        self.delay_actor, self.delay_qvalue = False, delay_qvalue
        self._entropy_scale_checked = entropy_in != "features"
        task_metric = None if task_metric is None else as_task_metric(task_metric)
        self.register_buffer("task_metric", task_metric)
        self.num_qvalue_nets = num_qvalue_nets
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
        self._bound_actor, self._bound_task_weights = BoundModule(), BoundModule()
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

    def _make_vmap(self) -> None:
        batched = None if self.deactivate_vmap else stacked_forward(self.psi_network)
        self._vmap_psi = batched or _vmap_func(
            self.psi_network,
            (None, 0),
            randomness=self.vmap_randomness,
            pseudo_vmap=self.deactivate_vmap,
        )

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

    def _task_weights(self, tensordict: TensorDictBase) -> Tensor:
        net = self.task_weight_network
        if net is None:
            return tensordict.get(self.tensor_keys.task_weights)
        td_w, params = tensordict.select(*net.in_keys), self.task_weight_network_params
        if params.is_empty():  # a closed form (eq. 8): nothing to swap
            return net(td_w).get(net.out_keys[0])
        with self._bound_task_weights(net, params) as module:
            return module(td_w).get(net.out_keys[0])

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

    # ---- the SF math (acsf_torchrl.objectives.functional) ----------------------------------
    def _next_value(self, next_td: TensorDictBase, phi: Tensor) -> Tensor:
        """``[n, *B, D']`` psi_target(s', a') plus the entropy bonus, with ``a' ~ pi(.|s')``."""
        k = self.tensor_keys
        with self._bound_actor(self.actor_network, self.actor_network_params) as actor:
            next_action, next_log_prob = actor_rsample_log_prob(actor, next_td)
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
        return target_phi + gamma * not_terminated * select_twin(next_value, w, self.twin_rule)

    def _psi_loss(
        self, tensordict: TensorDictBase, phi: Tensor, w: Tensor
    ) -> tuple[Tensor, Tensor]:
        target = self._psi_target(tensordict, phi, w)
        td_psi = tensordict.select(*self.psi_network.in_keys)
        psi = self._vmap_psi(td_psi, self.psi_network_params)[self.tensor_keys.successor_features]
        loss, td_error = psi_td_loss(
            psi,
            target,
            w,
            psi_loss=self.psi_loss,
            loss_function=self.loss_function,
            task_metric=self.task_metric,
            entropy_loss=self.entropy_loss,
        )
        return self._reduce(loss.sum(0), tensordict), td_error

    @property
    @_cache_values
    def _cached_detached_psi_params(self) -> TensorDictBase:
        # as SACLoss's _cached_detached_qvalue_params: made once, not per update; the detached
        # tensors share the parameters' storage (Adam steps them in place), and LossModule
        # drops the cache when .to() / .double() replace them
        return self.psi_network_params.detach()

    def _actor_loss(self, tensordict: TensorDictBase, w: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        with self._bound_actor(self.actor_network, self.actor_network_params) as actor:
            action, log_prob = actor_rsample_log_prob(actor, tensordict)
        td_q = tensordict.select(*self.psi_network.in_keys, strict=False)
        td_q.set(self.tensor_keys.action, action)
        # Algorithm 1 evaluates the actor's Q with psi_target; like SAC and pytorch_sac (which
        # the paper extends) we use the online psi, detached, so the actor trains psi not at all.
        psi = self._vmap_psi(td_q, self._cached_detached_psi_params)
        q = successor_q(psi.get(self.tensor_keys.successor_features), w).min(0).values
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
