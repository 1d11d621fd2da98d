"""The recipe's default ACSF agent in a TorchRL loop on our multi-goal reacher.

The env, phi (eq. 8), w and the agent come from acsf_torchrl: ``make_agent_and_loss`` is the
recipe's factory (its default critic, standardised network inputs, psi starting at the
successor features of resting on the goal). The collector, replay buffer and ``SoftUpdate`` are
TorchRL's. ``tests/docs/test_examples.py`` runs this file.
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
    make_multigoal_reacher,
    sampling_policy,
)
from acsf_torchrl.modules.feature_scaling import random_transitions
from acsf_torchrl.training.agent import make_agent_and_loss

env = make_multigoal_reacher("train", seed=0)
phi, w = ReacherL2Features(), ReacherL2TaskWeights()
actor, loss = make_agent_and_loss(  # SFSACLoss(psi_loss="task_metric", ...): no relabelling
    "acsf",
    observation_dim=8,
    goal_dim=2,
    action_spec=env.action_spec,
    feature_dim=phi.feature_dim,
    task_weights=w,
    num_cells=(64, 64),
    standardize_inputs=True,  # with the statistics of these random transitions
    input_batch=random_transitions(env, 200, seed=0),
    psi_baseline="goal",  # psi = phi(finger at the goal) / (1 - gamma) + its MLP
    phi=phi,
)
env = TransformedEnv(env, FeatureTransform(phi))  # the env writes ("next", "features")
target_update = SoftUpdate(loss, tau=0.005)
optimizer = torch.optim.Adam(loss.parameters(), lr=3e-4)
buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(10_000), batch_size=64)

# the actor's random actions, drawn without building its distribution at every step
collector = Collector(
    env,
    sampling_policy(actor),
    frames_per_batch=100,
    total_frames=300,
    auto_register_policy_transforms=False,
)
for data in collector:  # collect -> extend -> sample -> update
    buffer.extend(data.reshape(-1))
    losses = loss(buffer.sample())  # SACLoss's three terms, the critic's named loss_psi
    optimizer.zero_grad()
    (losses["loss_psi"] + losses["loss_actor"] + losses["loss_alpha"]).backward()
    optimizer.step()
    target_update.step()
collector.shutdown()
