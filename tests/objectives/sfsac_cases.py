"""Batches, losses and the SACLoss comparison the SFSACLoss tests share."""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from torchrl.objectives import SACLoss, SoftUpdate

from acsf_torchrl import keys
from acsf_torchrl.modules import SuccessorFeatureNet, TaskWeightNet, make_actor
from acsf_torchrl.objectives import SFSACLoss

OBS, ACT, GOAL, D, B = 3, 2, 2, 4, 8


def make_batch(
    *, d: int = D, batch: int = B, seed: int = 0, with_w: bool = True, reward_features=False
) -> TensorDict:
    """Random transitions, about 30 % terminal (done == terminated, no truncation).

    ``reward_features``: D = 1 with ``phi = r`` and ``w = 1``, SACLoss's information.
    """
    g = torch.Generator().manual_seed(seed)
    goal = torch.randn(batch, GOAL, generator=g)
    terminated = torch.rand(batch, 1, generator=g) < 0.3
    td = TensorDict(
        {
            keys.OBSERVATION: torch.randn(batch, OBS, generator=g),
            keys.ACTION: torch.rand(batch, ACT, generator=g) * 2 - 1,
            keys.GOAL: goal,
            "next": {
                keys.OBSERVATION: torch.randn(batch, OBS, generator=g),
                keys.GOAL: goal,
                keys.FEATURES_LEAF: torch.randn(batch, d, generator=g),
                keys.REWARD: torch.randn(batch, 1, generator=g),
                keys.TERMINATED: terminated,
                keys.TRUNCATED: torch.zeros_like(terminated),
                keys.DONE: terminated.clone(),
            },
        },
        batch_size=[batch],
    )
    if reward_features:
        if d != 1:
            raise ValueError(f"reward_features needs d=1, got d={d}")
        td.set(("next", keys.FEATURES_LEAF), td.get(("next", keys.REWARD)).clone())
        td.set(keys.TASK_WEIGHTS, torch.ones(batch, 1))
    elif with_w:
        td.set(keys.TASK_WEIGHTS, torch.randn(batch, d, generator=g))
    return td


def make_loss(
    *, d: int = D, seed: int = 0, w_net: bool = False, updater: bool = True, **kwargs
) -> SFSACLoss:
    torch.manual_seed(seed)
    actor = make_actor(OBS, GOAL, action_dim=ACT, num_cells=(16,))
    separate = kwargs.get("entropy_in") == "separate"
    psi = SuccessorFeatureNet(OBS, ACT, GOAL, d, num_cells=(16,), entropy_component=separate)
    task_net = TaskWeightNet(GOAL, d, num_cells=(8,)) if w_net else None
    loss = SFSACLoss(actor, psi, task_weight_network=task_net, **kwargs)
    loss.make_value_estimator(gamma=0.9)
    if updater:
        loss._test_updater = SoftUpdate(loss, tau=0.1)  # silences the target-net warning
    return loss


def leaves(params: TensorDictBase) -> list[torch.Tensor]:
    return [params.get(k) for k in sorted(params.keys(True, True), key=str)]


SF_ONLY = ("psi_loss", "entropy_in")  # SFSACLoss arguments SACLoss does not have


def sac_pair(**kwargs) -> tuple[SACLoss, SFSACLoss]:
    """SACLoss ("l2") and SFSACLoss (D = 1, element-wise twin rule) built with the same keyword
    arguments (``SF_ONLY`` ones go to SFSACLoss alone) and the same twin weights."""
    torch.manual_seed(0)
    actor = make_actor(OBS, GOAL, action_dim=ACT, num_cells=(16,))
    psi = SuccessorFeatureNet(OBS, ACT, GOAL, 1, num_cells=(16,))
    qvalue = TensorDictModule(psi.module, in_keys=psi.in_keys, out_keys=["state_action_value"])
    shared = {k: v for k, v in kwargs.items() if k not in SF_ONLY}
    sac = SACLoss(actor, qvalue_network=qvalue, loss_function="l2", **shared)
    sf = SFSACLoss(actor, qvalue_network=psi, twin_rule="elementwise", **kwargs)
    for loss in (sac, sf):
        loss.make_value_estimator(gamma=0.9)
    sf.qvalue_network_params.data.update_(sac.qvalue_network_params.data)
    if kwargs.get("delay_qvalue", True):
        sf._updater = SoftUpdate(sf, tau=0.1)
        sac._updater = SoftUpdate(sac, tau=0.1)
        # targets moved off the online weights, so that a mix-up shows
        sac.target_qvalue_network_params.data.apply_(lambda x: x + 0.1 * torch.randn_like(x))
        sf.target_qvalue_network_params.data.update_(sac.target_qvalue_network_params.data)
    return sac, sf


def assert_same_as_sac(sac: SACLoss, sf: SFSACLoss, batch: TensorDict) -> None:
    """Equal losses, entropy, priorities and gradients (critic, actor, temperature)."""
    td_sac, td_sf = batch.clone(), batch.clone()
    torch.manual_seed(1)
    out_sac = sac(td_sac)
    torch.manual_seed(1)
    out_sf = sf(td_sf)
    tol = {"rtol": 1e-5, "atol": 1e-6}
    pairs = {
        "loss_qvalue": sf.critic_loss_key,
        "loss_actor": "loss_actor",
        "loss_alpha": "loss_alpha",
        "alpha": "alpha",
        "entropy": "entropy",
    }
    for k_sac, k_sf in pairs.items():
        torch.testing.assert_close(out_sf[k_sf], out_sac[k_sac], **tol)
    torch.testing.assert_close(td_sf[keys.PRIORITY], td_sac[keys.PRIORITY], **tol)
    groups = {
        "loss_qvalue": (sac.qvalue_network_params, sf.qvalue_network_params),
        "loss_actor": (sac.actor_network_params, sf.actor_network_params),
    }
    for k_sac, (p_sac, p_sf) in groups.items():
        g_sac = torch.autograd.grad(out_sac[k_sac], leaves(p_sac), retain_graph=True)
        g_sf = torch.autograd.grad(out_sf[pairs[k_sac]], leaves(p_sf), retain_graph=True)
        assert any(g.abs().sum() > 0 for g in g_sac)
        for a, b in zip(g_sf, g_sac, strict=True):
            torch.testing.assert_close(a, b, **tol)
    if sac.log_alpha.requires_grad:
        (g_sac,) = torch.autograd.grad(out_sac["loss_alpha"], [sac.log_alpha])
        (g_sf,) = torch.autograd.grad(out_sf["loss_alpha"], [sf.log_alpha])
        torch.testing.assert_close(g_sf, g_sac, **tol)
