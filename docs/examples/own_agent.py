"""SF-SAC in your own TorchRL agent: gymnasium's Pendulum, phi from its reward terms, w as numbers.

Pendulum's reward is ``-(theta^2 + 0.1 theta_dot^2 + 0.001 u^2)``, so with
``phi = (theta^2, theta_dot^2, u^2)`` and ``w = (-1, -0.1, -0.001)`` it is exactly ``phi . w``.
Every part below is TorchRL's own except ``FeatureTransform``, ``FixedTaskWeights`` and the loss.
Run it with ``python docs/examples/own_agent.py``; ``tests/docs/test_examples.py`` runs it on a
few hundred frames.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import GymEnv, TransformedEnv
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import SoftUpdate

from acsf_torchrl import FeatureTransform, FixedTaskWeights, SFSACLoss


class PendulumTerms(nn.Module):
    """phi(s, a): the three terms of Pendulum's cost, from the observation (cos, sin, theta_dot)."""

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        theta = torch.atan2(observation[..., 1], observation[..., 0])
        return torch.stack([theta**2, observation[..., 2] ** 2, action[..., 0] ** 2], -1)


def train(total_frames: int = 20_000, seed: int = 0) -> tuple[TensorDictBase, TensorDictBase]:
    """Trains SF-SAC on Pendulum; returns the last losses and the last collected batch."""
    torch.manual_seed(seed)
    phi = TensorDictModule(PendulumTerms(), ["observation", "action"], [("next", "features")])
    env = TransformedEnv(GymEnv("Pendulum-v1"), FeatureTransform(phi, feature_dim=3))
    env.set_seed(seed)
    w = FixedTaskWeights([-1.0, -0.1, -0.001])  # this task; another w is another task

    head = nn.Sequential(
        MLP(in_features=3, out_features=2, num_cells=[64, 64]), NormalParamExtractor()
    )
    actor = ProbabilisticActor(
        TensorDictModule(head, in_keys=["observation"], out_keys=["loc", "scale"]),
        in_keys=["loc", "scale"],
        spec=env.action_spec,
        distribution_class=TanhNormal,
        distribution_kwargs={"low": -2.0, "high": 2.0},
        return_log_prob=True,
    )
    # psi: D = 3 successor features, plus one for the entropy bonus (entropy_in="separate")
    psi = ValueOperator(
        MLP(in_features=4, out_features=4, num_cells=[64, 64]),
        in_keys=["observation", "action"],
        out_keys=["successor_features"],
    )
    loss = SFSACLoss(
        actor,
        psi,
        task_weight_network=w,
        psi_loss="task_metric",
        twin_rule="q",
        entropy_in="separate",
    )
    loss.make_value_estimator(gamma=0.99)
    target_update = SoftUpdate(loss, tau=0.005)
    optimizer = torch.optim.Adam(loss.parameters(), lr=3e-4)
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(100_000), batch_size=256)
    collector = Collector(
        env,
        actor,
        frames_per_batch=200,
        total_frames=total_frames,
        init_random_frames=1000,
        auto_register_policy_transforms=False,  # a feed-forward actor needs no InitTracker
    )
    frames = 0
    for data in collector:  # collect -> extend -> sample -> update
        buffer.extend(data.reshape(-1))
        frames += data.numel()
        for _ in range(data.numel()):
            losses = loss(buffer.sample())
            objective = sum(v for k, v in losses.items() if k.startswith("loss_"))
            optimizer.zero_grad()
            objective.backward()
            optimizer.step()
            target_update.step()
        print(f"frames {frames}: mean reward {data['next', 'reward'].mean():.2f}")
    collector.shutdown()
    return losses, data


if __name__ == "__main__":
    train()
