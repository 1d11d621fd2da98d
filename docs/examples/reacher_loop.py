"""SFSACLoss in a TorchRL loop on our multi-goal reacher, with the recipe's default critic.

The env, phi (eq. 8) and w come from acsf_torchrl; the collector, replay buffer and
``SoftUpdate`` are TorchRL's. ``tests/docs/test_examples.py`` runs this file.
"""

import torch
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import TransformedEnv
from torchrl.objectives import SoftUpdate

from acsf_torchrl import (
    FeatureTransform,
    ReacherL2Features,
    ReacherL2TaskWeights,
    SFSACLoss,
    SuccessorFeatureNet,
    make_actor,
    make_multigoal_reacher,
    sampling_policy,
)

# the env writes phi(s, a, s') as ("next", "features"); w(goal) is eq. 8's
env = TransformedEnv(make_multigoal_reacher("train", seed=0), FeatureTransform(ReacherL2Features()))
actor = make_actor(8, 2, action_spec=env.action_spec, num_cells=[64, 64])
psi = SuccessorFeatureNet(8, 2, 2, 4, num_cells=[64, 64], entropy_component=True, layer_norm=True)
loss = SFSACLoss(  # the recipe's default critic; SACLoss's other arguments work as there
    actor,
    psi,
    task_weight_network=ReacherL2TaskWeights(),
    psi_loss="task_metric",
    twin_rule="q",
    entropy_in="separate",
)
loss.make_value_estimator(gamma=0.99)
target_update = SoftUpdate(loss, tau=0.005)
optimizer = torch.optim.Adam(loss.parameters(), lr=3e-4)
buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(10_000), batch_size=64)

# the actor's random actions, drawn without building its distribution at every step
policy = sampling_policy(actor)
collector = Collector(
    env, policy, frames_per_batch=100, total_frames=300, auto_register_policy_transforms=False
)
for data in collector:  # collect -> extend -> sample -> update
    buffer.extend(data.reshape(-1))
    losses = loss(buffer.sample())
    objective = sum(v for k, v in losses.items() if k.startswith("loss_"))
    optimizer.zero_grad()
    objective.backward()
    optimizer.step()
    target_update.step()
collector.shutdown()
