"""Generalised policy improvement (GPI, Barreto et al. 2017) over a library of SF policies.

A goal-conditioned ACSF agent is a whole family of policies ``pi(.|s, g)`` with their
successor features ``psi(s, a, g)``. For a new task ``w`` (e.g. from
:func:`~acsf_torchrl.task_inference.infer_task_weights`), ``Q_i(s, a) = psi(s, a, g_i) . w`` is
the value of ``pi_i = pi(.|s, g_i)`` on that task (eq. 4), and GPI acts with::

    pi_GPI(s) = argmax_a max_i Q_i(s, a)

With continuous actions the ``argmax_a`` runs over candidate actions: each ``pi_i``'s mean
and ``num_samples`` samples, and optionally ``num_uniform`` actions drawn uniformly in the
action space, which no library policy proposes. Because every ``pi_i``'s own action is a
candidate, the GPI theorem still holds for this restricted argmax:
``Q^{pi_GPI} >= max_i Q^{pi_i}`` (up to the error in ``psi``). The library's proposals alone
stay near where its policies go; the uniform ones let GPI take the action that no policy
takes but that is worth most under some ``Q_i`` (on a new goal between the library's goals:
staying there), as the theorem's ``argmax`` over all actions does.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torch import Tensor, nn
from torchrl.data import TensorSpec

from acsf_torchrl import keys
from acsf_torchrl.modules import FeatureStandardizer
from acsf_torchrl.objectives.functional import successor_q

__all__ = ["GPIPolicy", "TwinSuccessorFeatures"]


class TwinSuccessorFeatures(nn.Module):
    """One psi network run with each of its twin parameter sets: ``[n, *B, D']``.

    Args:
        psi_network: a :class:`~acsf_torchrl.modules.SuccessorFeatureNet` (or any
            TensorDictModule writing successor features).

    Keyword Args:
        params: parameters stacked on a leading twin dimension (an ``SFSACLoss``'s
            ``psi_network_params``); ``None`` uses the network's own parameters (``n = 1``).
            The parameters are held detached, sharing storage with ``params``.
        feature_dim: ``D``; read from ``psi_network.feature_dim`` when not given (``None``
            when neither says: ``w``'s size is then checked against psi's output only).
        entropy_component: psi's last output is the entropy component of
            ``SFSACLoss(entropy_in="separate")``; read from ``psi_network.entropy_component``
            when not given, else ``False``.

    Examples:
        >>> from acsf_torchrl.modules import SuccessorFeatureNet
        >>> psi = TwinSuccessorFeatures(SuccessorFeatureNet(3, 2, 2, 4, num_cells=(8,)))
        >>> td = TensorDict(observation=torch.zeros(5, 3), action=torch.zeros(5, 2),
        ...                 goal=torch.zeros(5, 2), batch_size=[5])
        >>> psi(td).shape, psi.num_twins, psi.feature_dim, psi.entropy_component
        (torch.Size([1, 5, 4]), 1, 4, False)
    """

    def __init__(
        self,
        psi_network: TensorDictModuleBase,
        *,
        params: TensorDictBase | None = None,
        feature_dim: int | None = None,
        entropy_component: bool | None = None,
    ) -> None:
        super().__init__()
        self.psi_network = psi_network
        if params is None:
            params = TensorDict.from_module(psi_network).expand(1)
        if params.ndim != 1:
            raise ValueError(f"params must have one leading twin dim, got {params.batch_size}.")
        self.params = TensorDictParams(params.detach(), no_convert=True)
        self.in_keys = list(psi_network.in_keys)
        self.out_key = psi_network.out_keys[0]
        if feature_dim is None:
            feature_dim = getattr(psi_network, "feature_dim", None)
        self.feature_dim = None if feature_dim is None else int(feature_dim)
        if entropy_component is None:
            entropy_component = getattr(psi_network, "entropy_component", False)
        self.entropy_component = bool(entropy_component)

    @classmethod
    def from_loss(cls, loss: nn.Module) -> TwinSuccessorFeatures:
        """The online twin psi of a trained :class:`~acsf_torchrl.objectives.SFSACLoss`."""
        separate = getattr(loss, "entropy_in", None) == "separate"
        return cls(loss.psi_network, params=loss.psi_network_params, entropy_component=separate)

    @property
    def num_twins(self) -> int:
        return self.params.batch_size[0]

    def forward(self, tensordict: TensorDictBase) -> Tensor:
        out = []
        for i in range(self.num_twins):  # two twins: a loop is as fast as vmap and simpler
            with self.params[i].to_module(self.psi_network):
                out.append(self.psi_network(tensordict.select(*self.in_keys)).get(self.out_key))
        return torch.stack(out)


def _as_list(value: object) -> list:
    return list(value) if isinstance(value, (list, tuple)) else [value]


class GPIPolicy(TensorDictModuleBase):
    """GPI over the policies ``pi(.|s, g_i)`` of one or more goal-conditioned SF agents.

    For each state: every library policy proposes its mean action and ``num_samples``
    sampled ones; each candidate ``a`` is scored by ``max_i Q_i(s, a)`` with
    ``Q_i = min_twins psi(s, a, g_i)[:D] . w`` (plus ``entropy_weight * psi_H`` when psi
    has the extra entropy component of ``SFSACLoss(entropy_in="separate")``); the best
    candidate is the action. The policy is greedy whatever the exploration type; it reads
    only the observation (never the env's goal: the new task is ``w`` alone) and works on
    any batch shape, so it runs in collectors and ``env.rollout``.

    Args:
        actors: a probabilistic actor over ``(observation, goal)`` (``get_dist`` is used),
            or one per agent.
        critics: the matching :class:`TwinSuccessorFeatures`, or one per agent.
        goals: ``[K, goal_dim]`` library goals of the agent, or one tensor per agent;
            ``None`` for a goal-free agent (its actor and psi read no goal: one policy), and
            ``goals=None`` makes every agent goal-free.

    Keyword Args:
        task_weights: ``w`` of the task to act on, ``[D]``; change it with
            :meth:`set_task_weights`.
        task_weights_key: read ``w`` per state from this key of the input when it is there
            (``[*B, D]``: a batch of envs with a task each), instead of ``task_weights``.
        num_samples: sampled candidate actions per library policy (besides its mean).
        include_mean: add each policy's deterministic action to the candidates.
        num_uniform: candidate actions per state drawn uniformly from ``action_spec`` (``0``:
            none), each scored under every kept policy's ``Q_i``.
        action_spec: the bounded action spec ``num_uniform`` draws from (``spec.rand``);
            needed when ``num_uniform > 0``.
        entropy_weight: weight of the entropy component ``psi_H`` in ``Q`` (1, the default:
            the soft value the agent was trained with; 0: the task's reward alone). Keep 1 for
            a critic trained with ``SFSACLoss(entropy_loss="in_q")``: it learns ``psi_H`` only
            together with the features whose weight every training task shares, so
            ``psi[:D] . w`` alone is off by their drift (measured in ``docs/results/transfer*.md``
            and ``halfcheetah.md``).
        feature_standardizer: the agents' :class:`~acsf_torchrl.modules.FeatureStandardizer`
            when psi was trained on standardised features: ``task_weights`` stay in the raw
            features' space (as eq. 9 infers them) and are mapped to psi's with
            ``standardize_weights``; the dropped constant part of the reward is the same for
            every policy, so it does not change GPI's choice.
        top_k: per agent and state, keep only the ``top_k`` policies whose own mean action
            has the highest ``Q_i`` (the cost of scoring grows as ``K^2`` without it); ``None``
            keeps all. The best of them is always kept, so the GPI guarantee over the
            library's mean actions still holds.
        observation_key: the observation the actors and critics read.
        goal_key: the key under which actors and critics expect the goal.
        action_key: where the action is written.
        value_key: where ``max_i Q_i(s, a)`` of the chosen action is written.
        index_key: where the index of the library policy (over all agents' goals, in
            order) that proposed the chosen action is written; for a uniform candidate, the
            policy whose ``Q_i`` is the highest at it.

    Examples:
        >>> from acsf_torchrl.modules import SuccessorFeatureNet, make_actor
        >>> torch.manual_seed(0)  # doctest: +ELLIPSIS
        <torch._C.Generator object at ...>
        >>> actor = make_actor(3, 2, action_dim=2, num_cells=(8,))
        >>> psi = TwinSuccessorFeatures(SuccessorFeatureNet(3, 2, 2, 4, num_cells=(8,)))
        >>> goals = torch.tensor([[0.1, 0.0], [0.0, 0.1]])
        >>> policy = GPIPolicy(actor, psi, goals, task_weights=torch.ones(4), num_samples=3)
        >>> len(policy), policy.num_candidates
        (2, 8)
        >>> out = policy(TensorDict(observation=torch.randn(5, 3), batch_size=[5]))
        >>> out["action"].shape, out["gpi_value"].shape, out["gpi_index"].shape
        (torch.Size([5, 2]), torch.Size([5]), torch.Size([5]))
        >>> policy(TensorDict(observation=torch.randn(3)))["action"].shape  # batch []
        torch.Size([2])
    """

    def __init__(
        self,
        actors: TensorDictModuleBase | Sequence[TensorDictModuleBase],
        critics: TwinSuccessorFeatures | Sequence[TwinSuccessorFeatures],
        goals: Tensor | Sequence[Tensor | None] | None = None,
        *,
        task_weights: Tensor | None = None,
        task_weights_key: NestedKey | None = None,
        num_samples: int = 8,
        include_mean: bool = True,
        num_uniform: int = 0,
        action_spec: TensorSpec | None = None,
        entropy_weight: float = 1.0,
        top_k: int | None = None,
        feature_standardizer: FeatureStandardizer | None = None,
        observation_key: NestedKey = keys.OBSERVATION,
        goal_key: NestedKey = keys.GOAL,
        action_key: NestedKey = keys.ACTION,
        value_key: NestedKey = "gpi_value",
        index_key: NestedKey = "gpi_index",
    ) -> None:
        super().__init__()
        actors, critics = _as_list(actors), _as_list(critics)
        goals = [None] * len(actors) if goals is None else _as_list(goals)
        # a goal-free agent is one policy: a [1, 0] goal set, never written to the batch
        goals = [torch.zeros(1, 0) if g is None else torch.as_tensor(g) for g in goals]
        if not len(actors) == len(critics) == len(goals) >= 1:
            raise ValueError(
                f"need one actor, critic and goal set per agent, got {len(actors)} actors, "
                f"{len(critics)} critics and {len(goals)} goal sets."
            )
        if any(g.ndim != 2 or g.shape[0] == 0 for g in goals):
            raise ValueError("each goal set must be a non-empty [K, goal_dim] tensor.")
        if num_samples < 0 or (num_samples == 0 and not include_mean):
            raise ValueError("need num_samples >= 0 and at least one candidate per policy.")
        self.actors, self.critics = nn.ModuleList(actors), nn.ModuleList(critics)
        for j, g in enumerate(goals):
            self.register_buffer(f"goals_{j}", torch.as_tensor(g, dtype=torch.float32))
        self.feature_standardizer = feature_standardizer
        self.register_buffer("task_weights", torch.empty(0))
        if task_weights is None and task_weights_key is None:
            raise ValueError("GPIPolicy needs task_weights=[D] or a task_weights_key to read w.")
        if task_weights is not None:
            self.set_task_weights(task_weights)
        self.task_weights_key = task_weights_key
        self.num_samples, self.include_mean = num_samples, include_mean
        if num_uniform < 0 or (num_uniform and action_spec is None):
            raise ValueError(
                f"num_uniform must be >= 0 and needs an action_spec to draw from, got "
                f"num_uniform={num_uniform} and action_spec={action_spec}."
            )
        if action_spec is not None and len(action_spec.shape) != 1:
            raise ValueError(
                f"action_spec must be one action's spec, of shape [A], got shape "
                f"{list(action_spec.shape)} (a batched env's: pass the spec of one of its envs)."
            )
        self.num_uniform, self.action_spec = num_uniform, action_spec
        self.entropy_weight = float(entropy_weight)
        if top_k is not None and top_k < 1:
            raise ValueError(f"top_k must be >= 1 or None, got {top_k}.")
        self.top_k = top_k
        self.observation_key, self.goal_key, self.action_key = observation_key, goal_key, action_key
        self.in_keys = [observation_key] + ([task_weights_key] if task_weights_key else [])
        self.out_keys = [action_key, value_key, index_key]

    def set_task_weights(self, task_weights: Tensor) -> None:
        """Sets the ``w`` GPI acts for, ``[D]`` (raw features' space with a standardiser)."""
        if task_weights.ndim != 1:
            raise ValueError(f"task_weights must be a finite [D] tensor, got {task_weights}.")
        self.task_weights = self._in_psi_space(task_weights).clone()

    def _in_psi_space(self, task_weights: Tensor) -> Tensor:
        """``[*, D]`` raw ``w`` -> psi's feature space, float32, checked against the critics."""
        if not torch.isfinite(task_weights).all():
            raise ValueError(f"task_weights must be finite, got {task_weights}.")
        task_weights = task_weights.detach().to(self.goals_0.device, torch.float32)
        if self.feature_standardizer is not None:
            scaler = self.feature_standardizer
            if task_weights.shape[-1] != scaler.loc.shape[-1]:
                raise ValueError(
                    f"task_weights has D = {task_weights.shape[-1]} but the feature standardizer "
                    f"maps D = {scaler.loc.shape[-1]} raw features."
                )
            task_weights = scaler.to(task_weights.device).standardize_weights(task_weights)
        for j, critic in enumerate(self.critics):  # in psi's space: after the standardiser
            if critic.feature_dim not in (None, task_weights.shape[-1]):
                raise ValueError(
                    f"task_weights has D = {task_weights.shape[-1]} (in psi's feature space) but "
                    f"agent {j}'s psi predicts D = {critic.feature_dim} successor features."
                )
        return task_weights

    @property
    def goals(self) -> list[Tensor]:
        return [getattr(self, f"goals_{j}") for j in range(len(self.actors))]

    def __len__(self) -> int:
        """The number of library policies, over all agents."""
        return sum(g.shape[0] for g in self.goals)

    @property
    def num_candidates(self) -> int:
        """Candidate actions scored per state."""
        kept = sum(min(g.shape[0], self.top_k or g.shape[0]) for g in self.goals)
        return kept * (self.num_samples + int(self.include_mean)) + self.num_uniform

    def _batch(self, obs: Tensor, goal: Tensor, lead: tuple[int, ...] = ()) -> TensorDict:
        # obs [N, o], goal [K, N, g] (per-state goals) -> a [K, *lead, N] batch of pairs
        k, n = goal.shape[0], obs.shape[0]
        shape = (k, *lead, n)
        goal = goal.reshape(k, *[1] * len(lead), n, goal.shape[-1])
        td = TensorDict({self.observation_key: obs.expand(*shape, -1)}, batch_size=shape)
        if goal.shape[-1]:  # a goal-free agent's modules read no goal
            td.set(self.goal_key, goal.expand(*shape, -1))
        return td

    def _q(self, critic: TwinSuccessorFeatures, td: TensorDict, w: Tensor) -> Tensor:
        # w: [D] for every state, or [N, D] per state (N is td's last batch dim)
        d = w.shape[-1]
        psi = critic(td)  # [twins, *td.batch_size, D']
        if psi.shape[-1] != d + critic.entropy_component:
            # a psi of D outputs must never read a w of D - 1 with its last feature as entropy
            raise ValueError(
                f"psi has {psi.shape[-1]} components but w has D = {d}: expected D or D + 1 "
                f"(the entropy component), and this critic has "
                f"{'an' if critic.entropy_component else 'no'} entropy component."
            )
        q = successor_q(psi, w, entropy_weight=self.entropy_weight)  # eq. 4, the new task's w
        return q.min(0).values  # the pessimistic twin, as in the actor's loss

    def _library(self, obs: Tensor, w: Tensor) -> list[tuple[Tensor, Tensor]]:
        """Per agent: ``[k, N, g]`` goals of the policies kept at each state, their ``[k, N]`` index."""
        out, offset = [], 0
        for actor, critic, goals in zip(self.actors, self.critics, self.goals, strict=True):
            n, k = obs.shape[0], goals.shape[0]
            index = torch.arange(k, device=obs.device)[:, None].expand(k, n)
            per_state = goals[:, None].expand(k, n, -1)
            if self.top_k is not None and self.top_k < k:
                # keep the policies whose own mean action is worth most here: the best of
                # them is kept, so max_i Q_i(s, a_GPI) >= max_i Q_i(s, mean_i) still holds.
                td = self._batch(obs, per_state)
                td.set(self.action_key, actor.get_dist(td).deterministic_sample)
                index = self._q(critic, td, w).topk(self.top_k, dim=0).indices
                per_state = goals[index]
            out.append((per_state, index + offset))
            offset += k
        return out

    def _candidates(self, obs: Tensor, library: list) -> tuple[Tensor, Tensor]:
        """``[C, N, A]`` candidate actions and ``[C, N]`` the library index that proposed each
        (``-1`` for the last ``num_uniform``, which no policy proposed)."""
        actions, sources = [], []
        for actor, (goals, index) in zip(self.actors, library, strict=True):
            dist = actor.get_dist(self._batch(obs, goals))
            parts = [dist.deterministic_sample[None]] if self.include_mean else []
            if self.num_samples:
                parts.append(dist.sample((self.num_samples,)))
            proposed = torch.cat(parts)  # [S, k, N, A]
            actions.append(proposed.flatten(0, 1))
            sources.append(index.repeat(proposed.shape[0], 1))
        if self.num_uniform:
            uniform = self.action_spec.rand((self.num_uniform, obs.shape[0])).to(obs.device)
            actions.append(uniform.to(actions[0].dtype))
            sources.append(torch.full(uniform.shape[:2], -1, device=obs.device))
        return torch.cat(actions), torch.cat(sources)

    def _scores(self, obs: Tensor, actions: Tensor, library: list, w: Tensor) -> Tensor:
        out = []
        for critic, (goals, _) in zip(self.critics, library, strict=True):
            td = self._batch(obs, goals, (actions.shape[0],))
            td.set(self.action_key, actions.expand(goals.shape[0], *actions.shape))
            out.append(self._q(critic, td, w))  # [k, C, N]
        return torch.cat(out)

    @torch.no_grad()
    def q_values(self, observation: Tensor, actions: Tensor) -> Tensor:
        """``Q_i(s, a) = min_twins psi(s, a, g_i)[:D] . w (+ entropy_weight psi_H)``, every i.

        Args:
            observation: ``[N, obs]``.
            actions: ``[C, N, A]`` actions to score at each of the ``N`` states.

        Returns:
            ``[K, C, N]``, one row per library policy (all agents' goals, in order).
        """
        n = observation.shape[0]
        library = [(g[:, None].expand(-1, n, -1), None) for g in self.goals]
        return self._scores(observation, actions, library, self._fixed_weights())

    def _fixed_weights(self) -> Tensor:
        if self.task_weights.numel() == 0:
            raise ValueError(
                f"GPIPolicy has no task_weights and the input holds no {self.task_weights_key!r}: "
                "pass w with set_task_weights or in the input."
            )
        return self.task_weights

    @torch.no_grad()
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        obs = tensordict.get(self.observation_key)
        batch = obs.shape[:-1]
        flat = obs.reshape(-1, obs.shape[-1])
        given = (
            None if self.task_weights_key is None else tensordict.get(self.task_weights_key, None)
        )
        if given is None:
            w = self._fixed_weights()
        else:  # one w per state
            w = self._in_psi_space(given.reshape(flat.shape[0], given.shape[-1]))
        library = self._library(flat, w)
        actions, sources = self._candidates(flat, library)
        value, row = self._scores(flat, actions, library, w).max(0)  # max_i Q_i(s, a): [C, N]
        best = value.argmax(0)  # the GPI argmax over candidates: [N]
        cols = torch.arange(flat.shape[0], device=flat.device)
        if self.num_uniform:  # a uniform candidate's source: its best policy
            kept = torch.cat([index for _, index in library])  # [rows of the scores, N]
            sources = torch.where(sources < 0, kept.gather(0, row), sources)
        tensordict.set(self.action_key, actions[best, cols].reshape(*batch, -1))
        tensordict.set(self.out_keys[1], value[best, cols].reshape(batch))
        tensordict.set(self.out_keys[2], sources[best, cols].reshape(batch))
        return tensordict
