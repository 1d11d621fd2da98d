"""The three timed SAC updates of ``throughput.py`` (TorchRL's ``SACLoss``, our ``SFSACLoss``, a
hand-written CleanRL-style update, :class:`PlainSAC`, which ``plain_loop.py`` also trains) at
equal sizes, their FLOPs, and the benchmark's sizes."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import torch
from tensordict import TensorDict
from torch import nn

BATCH = 256
TAU, GAMMA, LR = 0.005, 0.99, 3e-4
# (name, observation, goal, action) input sizes of the two benchmarks
ENVS = {"reacher": (8, 2, 2), "metaworld": (36, 5, 4)}
BATCHED = (8, 32)  # num_envs of the batched reacher rows (chunk must be a multiple)


# ------------------------------------------------------------------------------ the three updates
def make_batch(obs: int, goal: int, act: int, d: int) -> TensorDict:
    """One random batch with every key both losses read."""
    g = torch.Generator().manual_seed(0)

    def rand(*shape: int) -> torch.Tensor:
        return torch.randn(*shape, generator=g)

    zeros = torch.zeros(BATCH, 1, dtype=torch.bool)
    return TensorDict(
        {
            "observation": rand(BATCH, obs),
            "goal": rand(BATCH, goal),
            "action": torch.rand(BATCH, act, generator=g) * 2 - 1,
            "task_weights": rand(BATCH, d),
            "next": {
                "observation": rand(BATCH, obs),
                "goal": rand(BATCH, goal),
                "reward": rand(BATCH, 1),
                "features": rand(BATCH, d),
                "done": zeros.clone(),
                "terminated": zeros.clone(),
            },
        },
        batch_size=[BATCH],
    )


def torchrl_update(
    agent: str, obs: int, goal: int, act: int, d: int, hidden: int, *, vmap: bool = True
) -> Callable:
    """The recipe's update (one Adam over the loss module, ``sum(loss_*)``, ``SoftUpdate``).

    ``vmap=False`` runs the twin critics in a Python loop (``deactivate_vmap=True``).
    """
    from tensordict.nn import TensorDictModule
    from torchrl.modules import MLP
    from torchrl.objectives import SACLoss, SoftUpdate

    from acsf_torchrl.modules import SuccessorFeatureNet, make_actor
    from acsf_torchrl.objectives import SFSACLoss

    cells = [hidden, hidden]
    actor = make_actor(obs, goal, action_dim=act, num_cells=cells)
    if agent == "sfsac":
        psi = SuccessorFeatureNet(obs, act, goal, d, num_cells=cells, entropy_component=True)
        # w read from the batch: the loss machinery alone, no w network on top
        loss = SFSACLoss(
            actor, psi, twin_rule="feature_mean", entropy_in="separate", deactivate_vmap=not vmap
        )
    else:
        q = TensorDictModule(
            # ReLU as psi and the actor (MLP's default is Tanh), as the recipe's SAC
            MLP(
                in_features=obs + act + goal,
                out_features=1,
                num_cells=cells,
                activation_class=nn.ReLU,
            ),
            in_keys=["observation", "action", "goal"],
            out_keys=["state_action_value"],
        )
        loss = SACLoss(actor, q, num_qvalue_nets=2, loss_function="l2", deactivate_vmap=not vmap)
    loss.make_value_estimator(gamma=GAMMA)
    updater = SoftUpdate(loss, tau=TAU)
    optimizer = torch.optim.Adam(loss.parameters(), lr=LR)
    batch = make_batch(obs, goal, act, d)

    def update() -> torch.Tensor:
        out = loss(batch)
        total = sum(v for k, v in out.items() if k.startswith("loss_"))
        optimizer.zero_grad(set_to_none=True)
        total.backward()
        optimizer.step()
        updater.step()
        return total.detach()

    return update


def _mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(itertools.pairwise(sizes)):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class CleanActor(nn.Module):
    """CleanRL's SAC actor: tanh-squashed Gaussian, log-std squashed into [-5, 2]."""

    def __init__(self, inp: int, act: int, hidden: int) -> None:
        super().__init__()
        self.net = _mlp([inp, hidden, hidden, 2 * act])

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean, log_std = self.net(x).chunk(2, -1)
        log_std = -5 + 3.5 * (torch.tanh(log_std) + 1)
        std = log_std.exp()
        x_t = mean + std * torch.randn_like(mean)
        y_t = torch.tanh(x_t)
        log_prob = (
            -0.5 * ((x_t - mean) / std) ** 2 - log_std - 0.5 * math.log(2 * math.pi)
        ) - torch.log(1 - y_t.pow(2) + 1e-6)
        return y_t, log_prob.sum(-1, keepdim=True)


class PlainSAC:
    """CleanRL's SAC update (``sac_continuous_action.py``) on goal-conditioned inputs, plain PyTorch.

    Twin critics and their targets, three Adams (critic, actor, temperature), the actor and
    temperature stepped every update, ``lerp_`` target update. ``act`` samples an action.
    ``fused`` gives the Adams torch's fused kernel (CleanRL: the default, a loop per tensor).
    """

    def __init__(self, obs: int, goal: int, act: int, hidden: int, *, fused: bool = False) -> None:
        self.actor = CleanActor(obs + goal, act, hidden)
        self.qf1, self.qf2 = (_mlp([obs + act + goal, hidden, hidden, 1]) for _ in range(2))
        self.qf1_t, self.qf2_t = (_mlp([obs + act + goal, hidden, hidden, 1]) for _ in range(2))
        self.qf1_t.load_state_dict(self.qf1.state_dict())
        self.qf2_t.load_state_dict(self.qf2.state_dict())
        self.log_alpha = torch.zeros(1, requires_grad=True)
        self.target_entropy = -float(act)
        q_params = [*self.qf1.parameters(), *self.qf2.parameters()]
        self.q_opt = torch.optim.Adam(q_params, lr=LR, fused=fused)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=LR, fused=fused)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=LR, fused=fused)
        self.sources = [*self.qf1.parameters(), *self.qf2.parameters()]
        self.targets = [*self.qf1_t.parameters(), *self.qf2_t.parameters()]

    @torch.no_grad()
    def act(self, obs: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return self.actor(torch.cat([obs, goal], -1))[0]

    def update(
        self,
        s: torch.Tensor,
        g: torch.Tensor,
        a: torch.Tensor,
        r: torch.Tensor,
        s2: torch.Tensor,
        term: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """One update on a batch; returns the (detached) critic and actor losses."""
        alpha = self.log_alpha.exp().detach()
        with torch.no_grad():
            a2, logp2 = self.actor(torch.cat([s2, g], -1))
            x2 = torch.cat([s2, a2, g], -1)
            min_q = torch.min(self.qf1_t(x2), self.qf2_t(x2)) - alpha * logp2
            y = r + (1 - term) * GAMMA * min_q
        x = torch.cat([s, a, g], -1)
        qf_loss = nn.functional.mse_loss(self.qf1(x), y) + nn.functional.mse_loss(self.qf2(x), y)
        self.q_opt.zero_grad(set_to_none=True)
        qf_loss.backward()
        self.q_opt.step()

        pi, logp = self.actor(torch.cat([s, g], -1))
        xp = torch.cat([s, pi, g], -1)
        actor_loss = (alpha * logp - torch.min(self.qf1(xp), self.qf2(xp))).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()

        alpha_loss = (-self.log_alpha.exp() * (logp.detach() + self.target_entropy)).mean()
        self.alpha_opt.zero_grad(set_to_none=True)
        alpha_loss.backward()
        self.alpha_opt.step()
        with torch.no_grad():
            for tp, p in zip(self.targets, self.sources, strict=True):
                tp.lerp_(p, TAU)
        return qf_loss.detach(), actor_loss.detach()


def cleanrl_update(obs: int, goal: int, act: int, hidden: int) -> Callable:
    """A plain PyTorch SAC update in CleanRL's shape (:class:`PlainSAC`) on one fixed batch."""
    sac = PlainSAC(obs, goal, act, hidden)
    b = make_batch(obs, goal, act, 1)
    s, g, a = b["observation"], b["goal"], b["action"]
    s2, r, term = b["next", "observation"], b["next", "reward"], b["next", "terminated"].float()

    def update() -> torch.Tensor:
        return sac.update(s, g, a, r, s2, term)[0]

    return update


def make_updates(obs: int, goal: int, act: int, d: int, hidden: int) -> dict[str, Callable]:
    return {
        "SACLoss": torchrl_update("sac", obs, goal, act, d, hidden),
        "SFSACLoss": torchrl_update("sfsac", obs, goal, act, d, hidden),
        "hand-written": cleanrl_update(obs, goal, act, hidden),
    }


def update_flops(obs: int, goal: int, act: int, d: int, hidden: int, *, sf: bool) -> int:
    """Multiply-adds x2 of one update, counted from the layer sizes.

    Forward of an MLP costs ``2 * sum(in * out)`` per sample; a backward with parameter
    gradients twice that, a backward to the inputs only once that. One SAC update runs the
    actor on s' and s (forward, and backward on s), the twin target critics on s', the
    twin critics on s (forward + full backward) and on (s, pi(s)) (forward + backward to
    the action): ``4 A + 12 Q`` forwards.
    """

    def fwd(sizes: list[int]) -> int:
        return 2 * sum(a * b for a, b in itertools.pairwise(sizes))

    actor = fwd([obs + goal, hidden, hidden, 2 * act])
    critic = fwd([obs + act + goal, hidden, hidden, (d + 1) if sf else 1])
    return BATCH * (4 * actor + 12 * critic)
