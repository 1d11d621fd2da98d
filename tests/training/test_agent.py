"""training/agent.py: SF-SAC and SAC built from the same sizes, activations and layer norm; the buffer."""

from __future__ import annotations

import dataclasses

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyMemmapStorage

from acsf_torchrl.envs import (
    REACHER_TRAIN_GOALS,
    make_multigoal_reacher,
)
from acsf_torchrl.envs.transforms import GoalRelabel
from acsf_torchrl.modules import InputMLP
from acsf_torchrl.training.agent import (
    TaskSetup,
    get_device,
    make_agent_and_loss,
    make_replay_buffer,
    sample_batches,
)


class TestAgentArchitecture:
    @staticmethod
    def activations(module: torch.nn.Module) -> list[type]:
        kinds = (torch.nn.ReLU, torch.nn.Tanh, torch.nn.ELU)
        return [type(m) for m in module.modules() if isinstance(m, kinds)]

    @classmethod
    def critic_and_actor(cls, agent_sizes: dict, agent: str, **kw) -> tuple[list[type], list[type]]:
        spec = make_multigoal_reacher(goals=REACHER_TRAIN_GOALS).action_spec
        actor, loss = make_agent_and_loss(agent, action_spec=spec, **agent_sizes, **kw)
        net = loss.psi_network if agent == "acsf" else loss.qvalue_network
        return cls.activations(net), cls.activations(actor)

    def test_sac_and_acsf_critics_match(self, agent_sizes):
        # SAC's Q once had TorchRL MLP's default Tanh while psi had ReLU: a confound
        psi_acts, acsf_actor = self.critic_and_actor(agent_sizes, "acsf")
        q_acts, sac_actor = self.critic_and_actor(agent_sizes, "sac")
        assert psi_acts == q_acts == acsf_actor == sac_actor == [torch.nn.ReLU] * 2
        q_tanh, actor = self.critic_and_actor(agent_sizes, "sac", critic_activation="tanh")
        assert q_tanh == [torch.nn.Tanh] * 2 and actor == [torch.nn.ReLU] * 2

    def test_unknown_activation_is_named(self, agent_sizes):
        with pytest.raises(ValueError, match=r"'gelu'.*relu"):
            self.critic_and_actor(agent_sizes, "sac", activation="gelu")

    def test_layer_norm_in_both_critics_and_no_actor(self, agent_sizes):
        for agent in ("acsf", "sac"):
            spec = make_multigoal_reacher(goals=REACHER_TRAIN_GOALS).action_spec
            actor, loss = make_agent_and_loss(
                agent, action_spec=spec, **agent_sizes, layer_norm=True
            )
            net = loss.psi_network if agent == "acsf" else loss.qvalue_network
            norms = [m for m in net.modules() if isinstance(m, torch.nn.LayerNorm)]
            assert [n.normalized_shape for n in norms] == [(16,), (16,)], agent
            assert not any(isinstance(m, torch.nn.LayerNorm) for m in actor.modules())

    def test_deactivate_vmap_reaches_both_losses(self, agent_sizes):
        spec = make_multigoal_reacher(goals=REACHER_TRAIN_GOALS).action_spec
        for agent in ("acsf", "sac"):
            for flag in (False, True):
                _, loss = make_agent_and_loss(
                    agent, action_spec=spec, **agent_sizes, deactivate_vmap=flag
                )
                assert loss.deactivate_vmap is flag, (agent, flag)

    def test_goal_offset_reaches_both_agents_actor_and_critic(self, agent_sizes):
        env = make_multigoal_reacher(goals=REACHER_TRAIN_GOALS)
        batch = env.rollout(3)
        for agent in ("acsf", "sac"):
            actor, loss = make_agent_and_loss(
                agent, action_spec=env.action_spec, **agent_sizes, goal_offset=[6, 8]
            )
            critic = loss.psi_network if agent == "acsf" else loss.qvalue_network
            for net in (actor.module[0].module.mlp, critic.module):
                assert isinstance(net, InputMLP) and net.goal_offset == (6, 8), agent
            # one update's loss through the batched twin pass: finite, the offset in its inputs
            batch["next", "features"] = torch.randn(3, agent_sizes["feature_dim"])
            batch["task_weights"] = torch.randn(3, agent_sizes["feature_dim"])
            out = loss(batch)
            assert all(v.isfinite().all() for k, v in out.items() if k.startswith("loss_"))

    def test_standardized_inputs_reach_twins_and_targets_of_both_agents(self, agent_sizes):
        env = make_multigoal_reacher(goals=REACHER_TRAIN_GOALS, seed=0)
        calibration, batch = env.rollout(50), env.rollout(4)
        dim = agent_sizes["feature_dim"]
        for td in (calibration, batch):
            td["next", "features"], td["task_weights"] = (
                torch.randn(len(td), dim),
                torch.randn(len(td), dim),
            )
        for agent in ("acsf", "sac"):
            losses = []
            for flag in (False, True):  # the batched twin pass and TorchRL's loop
                torch.manual_seed(0)
                _, loss = make_agent_and_loss(
                    agent,
                    action_spec=env.action_spec,
                    **agent_sizes,
                    standardize_inputs=True,
                    input_batch=calibration,
                    deactivate_vmap=flag,
                )
                scales = {k: v for k, v in loss.state_dict().items() if k.endswith("input_scale")}
                assert len(scales) == 3, (agent, sorted(scales))  # actor, critic, its target
                critic = [v for k, v in scales.items() if "actor" not in k]
                raw = torch.cat([calibration[k] for k in ("observation", "action", "goal")], -1)
                want = raw.std(0)
                want[-2:] = 1.0  # one episode: one goal, a constant entry keeps scale 1
                for value in critic:  # each twin and target: [2, in] or [in]
                    torch.testing.assert_close(value.reshape(-1, want.shape[-1])[0], want)
                torch.manual_seed(1)
                losses.append(loss(batch.clone()))
            critic_key = "loss_psi" if agent == "acsf" else "loss_qvalue"
            for key in ("loss_actor", critic_key):
                torch.testing.assert_close(losses[0][key], losses[1][key], msg=f"{agent} {key}")

    def test_goal_offset_the_family_does_not_offer_is_refused(self):
        setup = TaskSetup(8, 2, 4, lambda: None, lambda actor: {}, None, None)
        off = {"goal_offset": None, "standardize_inputs": False}
        assert setup.input_options({"goal_offset": False}) == off
        with pytest.raises(ValueError, match=r"network\.goal_offset=true.*expected network"):
            setup.input_options({"goal_offset": True})
        setup = dataclasses.replace(setup, goal_offset=(6, 8))
        assert setup.input_options({"goal_offset": True}) == {**off, "goal_offset": [6, 8]}


class TestGetDevice:
    def test_auto_and_names(self):
        assert get_device("cpu") == torch.device("cpu")
        expected = "cuda" if torch.cuda.is_available() else "cpu"
        assert get_device("auto").type == get_device(None).type == expected

    def test_cuda_without_cuda_is_refused(self):
        if torch.cuda.is_available():
            pytest.skip("CUDA is available here")
        with pytest.raises(ValueError, match="CUDA is not available"):
            get_device("cuda")


class TestReplayBuffer:
    @staticmethod
    def samples(rb) -> list[torch.Tensor]:
        rb.extend(TensorDict({"x": torch.arange(50.0), "next": {"y": -torch.arange(50.0)}}, [50]))
        torch.manual_seed(0)
        return [rb.sample()["next", "y"] for _ in range(3)]

    def test_memmap_storage_samples_what_memory_storage_does(self, tmp_path):
        cpu = torch.device("cpu")
        memory = make_replay_buffer(100, 8, cpu)
        memmap = make_replay_buffer(100, 8, cpu, storage="memmap", scratch_dir=tmp_path / "mm")
        assert isinstance(memmap.storage, LazyMemmapStorage)
        for a, b in zip(self.samples(memory), self.samples(memmap), strict=True):
            assert torch.equal(a, b)
        assert (tmp_path / "mm" / "next" / "y.memmap").is_file()
        with pytest.raises(RuntimeError, match="already exists"):  # never over earlier files
            self.samples(
                make_replay_buffer(100, 8, cpu, storage="memmap", scratch_dir=tmp_path / "mm")
            )

    def test_memmap_samples_go_to_the_device_after_the_relabelling(self, tmp_path):
        # a CUDA device object needs no GPU: the transforms are inspected, not run
        relabel = GoalRelabel(REACHER_TRAIN_GOALS, fraction=0.5)
        cuda = torch.device("cuda")
        rb = make_replay_buffer(
            10, 2, cuda, transform=relabel, storage="memmap", scratch_dir=tmp_path
        )
        first, cast = list(rb.transform)
        assert first is relabel and cast.func.keywords == {"device": cuda}
        assert rb.storage.device == torch.device("cpu")

    def test_storage_options_are_checked(self, tmp_path):
        with pytest.raises(ValueError, match=r"unknown replay storage 'disk'"):
            make_replay_buffer(10, 2, torch.device("cpu"), storage="disk")
        with pytest.raises(ValueError, match="needs a scratch_dir"):
            make_replay_buffer(10, 2, torch.device("cpu"), storage="memmap")


class TestSampleBatches:
    @staticmethod
    def buffer(n: int = 40, batch: int = 8):
        rb = make_replay_buffer(1000, batch, torch.device("cpu"), transform=None)
        rb.extend(TensorDict({"x": torch.arange(float(n))}, [n]))
        return rb

    def test_count_batches_of_the_buffers_size_drawn_from_its_items(self):
        rb = self.buffer()
        batches = list(sample_batches(rb, 5, per_call=2))
        assert [b.batch_size for b in batches] == [torch.Size([8])] * 5
        xs = torch.stack([b["x"] for b in batches])
        assert bool(((xs >= 0) & (xs < 40) & (xs == xs.round())).all())
        assert len({tuple(x.tolist()) for x in xs}) == 5  # five draws, not one batch repeated

    def test_drawn_as_the_buffers_own_samples_are(self):
        # with replacement, uniform over the items: per-item frequencies of many batches,
        # drawn together and one by one, both near 1 / 40
        rb = self.buffer()
        torch.manual_seed(0)
        together = torch.cat([b["x"] for b in sample_batches(rb, 2000)])
        one_by_one = torch.cat([rb.sample()["x"] for _ in range(2000)])
        for xs in (together, one_by_one):
            freq = torch.bincount(xs.long(), minlength=40).float() / xs.numel()
            assert float((freq - 1 / 40).abs().max()) < 0.006

    def test_the_transform_runs_on_every_batch(self):
        relabel = GoalRelabel(REACHER_TRAIN_GOALS[:1], fraction=1.0)
        rb = make_replay_buffer(100, 4, torch.device("cpu"), transform=relabel)
        rb.extend(
            TensorDict({"goal": torch.zeros(10, 2), "next": {"goal": torch.zeros(10, 2)}}, [10])
        )
        for b in sample_batches(rb, 3, per_call=3):
            assert torch.equal(b["goal"], REACHER_TRAIN_GOALS[:1].expand(4, 2))

    def test_arguments_are_checked(self):
        with pytest.raises(ValueError, match="per_call must be >= 1, got 0"):
            next(sample_batches(self.buffer(), 1, per_call=0))
        assert list(sample_batches(self.buffer(), 0)) == []
