"""SFSACLoss inside TorchRL's SAC recipe pieces, called with SACLoss's keyword arguments.

The pieces are those of TorchRL's ``sota-implementations/sac``: a ``ProbabilisticActor``
over an MLP with a ``NormalParamExtractor``, a ``ValueOperator`` critic, ``SoftUpdate``, a
collector and a prioritised replay buffer, on a goal-free env (gymnasium's HalfCheetah)
whose reward splits into ``phi = (reward_forward, reward_ctrl)``, ``w = (1, 1)``.
"""

from __future__ import annotations

import pytest
import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import Compose, DoubleToFloat, TransformedEnv
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import SACLoss, SoftUpdate

from acsf_torchrl.envs import RewardTermsTransform
from acsf_torchrl.modules import FixedTaskWeights
from acsf_torchrl.objectives import SFSACLoss

TERMS = ["reward_forward", "reward_ctrl"]


def make_env() -> TransformedEnv:
    pytest.importorskip("gymnasium")
    from torchrl.envs import GymEnv
    from torchrl.envs.gym_like import default_info_dict_reader

    base = GymEnv("HalfCheetah-v5")
    base.set_info_dict_reader(default_info_dict_reader(TERMS))
    env = TransformedEnv(base, Compose(DoubleToFloat(), RewardTermsTransform(TERMS)))
    env.set_seed(0)
    return env


def make_actor(env: TransformedEnv) -> ProbabilisticActor:
    """The sota SAC recipe's actor, verbatim in shape."""
    action_spec = env.action_spec_unbatched
    net = nn.Sequential(
        MLP(num_cells=[32, 32], out_features=2 * action_spec.shape[-1], activation_class=nn.ReLU),
        NormalParamExtractor(scale_mapping="biased_softplus_1.0", scale_lb=1e-4),
    )
    module = TensorDictModule(net, in_keys=["observation"], out_keys=["loc", "scale"])
    actor = ProbabilisticActor(
        module,
        in_keys=["loc", "scale"],
        spec=action_spec,
        distribution_class=TanhNormal,
        distribution_kwargs={
            "low": action_spec.space.low,
            "high": action_spec.space.high,
            "tanh_loc": False,
        },
        return_log_prob=False,
    )
    actor(env.fake_tensordict())  # lazy layers get their sizes, as the recipe does
    return actor


def make_critic(env: TransformedEnv, out_features: int) -> ValueOperator:
    mlp = MLP(num_cells=[32, 32], out_features=out_features, activation_class=nn.ReLU)
    critic = ValueOperator(mlp, in_keys=["action", "observation"])
    critic(env.fake_tensordict())  # lazy layers get their sizes, as the recipe does
    return critic


class TestSFSACLossInTorchRLSAC:
    def test_sac_keyword_arguments_build_both_losses(self) -> None:
        env = make_env()
        actor = make_actor(env)
        sac_kwargs = {  # the sota recipe's make_loss_module call
            "num_qvalue_nets": 2,
            "loss_function": "smooth_l1",
            "delay_actor": False,
            "delay_qvalue": True,
            "alpha_init": 1.0,
        }
        sac = SACLoss(actor_network=actor, qvalue_network=make_critic(env, 1), **sac_kwargs)
        sf = SFSACLoss(
            actor_network=actor,
            qvalue_network=make_critic(env, len(TERMS)),  # the one change: D outputs
            task_weight_network=FixedTaskWeights([1.0, 1.0]),
            critic_loss_key="loss_qvalue",
            **sac_kwargs,
        )
        for loss in (sac, sf):
            loss.make_value_estimator(gamma=0.99)
        assert sf.loss_function == "smooth_l1"
        assert set(sac.out_keys) <= set(sf.out_keys)

    def test_collect_replay_update_loop(self) -> None:
        torch.manual_seed(0)
        env = make_env()
        actor = make_actor(env)
        loss = SFSACLoss(
            actor_network=actor,
            qvalue_network=make_critic(env, len(TERMS)),
            task_weight_network=FixedTaskWeights([1.0, 1.0]),
            num_qvalue_nets=2,
            loss_function="smooth_l1",
            delay_actor=False,
            delay_qvalue=True,
            alpha_init=1.0,
            critic_loss_key="loss_qvalue",
            entropy_in="features",  # sum(w) = 2: warns, see the next test
        )
        loss.make_value_estimator(gamma=0.99)
        updater = SoftUpdate(loss, eps=0.9)
        optim_actor = torch.optim.Adam(loss.actor_network_params.flatten_keys().values(), lr=1e-3)
        optim_critic = torch.optim.Adam(loss.qvalue_network_params.flatten_keys().values(), lr=1e-3)
        optim_alpha = torch.optim.Adam([loss.log_alpha], lr=1e-3)
        # the prioritised buffer needs torchrl's C++ extension, absent from CPU wheels here
        buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(1000), batch_size=32)
        collector = Collector(
            env, actor, frames_per_batch=50, total_frames=100, init_random_frames=50
        )
        critic_before = loss.qvalue_network_params.clone()
        target_before = loss.target_qvalue_network_params.clone()
        alpha_before = loss.log_alpha.item()
        updates = 0
        with pytest.warns(UserWarning, match=r"sum\(w\)"):
            for data in collector:
                buffer.extend(data.reshape(-1))
                for _ in range(3):
                    sample = buffer.sample()
                    out = loss(sample)
                    total = out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]
                    for optim in (optim_actor, optim_critic, optim_alpha):
                        optim.zero_grad()
                    total.backward()
                    for optim in (optim_actor, optim_critic, optim_alpha):
                        optim.step()
                    updater.step()
                    updates += 1
                    assert all(torch.isfinite(out[k]) for k in ("loss_actor", "loss_qvalue"))
        collector.shutdown()
        assert updates == 6 and len(buffer) == 100
        assert sample["td_error"].shape == (32,)
        assert not (loss.qvalue_network_params == critic_before).all()
        assert not (loss.target_qvalue_network_params == target_before).all()
        assert loss.log_alpha.item() != alpha_before
