from __future__ import annotations

import os

import pytest
import torch
from tensordict import NonTensorData, TensorDict

from acsf_torchrl import keys
from acsf_torchrl.data import (
    cat_datasets,
    collect_mixture,
    load_dataset,
    save_dataset,
    split_episodes,
)
from acsf_torchrl.envs import REACHER_TRAIN_GOALS, ReacherExpert, make_multigoal_reacher

GOALS = REACHER_TRAIN_GOALS[:3]


class _RunsCode:
    """Unpickling this calls ``os.mkdir(marker)``: a stand-in for attacker code."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (os.mkdir, (self.marker,))


def _collect(**kwargs):
    env = make_multigoal_reacher("train", seed=0)
    options = {"episodes_per_task": 4, "max_steps": 8, "progress": False} | kwargs
    return collect_mixture(env, ReacherExpert(), [TensorDict(goal=g) for g in GOALS], **options)


class TestCollectMixture:
    def test_layout_and_goals(self):
        data = _collect(expert_share=0.5)
        assert data.batch_size == torch.Size([3 * 4 * 8])
        for key in (keys.OBSERVATION, keys.ACTION, keys.GOAL, keys.NEXT_OBSERVATION):
            assert key in data.keys(include_nested=True)
        assert data[keys.NEXT_REWARD].shape == (96, 1)
        for i, goal in enumerate(GOALS):
            assert torch.equal(data[keys.GOAL][data[keys.TASK_INDEX] == i], goal.expand(32, 2))
        assert data[keys.EPISODE].unique().numel() == 12

    @pytest.mark.parametrize("share, expected", [(0.0, 0.0), (0.75, 0.75), (1.0, 1.0)])
    def test_expert_share(self, share, expected):
        assert _collect(expert_share=share)[keys.EXPERT].float().mean().item() == expected

    def test_expert_part_is_the_expert_and_random_part_is_noisy(self):
        data = _collect(expert_share=0.5, action_noise=0.3)
        expert = data[data[keys.EXPERT]]
        torch.testing.assert_close(expert[keys.ACTION], ReacherExpert()(expert.clone())["action"])
        random_part = data[~data[keys.EXPERT]]
        assert random_part[keys.ACTION].abs().max() <= 1.0
        assert random_part[keys.ACTION].std() > 0.3  # uniform on [-1, 1] plus noise

    def test_seeded(self):
        a, b = _collect(seed=3), _collect(seed=3)
        assert torch.equal(a[keys.ACTION], b[keys.ACTION])
        assert not torch.equal(a[keys.ACTION], _collect(seed=4)[keys.ACTION])

    @pytest.mark.parametrize("share", [-0.1, 1.01])
    def test_share_outside_unit_interval(self, share):
        with pytest.raises(ValueError, match=r"expert_share must be in \[0, 1\]"):
            _collect(expert_share=share)

    def test_empty_requests(self):
        env = make_multigoal_reacher("train", seed=0)
        with pytest.raises(ValueError, match="tasks is empty"):
            collect_mixture(env, ReacherExpert(), [], episodes_per_task=1, max_steps=2)
        with pytest.raises(ValueError, match="episodes_per_task"):
            _collect(episodes_per_task=0)

    def test_metaworld_tasks(self):
        from acsf_torchrl.envs import metaworld
        from acsf_torchrl.envs import metaworld_experts as experts

        tasks = ("reach-v3", "door-close-v3")
        env = metaworld.make_metaworld(tasks, seed=0, randomize_goals=False, max_episode_steps=5)
        resets = [TensorDict(task_id=torch.tensor([i])) for i in range(2)]
        data = collect_mixture(
            env, experts.MetaWorldExpert(tasks), resets, episodes_per_task=1, max_steps=5,
            progress=False,
        )  # fmt: skip
        assert torch.equal(data[keys.TASK_ID].squeeze(-1), data[keys.TASK_INDEX])
        assert torch.equal(data[keys.GOAL][:, :2].argmax(-1), data[keys.TASK_INDEX])


class TestDatasetIO:
    def test_round_trip(self, tmp_path):
        data = _collect()
        save_dataset(data, tmp_path / "d", metadata={"expert_share": 0.8})
        loaded, meta = load_dataset(tmp_path / "d")
        assert meta == {"expert_share": 0.8}
        assert (loaded == data).all()

    def test_memmap_dataset_with_a_pickle_is_not_read(self, tmp_path):
        # the format save_dataset used to write: load_memmap unpickled its non-tensor entries
        marker, folder = tmp_path / "ran", tmp_path / "d"
        evil = TensorDict(
            {"x": torch.ones(2), "e": NonTensorData(_RunsCode(marker), batch_size=[2])}, [2]
        )
        evil.memmap(folder)
        (folder / "collection.json").write_text("{}")
        with pytest.raises(ValueError, match="entry 'e' is not a plain tensor"):
            load_dataset(folder)
        assert not marker.exists()
        # its plain tensors still load: datasets saved before the tensor-only format
        data = _collect()
        data.memmap(tmp_path / "old")
        (tmp_path / "old" / "collection.json").write_text('{"expert_share": 0.8}')
        loaded, meta = load_dataset(tmp_path / "old")
        assert (loaded == data).all() and meta == {"expert_share": 0.8}
        # what save_dataset writes now holds tensors only
        save_dataset(_collect(), tmp_path / "new")
        assert sorted(p.name for p in (tmp_path / "new").iterdir()) == [
            "collection.json",
            "data.pt",
            "manifest.json",
        ]

    def test_saved_without_a_manifest_is_read_with_a_warning(self, tmp_path):
        # a data.pt from before manifests: nothing to verify it against (damage is the
        # robustness catalogue's case data_garbled)
        data = _collect()
        save_dataset(data, tmp_path / "d")
        (tmp_path / "d" / "manifest.json").unlink()
        with pytest.warns(UserWarning, match=r"has no manifest.json: data.pt read unverified"):
            loaded, _ = load_dataset(tmp_path / "d")
        assert (loaded == data).all()

    def test_empty_and_missing(self, tmp_path):
        with pytest.raises(ValueError, match="empty dataset"):
            save_dataset(_collect()[:0], tmp_path / "d")
        with pytest.raises(FileNotFoundError, match="no dataset at"):
            load_dataset(tmp_path / "nothing")


class TestSplits:
    def test_split_episodes_whole_episodes_per_task(self):
        data = _collect(episodes_per_task=5)
        kept, held = split_episodes(data, holdout_fraction=0.4, seed=0)
        assert len(kept) + len(held) == len(data)
        assert not set(kept[keys.EPISODE].tolist()) & set(held[keys.EPISODE].tolist())
        for part in (kept, held):
            assert part[keys.TASK_INDEX].unique().tolist() == [0, 1, 2]
        assert len(held) == 3 * 2 * 8

    def test_cat_renumbers(self):
        data = _collect(episodes_per_task=1)
        both = cat_datasets([data, data])
        assert both[keys.TASK_INDEX].unique().tolist() == list(range(6))
        assert both[keys.EPISODE].unique().numel() == 6
