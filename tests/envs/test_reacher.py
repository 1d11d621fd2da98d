from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.envs import Compose, TransformedEnv
from torchrl.envs.utils import check_env_specs, step_mdp

from acsf_torchrl.envs import (
    REACHER_TEST_GOALS,
    REACHER_TRAIN_GOALS,
    FeatureRewardTransform,
    FeatureTransform,
    ReacherExpert,
    make_multigoal_reacher,
    reacher_episode_success,
)
from acsf_torchrl.modules import ReacherL2Features, ReacherL2TaskWeights


def _rollout_to(env, goal, steps, policy=None, seed=0):
    env.set_seed(seed)
    start = env.reset(TensorDict(goal=goal), set_state=True)
    td = env.rollout(steps, policy, auto_reset=False, tensordict=start)
    assert torch.equal(td["goal"][0], goal)
    return td


class TestGoalSets:
    def test_disjoint_and_reachable(self):
        dist = torch.cdist(REACHER_TEST_GOALS, REACHER_TRAIN_GOALS)
        assert dist.min() >= 0.05  # no held-out goal is a train goal in disguise
        for goals in (REACHER_TRAIN_GOALS, REACHER_TEST_GOALS):
            radius = goals.norm(dim=-1)
            assert radius.min() >= 0.05 and radius.max() <= 0.22

    def test_test_goals_between_and_beyond(self):
        train_r = REACHER_TRAIN_GOALS.norm(dim=-1)
        test_r = REACHER_TEST_GOALS.norm(dim=-1)
        assert (test_r > train_r.max()).any()  # beyond
        assert (test_r < train_r.min()).any()  # inside
        assert ((test_r > train_r.min()) & (test_r < train_r.max())).any()  # between


class TestMultiGoalReacher:
    @pytest.mark.parametrize("split", ["train", "test"])
    def test_specs(self, split):
        check_env_specs(make_multigoal_reacher(split, seed=0))

    @pytest.mark.parametrize(
        "split, goals", [("train", REACHER_TRAIN_GOALS), ("test", REACHER_TEST_GOALS)]
    )
    def test_goal_from_split_every_step(self, split, goals):
        env = make_multigoal_reacher(split, seed=1, max_episode_steps=5)
        td = env.rollout(40, break_when_any_done=False)
        for key in ("goal", ("next", "goal")):
            member = (td[key][:, None, :] == goals[None]).all(-1).any(-1)
            assert member.all()
        assert td["goal"].unique(dim=0).shape[0] > 1  # resets draw different goals

    def test_observation_has_no_goal_and_reward_is_dense_l2(self):
        env = make_multigoal_reacher(seed=0)
        td = env.rollout(20)
        assert td["observation"].shape == (20, 8)
        finger = td["next", "observation"][:, -2:]
        expected = -((finger - td["next", "goal"]) ** 2).sum(-1, keepdim=True)
        torch.testing.assert_close(td["next", "reward"], expected)
        angles = td["observation"][:, :4]
        torch.testing.assert_close(angles[:, :2] ** 2 + angles[:, 2:] ** 2, torch.ones(20, 2))

    def test_truncation_not_termination(self):
        env = make_multigoal_reacher(seed=0, max_episode_steps=7)
        td = env.rollout(50)
        assert td.shape == (7,)
        assert not td["next", "terminated"].any()
        assert td["next", "truncated"][-1].item() and td["next", "done"][-1].item()
        assert not td["next", "truncated"][:-1].any()

    def test_seed_reproducible(self):
        a = make_multigoal_reacher(seed=3).rollout(10, ReacherExpert())
        b = make_multigoal_reacher(seed=3).rollout(10, ReacherExpert())
        c = make_multigoal_reacher(seed=4).rollout(10, ReacherExpert())
        assert not torch.equal(a["observation"], c["observation"])
        torch.testing.assert_close(a["observation"], b["observation"])
        torch.testing.assert_close(a["goal"], b["goal"])

    def test_reset_with_goal(self):
        env = make_multigoal_reacher(seed=0)
        goal = torch.tensor([0.0, -0.15])
        assert torch.equal(env.reset(TensorDict(goal=goal), set_state=True)["goal"], goal)
        # through a transform too
        wrapped = TransformedEnv(env, FeatureTransform(ReacherL2Features()))
        assert torch.equal(wrapped.reset(TensorDict(goal=goal), set_state=True)["goal"], goal)
        # without set_state a leftover goal does not pin the next episode
        goals = {tuple(env.reset(TensorDict(goal=goal))["goal"].tolist()) for _ in range(10)}
        assert tuple(goal.tolist()) not in goals

    @pytest.mark.parametrize(
        "kwargs, match",
        [
            (dict(split="val"), r"unknown split 'val'.*\['train', 'test'\]"),
            (
                dict(goals=torch.tensor([[0.3, 0.0]])),
                r"\[0.3.*outside the reachable annulus.*0.05, 0.22",
            ),
            (dict(goals=torch.tensor([[0.0, 0.01]])), r"outside the reachable annulus"),
            (dict(goals=torch.zeros(3)), r"\[N, 2\].*\(3,\)"),
            (dict(goals=torch.zeros(2, 3)), r"\[N, 2\].*\(2, 3\)"),
            (dict(goals=torch.tensor([[0.1, float("nan")]])), r"goal \[0.1.*nan\] is not finite"),
            (dict(max_episode_steps=2.5), r"max_episode_steps must be an integer >= 1, got 2.5"),
            (dict(max_episode_steps=0), r"max_episode_steps must be an integer >= 1, got 0"),
            (dict(frame_skip=True), r"frame_skip must be an integer >= 1, got True"),
        ],
    )
    def test_bad_input(self, kwargs, match):
        with pytest.raises(ValueError, match=match):
            make_multigoal_reacher(**kwargs)

    def test_bad_reset_goal(self):
        env = make_multigoal_reacher(seed=0)
        with pytest.raises(ValueError, match="outside the reachable"):
            env.reset(TensorDict(goal=torch.tensor([0.5, 0.5])), set_state=True)
        with pytest.raises(ValueError, match="is not finite"):
            env.reset(TensorDict(goal=torch.tensor([float("nan"), 0.1])), set_state=True)

    def test_rng_state_replays_the_current_episode(self):
        env = make_multigoal_reacher(seed=0)
        env.reset()
        env.rollout(3, break_when_any_done=False)
        current = env.reset()  # the episode in progress when a checkpoint is written
        env.rollout(2, auto_reset=False, tensordict=current)
        other = make_multigoal_reacher(seed=7)
        other.set_rng_state(env.get_rng_state())
        replayed = other.reset()  # a resumed run's first reset
        assert torch.equal(replayed["goal"], current["goal"])
        assert torch.equal(replayed["observation"], current["observation"])


class TestBatchedReacher:
    """``num_envs=N``: N physics in one env of ``batch_size=[N]``."""

    def test_specs_with_transforms(self):
        env = make_multigoal_reacher(num_envs=3, seed=0)
        assert env.batch_size == (3,)
        check_env_specs(env)
        check_env_specs(TransformedEnv(env, FeatureTransform(ReacherL2Features())))

    def test_each_env_is_the_unbatched_env_under_the_same_actions(self):
        # env i of the batch is a reacher of its own: the same goal, joint state and actions
        # on an unbatched env give the same observations and rewards
        env = make_multigoal_reacher(num_envs=3, seed=0)
        start = env.reset()
        states = [(p.data.qpos.copy(), p.data.qvel.copy()) for p in env._physics]
        actions = torch.rand(20, 3, 2, generator=torch.Generator().manual_seed(0)) * 2 - 1
        steps = [env.step(start.set("action", a))["next"].clone() for a in actions]
        batched = torch.stack(steps, dim=1)  # [3, 20]
        assert not torch.equal(batched["observation"][0], batched["observation"][1])
        single = make_multigoal_reacher(seed=0)
        for i, (qpos, qvel) in enumerate(states):
            single.reset(TensorDict(goal=start["goal"][i]), set_state=True)
            with single.physics.reset_context():
                single.physics.data.qpos[:] = qpos
                single.physics.data.qvel[:] = qvel
            for t in range(20):
                out = single.step(TensorDict(action=actions[t, i]))["next"]
                torch.testing.assert_close(out["observation"], batched["observation"][i, t])
                torch.testing.assert_close(out["reward"], batched["reward"][i, t])

    def test_partial_reset_keeps_the_other_envs(self):
        env = make_multigoal_reacher(num_envs=3, seed=0, max_episode_steps=5)
        td = step_mdp(env.rollout(3)[:, -1])
        before = td.clone()
        td["_reset"] = torch.tensor([[False], [True], [False]])
        after = env.reset(td)
        for i in (0, 2):
            assert torch.equal(after["observation"][i], before["observation"][i])
        assert not torch.equal(after["observation"][1], before["observation"][1])
        assert env._steps.tolist() == [3, 0, 3]

    def test_auto_reset_in_rollout_and_collector(self):
        from torchrl.collectors import Collector

        env = make_multigoal_reacher(num_envs=2, seed=0, max_episode_steps=4)
        td = env.rollout(10, break_when_any_done=False)
        assert td["next", "truncated"].squeeze(-1).sum(-1).tolist() == [2, 2]
        collector = Collector(env, None, frames_per_batch=20, total_frames=40)
        batches = list(collector)
        collector.shutdown()
        assert [b.shape for b in batches] == [torch.Size([2, 10])] * 2
        assert batches[1]["next", "done"].any()

    def test_reset_goals_per_env(self):
        env = make_multigoal_reacher(num_envs=2, seed=0)
        goals = torch.tensor([[0.0, -0.15], [0.1, 0.1]])
        td = env.reset(TensorDict(goal=goals, batch_size=[2]), set_state=True)
        assert torch.equal(td["goal"], goals)
        one = torch.tensor([0.12, 0.0])
        td = env.reset(TensorDict(goal=one.expand(2, 2), batch_size=[2]), set_state=True)
        assert torch.equal(td["goal"], one.expand(2, 2))
        with pytest.raises(ValueError, match="6 goals for 2 envs"):
            env.reset(TensorDict(goal=torch.full((2, 3, 2), 0.1), batch_size=[2]), set_state=True)

    def test_seed_each_draws_what_unbatched_envs_with_those_seeds_draw(self):
        batch = make_multigoal_reacher(num_envs=3, seed=0)
        batch.seed_each([5, 6, 7])
        drawn = batch.reset()  # goals too: none given
        for i, seed in enumerate((5, 6, 7)):
            one = make_multigoal_reacher(seed=seed).reset()
            assert torch.equal(drawn["goal"][i], one["goal"])
            assert torch.equal(drawn["observation"][i], one["observation"])
        batch.set_seed(5)  # one RNG for the batch again: env 1 no longer starts as seed 6
        assert not torch.equal(batch.reset()["observation"][1], drawn["observation"][1])
        with pytest.raises(ValueError, match="2 seeds for 3 envs"):
            batch.seed_each([1, 2])

    @pytest.mark.parametrize("num_envs", [0, -1, True])
    def test_bad_num_envs(self, num_envs):
        with pytest.raises(ValueError, match=f"num_envs.*{num_envs!r}"):
            make_multigoal_reacher(num_envs=num_envs)


class TestEpisodeSuccess:
    def test_tail(self):
        flags = torch.zeros(2, 20, 1, dtype=torch.bool)
        flags[0, -2:] = True  # last 10% of 20 steps
        flags[1, -1:] = True
        assert reacher_episode_success(flags).tolist() == [True, False]

    def test_bad_fraction(self):
        with pytest.raises(ValueError, match="tail_fraction"):
            reacher_episode_success(torch.ones(4, dtype=torch.bool), tail_fraction=0.0)


class TestReacherExpert:
    @pytest.mark.parametrize(
        "split, goals", [("train", REACHER_TRAIN_GOALS), ("test", REACHER_TEST_GOALS)]
    )
    def test_succeeds_on_every_goal(self, split, goals):
        env = make_multigoal_reacher(split)
        for i, goal in enumerate(goals):
            td = _rollout_to(env, goal, 100, ReacherExpert(), seed=i)
            assert reacher_episode_success(td["next", "success"]), f"failed on goal {goal.tolist()}"

    def test_random_policy_fails(self):
        # the success metric is not trivially met
        env = make_multigoal_reacher("train")
        wins = [
            reacher_episode_success(_rollout_to(env, g, 100, seed=i)["next", "success"])
            for i, g in enumerate(REACHER_TRAIN_GOALS)
        ]
        assert sum(bool(w) for w in wins) <= 1

    def test_batched(self):
        obs = torch.randn(5, 8)
        td = ReacherExpert()(
            TensorDict(observation=obs, goal=torch.full((5, 2), 0.1), batch_size=[5])
        )
        assert td["action"].shape == (5, 2) and td["action"].abs().max() <= 1.0


class TestHandCraftedFeatures:
    @pytest.mark.parametrize("split", ["train", "test"])
    def test_phi_dot_w_equals_reward(self, split):
        env = TransformedEnv(
            make_multigoal_reacher(split, seed=0, max_episode_steps=25),
            FeatureTransform(ReacherL2Features()),
        )
        td = env.rollout(100, ReacherExpert(), break_when_any_done=False)
        td = ReacherL2TaskWeights()(td)
        predicted = (td["next", "features"] * td["task_weights"]).sum(-1, keepdim=True)
        torch.testing.assert_close(predicted, td["next", "reward"], atol=1e-5, rtol=0)

    def test_sign_of_eq7(self):
        # eq. 7 as printed (+||mu||^2) would give a positive reward far from the goal.
        phi = ReacherL2Features()(
            TensorDict(next=TensorDict(observation=torch.tensor([0.0] * 6 + [0.2, 0.0])))
        )
        w = ReacherL2TaskWeights()(TensorDict(goal=torch.tensor([-0.2, 0.0])))
        reward = (phi["next", "features"] * w["task_weights"]).sum()
        assert reward.item() == pytest.approx(-0.16, abs=1e-6)


class TestFeatureTransforms:
    def _env(self, **kwargs):
        return TransformedEnv(
            make_multigoal_reacher(seed=0, max_episode_steps=10),
            Compose(
                FeatureTransform(ReacherL2Features()),
                FeatureRewardTransform(task_weights=ReacherL2TaskWeights(), **kwargs),
            ),
        )

    def test_specs(self):
        check_env_specs(
            TransformedEnv(make_multigoal_reacher(seed=0), FeatureTransform(ReacherL2Features()))
        )
        check_env_specs(self._env())

    def test_features_need_root_and_next(self):
        env = TransformedEnv(make_multigoal_reacher(seed=0), FeatureTransform(ReacherL2Features()))
        td = env.rollout(5)
        # features of the transition s -> s' come from s' (the finger after the step)
        mu = td["next", "observation"][:, -2:]
        torch.testing.assert_close(td["next", "features"][:, 1:3], mu)
        assert torch.equal(td["features"][0], torch.zeros(4))  # reset: no transition yet
        torch.testing.assert_close(td["features"][1:], td["next", "features"][:-1])

    def test_reward_replaced(self):
        td = self._env().rollout(10)
        expected = -((td["next", "observation"][:, -2:] - td["next", "goal"]) ** 2).sum(
            -1, keepdim=True
        )
        torch.testing.assert_close(td["next", "reward"], expected, atol=1e-6, rtol=0)

    def test_reward_replaced_differs_with_other_weights(self):
        # with weights read from the data, phi . w follows the weights, not the env's reward
        env = TransformedEnv(make_multigoal_reacher(seed=0), FeatureTransform(ReacherL2Features()))
        td = env.rollout(3)
        ft = FeatureRewardTransform()
        with pytest.raises(KeyError, match="task_weights"):
            ft(td)
        td["next", "task_weights"] = torch.tensor([1.0, 0.0, 0.0, 0.0]).expand(3, 4)
        ft(td)
        torch.testing.assert_close(td["next", "reward"], torch.ones(3, 1))

    def test_offline_on_replay_sample(self):
        from torchrl.data import LazyTensorStorage, ReplayBuffer

        env = make_multigoal_reacher(seed=0)
        data = env.rollout(20)
        rb = ReplayBuffer(storage=LazyTensorStorage(100), batch_size=8)
        rb.append_transform(FeatureTransform(ReacherL2Features()))
        rb.extend(data)
        sample = rb.sample()
        torch.testing.assert_close(
            sample["next", "features"][:, 1:3], sample["next", "observation"][:, -2:]
        )

    def test_feature_dim_mismatch(self):
        phi = ReacherL2Features()
        t = FeatureTransform(phi, feature_dim=5)
        td = make_multigoal_reacher(seed=0).rollout(2)
        with pytest.raises(ValueError, match=r"shape \(2, 4\).*last dimension of 5"):
            t(td)

    @pytest.mark.parametrize(
        ("reshape", "error", "match"),
        [
            (lambda f: f.unsqueeze(1), ValueError, r"shape \(2, 1, 4\).*expected \(2, 4\)"),
            (lambda f: f.double(), TypeError, r"torch.float64.*torch.float32"),
        ],
        ids=["extra_dim", "float64"],
    )
    def test_phi_output_off_spec_is_refused(self, reshape, error, match):
        phi = ReacherL2Features()
        bad = TensorDictModule(
            lambda *xs: reshape(phi.module(*xs)), in_keys=phi.in_keys, out_keys=phi.out_keys
        )
        td = make_multigoal_reacher(seed=0).rollout(2)
        with pytest.raises(error, match=match):
            FeatureTransform(bad, feature_dim=4)(td)

    def test_weight_shape_mismatch(self):
        td = TensorDict(
            next=TensorDict(
                features=torch.ones(2, 4), task_weights=torch.ones(2, 3), batch_size=[2]
            ),
            batch_size=[2],
        )
        with pytest.raises(ValueError, match=r"\(2, 4\).*\(2, 3\)"):
            FeatureRewardTransform()(td)

    def test_out_key_must_be_next(self):
        with pytest.raises(ValueError, match="under 'next'"):
            FeatureTransform(ReacherL2Features(), out_key="features")
