"""The changes of the speed work one by one, each against what it replaced (``profile_loop.py``)."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

import torch
from tensordict import TensorDictBase
from torch import nn

from acsf_torchrl.modules import FeatureStandardizer, LazyTanhNormal, ReacherL2TaskWeights
from acsf_torchrl.objectives._bound import BoundModule


class _Swapped:
    """What :class:`BoundModule` replaced: the parameters swapped in and out at every call."""

    @contextlib.contextmanager
    def __call__(self, network: nn.Module, params: TensorDictBase) -> Iterator[nn.Module]:
        with params.to_module(network, preserve_module_state=False):
            yield network


def _torchrl_rsample(actor: nn.Module, tensordict: TensorDictBase):
    """What :func:`~acsf_torchrl.modules.actor_rsample_log_prob` replaced: TorchRL's ``TanhNormal``
    built by the actor (as ``get_dist`` built it before ``make_actor`` took ``LazyTanhNormal``),
    then drawn from and scored."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type
    from torchrl.modules import TanhNormal
    from torchrl.objectives.sac import compute_rsample_log_prob

    prob = actor.module[-1]
    with set_exploration_type(ExplorationType.RANDOM):
        params = actor.module[0](tensordict.select(*actor.in_keys))
        dist = TanhNormal(params["loc"], params["scale"], **prob.distribution_kwargs)
        return compute_rsample_log_prob(dist)


def acsf_updates(action_spec) -> tuple[Callable[[], None], ...]:
    """One ACSF update (loss, backward, Adam step): with the swap, with ``BoundModule`` (and
    the actor sampled by ``actor_rsample_log_prob``), and with ``BoundModule`` but the actor
    sampled through TorchRL's ``TanhNormal``."""
    from throughput_updates import make_batch

    from acsf_torchrl.objectives import sfsac
    from acsf_torchrl.training.agent import make_agent_and_loss

    # eq. 8's w(g) = (-||g||^2, 2g, -1) without its constant feature: D' = 3, buffers to bind
    scaler = FeatureStandardizer(torch.tensor([1.0, 0, 0, 0]), torch.tensor([0.0, 1, 1, 1]))
    _, loss = make_agent_and_loss(
        "acsf",
        observation_dim=8,
        goal_dim=2,
        action_spec=action_spec,
        feature_dim=scaler.feature_dim,
        task_weights=scaler.task_weights(ReacherL2TaskWeights()),
        layer_norm=False,
    )
    batch = make_batch(8, 2, 2, scaler.feature_dim)
    adam = torch.optim.Adam(loss.parameters(), lr=3e-4)

    lean = sfsac.actor_rsample_log_prob

    def update(bound, sample=lean) -> Callable[[], None]:
        actor, w = bound(), bound()  # bound once: a BoundModule copies the module on first use

        def step() -> None:
            loss._bound_actor, loss._bound_task_weights = actor, w
            sfsac.actor_rsample_log_prob = sample  # the loss's sampler, for this call only
            try:
                out = loss(batch.copy())
            finally:
                sfsac.actor_rsample_log_prob = lean
            adam.zero_grad(set_to_none=True)
            sum(v for k, v in out.items() if k.startswith("loss_")).backward()
            adam.step()

        return step

    return update(_Swapped), update(BoundModule), update(BoundModule, _torchrl_rsample)


def sac_updates(action_spec) -> tuple[Callable[[], None], Callable[[], None]]:
    """One recipe SAC update (TorchRL's ``SACLoss``, backward, Adam step) with the actor's
    distribution TorchRL's ``TanhNormal``, and with ``make_actor``'s ``LazyTanhNormal``."""
    from throughput_updates import make_batch
    from torchrl.modules import TanhNormal

    from acsf_torchrl.training.agent import make_agent_and_loss

    def update(distribution_class) -> Callable[[], None]:
        _, loss = make_agent_and_loss(
            "sac",
            observation_dim=8,
            goal_dim=2,
            action_spec=action_spec,
            feature_dim=1,
            layer_norm=False,
        )
        loss.actor_network.module[-1].distribution_class = distribution_class
        batch, adam = make_batch(8, 2, 2, 4), torch.optim.Adam(loss.parameters(), lr=3e-4)

        def step() -> None:
            out = loss(batch.copy())
            adam.zero_grad(set_to_none=True)
            sum(v for k, v in out.items() if k.startswith("loss_")).backward()
            adam.step()

        return step

    return update(TanhNormal), update(LazyTanhNormal)


def changes_one_by_one(repeats: int) -> dict[str, dict[str, float]]:
    """Each change of the speed work against what it replaced, interleaved in this process
    (calls/s medians): end-to-end runs are too noisy here to resolve a few percent.

    The recipe's SAC at the benchmark's sizes: the finiteness guard of the update (sum per
    tensor first vs ``isfinite`` per tensor, on the gradients of one real backward; losses and
    gradients in one test vs two), the critic-target update (``FastSoftUpdate``), Adam's
    step (``foreach=True`` vs a loop), collector batches of 200 frames (``track_traj_ids=False``
    vs the default; ``SamplingPolicy`` vs the actor), 64 replay batches of 256 from 5000 frames;
    and the recipe's ACSF update (eq. 8's task weights with the constant feature dropped, as
    ``feature_scaling.method=drop_constant`` builds them): the actor and ``w`` swapped into the
    loss's meta-device copies per call vs :class:`~acsf_torchrl.objectives._bound.BoundModule`,
    and the actor sampled through TorchRL's ``TanhNormal`` vs
    :func:`~acsf_torchrl.modules.actor_rsample_log_prob`; the recipe's SAC update with the
    actor's distribution TorchRL's ``TanhNormal`` vs :class:`~acsf_torchrl.modules.LazyTanhNormal`.
    """
    from throughput import interleaved, summary
    from throughput_updates import make_batch
    from torchrl.collectors import Collector
    from torchrl.envs import Compose, RewardSum, TransformedEnv
    from torchrl.objectives import SoftUpdate

    from acsf_torchrl.envs import make_multigoal_reacher
    from acsf_torchrl.modules import sampling_policy
    from acsf_torchrl.training import guards
    from acsf_torchrl.training.agent import make_agent_and_loss, make_replay_buffer, sample_batches
    from acsf_torchrl.training.soft_update import FastSoftUpdate

    env = TransformedEnv(make_multigoal_reacher("train", seed=0), Compose(RewardSum()))
    actor, loss = make_agent_and_loss(  # the recipe's sizes; Q without layer norm, as measured
        "sac",
        observation_dim=8,
        goal_dim=2,
        action_spec=env.action_spec,
        feature_dim=1,
        layer_norm=False,
    )
    out = loss(make_batch(8, 2, 2, 4))
    sum(v for k, v in out.items() if k.startswith("loss_")).backward()
    grads = [(n, p.grad) for n, p in loss.named_parameters()]

    def guard_twice() -> None:  # the update guard before: losses, then gradients, two syncs
        losses = ((k, v) for k, v in out.items() if k.startswith("loss_"))
        guards.check_finite(losses, what="losses", where="here")
        guards.check_finite(((n, p.grad) for n, p in loss.named_parameters()), what="g", where="")

    def isfinite_per_tensor() -> None:  # the guard before: one isfinite().all() per tensor
        named = [(n, t) for n, t in grads if t is not None and t.is_floating_point()]
        bool(torch.stack([t.isfinite().all() for _, t in named]).all())

    adam = {fe: torch.optim.Adam(loss.parameters(), lr=3e-4, foreach=fe) for fe in (False, True)}

    def collector(track: bool, policy=actor) -> Callable[[], None]:
        batches = iter(
            Collector(
                TransformedEnv(make_multigoal_reacher("train", seed=0), Compose(RewardSum())),
                policy,
                frames_per_batch=200,
                total_frames=-1,
                auto_register_policy_transforms=False,
                track_traj_ids=track,
            )
        )
        return lambda: next(batches)

    swap_update, bound_update, torchrl_sampled_update = acsf_updates(env.action_spec)
    sac_tanh_normal_update, sac_lazy_update = sac_updates(env.action_spec)
    replay = make_replay_buffer(10_000, 256, torch.device("cpu"))
    [replay.extend(collector(False)()) for _ in range(25)]
    groups = {
        "finiteness guard": {
            "before: isfinite per tensor": isfinite_per_tensor,
            "after: check_finite (sum first)": lambda: guards.check_finite(
                grads, what="gradients", where="here"
            ),
        },
        "update guard (losses and gradients)": {
            "before: two checks": guard_twice,
            "after: check_update (one)": lambda: guards.check_update(out, loss, step=0),
        },
        "critic-target update": {
            "before: SoftUpdate.step": SoftUpdate(loss, tau=0.005).step,
            "after: FastSoftUpdate.step": FastSoftUpdate(loss, tau=0.005).step,
        },
        "Adam step": {
            "before: foreach=False": adam[False].step,
            "after: foreach=True": adam[True].step,
        },
        "collector batch (200 frames)": {
            "before: track_traj_ids=True": collector(True),
            "after: track_traj_ids=False": collector(False),
        },
        "collector batch (200 frames), policy": {
            "before: the actor": collector(False),
            "after: SamplingPolicy": collector(False, sampling_policy(actor)),
        },
        "ACSF update (loss, backward, Adam)": {
            "before: parameters swapped in per call": swap_update,
            "after: BoundModule": bound_update,
        },
        "ACSF update (loss, backward, Adam), actor sampled": {
            "before: TorchRL's TanhNormal": torchrl_sampled_update,
            "after: actor_rsample_log_prob": bound_update,
        },
        "SAC update (loss, backward, Adam), actor distribution": {
            "before: TorchRL's TanhNormal": sac_tanh_normal_update,
            "after: LazyTanhNormal": sac_lazy_update,
        },
        "64 replay batches of 256": {
            "before: sample() per batch": lambda: [replay.sample() for _ in range(64)],
            "after: sample_batches": lambda: list(sample_batches(replay, 64)),
        },
    }
    res = {}
    for group, fns in groups.items():
        inner = 2 if group.startswith("collector") else 50
        rates = interleaved(fns, repeats=repeats, inner=inner, warmup=2)
        res[group] = {n: summary(r)["median"] for n, r in rates.items()}
        print(group, res[group], flush=True)
    return res
