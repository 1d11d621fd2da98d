from __future__ import annotations

import hashlib
import json
import os
import random

import numpy as np
import pytest
import torch
from tensordict import NonTensorData, TensorDict
from torchrl.data import LazyMemmapStorage, LazyTensorStorage, TensorDictReplayBuffer

from acsf_torchrl.checkpoint import (
    CheckpointError,
    check_feature_dim,
    find_run_checkpoint,
    get_rng_state,
    load_checkpoint,
    load_run_checkpoint,
    load_tensordict,
    save_checkpoint,
    save_run_checkpoint,
    save_tensordict,
    set_rng_state,
)


class TestCheckpointIO:
    def test_round_trip(self, tmp_path):
        net = torch.nn.Linear(3, 2)
        path = save_checkpoint({"net": net.state_dict(), "frames": 7}, tmp_path / "a" / "c.pt")
        out = load_checkpoint(path)
        assert out["frames"] == 7
        torch.testing.assert_close(out["net"]["weight"], net.weight.detach())

    def test_failed_write_keeps_previous(self, tmp_path):
        path = save_checkpoint({"frames": 1}, tmp_path / "c.pt")

        class Unpicklable:
            def __reduce__(self):
                raise RuntimeError("boom")

        with pytest.raises(RuntimeError, match="boom"):
            save_checkpoint({"frames": 2, "bad": Unpicklable()}, path)
        assert load_checkpoint(path)["frames"] == 1
        assert [p.name for p in tmp_path.iterdir()] == ["c.pt"]

    def test_refuses_arbitrary_pickle(self, tmp_path):
        path = tmp_path / "evil.pt"
        torch.save({"obj": object()}, path)
        with pytest.raises(CheckpointError, match=r"evil\.pt holds objects other than tensors"):
            load_checkpoint(path)

    def test_feature_dim_mismatch(self):
        with pytest.raises(ValueError, match="feature_dim=4 but the config expects feature_dim=6"):
            check_feature_dim({"feature_dim": 4}, 6)
        with pytest.raises(ValueError, match="no 'feature_dim'"):
            check_feature_dim({}, 6)


class TestRngState:
    def test_restores_all_generators_through_a_checkpoint(self, tmp_path):
        state = get_rng_state()
        expected = (random.random(), np.random.rand(), torch.rand(1))
        save_checkpoint({"rng": state}, tmp_path / "rng.pt")
        set_rng_state(load_checkpoint(tmp_path / "rng.pt")["rng"])
        assert (random.random(), np.random.rand()) == expected[:2]
        assert torch.equal(torch.rand(1), expected[2])


class _RunsCode:
    """Unpickling this calls ``os.mkdir(marker)``: a stand-in for attacker code."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (os.mkdir, (self.marker,))


def _buffer(size: int = 10) -> TensorDictReplayBuffer:
    return TensorDictReplayBuffer(storage=LazyTensorStorage(size), batch_size=2)


def _filled(n: int = 4, size: int = 10) -> TensorDictReplayBuffer:
    rb = _buffer(size)
    rb.extend(TensorDict({"x": torch.arange(float(n)).unsqueeze(-1)}, batch_size=[n]))
    return rb


def _rewrite_manifest(folder):
    # an attacker can recompute the hashes: they guard against damage, not intent
    manifest = json.loads((folder / "manifest.json").read_text())
    for name in manifest["files"]:
        data = (folder / name).read_bytes()
        manifest["files"][name] = {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    (folder / "manifest.json").write_text(json.dumps(manifest))


class TestRunCheckpointRunsNoCode:
    def test_memmap_replay_with_a_pickle_is_refused_unread(self, tmp_path):
        # the layout load_run used to read with TensorDict.load_memmap (which ran the pickle)
        marker, folder = tmp_path / "ran", tmp_path / "checkpoint"
        save_checkpoint({"frames": 4, "replay": {"size": 4, "cursor": 4}}, folder / "state.pt")
        evil = TensorDict(
            {"x": torch.ones(4, 1), "e": NonTensorData(_RunsCode(marker), batch_size=[4])}, [4]
        )
        evil.memmap(folder / "replay")
        assert (folder / "replay" / "e" / "other.pickle").is_file()
        with pytest.raises(CheckpointError, match=r"has no manifest\.json"):
            load_run_checkpoint(folder, replay_buffer=_buffer())
        with pytest.warns(UserWarning, match="read unverified"):
            with pytest.raises(CheckpointError, match="entry 'e' is not a plain tensor"):
                load_run_checkpoint(folder, replay_buffer=_buffer(), allow_unverified=True)
        with pytest.warns(UserWarning, match="skipping checkpoint"):
            with pytest.raises(CheckpointError, match="no good checkpoint"):
                find_run_checkpoint(folder)
        assert not marker.exists()

    @pytest.mark.parametrize("name", ["state.pt", "replay.pt"])
    def test_pickle_in_a_file_with_matching_hashes_is_refused(self, tmp_path, name):
        marker, folder = tmp_path / "ran", tmp_path / "checkpoint"
        save_run_checkpoint(folder, {"frames": 4}, replay_buffer=_filled())
        torch.save({"format": "acsf_torchrl.tensordict", "obj": _RunsCode(marker)}, folder / name)
        _rewrite_manifest(folder)
        with pytest.raises(CheckpointError, match=rf"{name} holds objects other than tensors"):
            load_run_checkpoint(folder, replay_buffer=_buffer())
        assert not marker.exists()

    def test_tensordict_file_refuses_non_tensors(self, tmp_path):
        data = TensorDict({"x": torch.ones(2), "n": NonTensorData("a", batch_size=[2])}, [2])
        with pytest.raises(TypeError, match="entry 'n' is a NonTensorData"):
            save_tensordict(data, tmp_path / "d.pt")
        save_checkpoint({"format": "other"}, tmp_path / "o.pt")
        with pytest.raises(CheckpointError, match="format 'other'"):
            load_tensordict(tmp_path / "o.pt")

    def test_a_slice_is_saved_without_its_whole_storage(self, tmp_path):
        big = TensorDict({"x": torch.zeros(10_000, 8)}, [10_000])
        small = save_tensordict(big[:10], tmp_path / "small.pt")
        assert small.stat().st_size < 10_000 * 8 * 4 / 10


def _garble_state(folder):
    with (folder / "state.pt").open("r+b") as f:
        f.seek(200)
        f.write(bytes(range(256)))


def _truncate_replay(folder):
    path = folder / "replay.pt"
    path.write_bytes(path.read_bytes()[:-100])


DAMAGES = {
    "garbled state.pt": (_garble_state, "state.pt is damaged: its sha256"),
    "truncated replay.pt": (_truncate_replay, "replay.pt is damaged: .* bytes, but"),
    "deleted replay.pt": (lambda f: (f / "replay.pt").unlink(), "replay.pt is missing"),
    "deleted manifest": (lambda f: (f / "manifest.json").unlink(), "has no manifest.json"),
    "garbled manifest": (lambda f: (f / "manifest.json").write_text("{"), "manifest.json is"),
}


class TestRunCheckpointVerifiesItself:
    def test_round_trip_after_wrap_around(self, tmp_path):
        rb = _filled(n=13, size=10)
        save_run_checkpoint(tmp_path / "c", {"frames": 13}, replay_buffer=rb)
        restored = _buffer()
        assert load_run_checkpoint(tmp_path / "c", replay_buffer=restored)["frames"] == 13
        assert torch.equal(restored.storage[:10]["x"], rb.storage[:10]["x"])
        assert (
            restored.writer.state_dict()
            == rb.writer.state_dict()
            == {
                "_cursor": 3,
                "_write_count": 13,
            }
        )

    @pytest.mark.parametrize("n", [3, 10, 13])  # part-filled, full, wrapped around
    def test_round_trip_between_memmap_and_memory_storages(self, tmp_path, n):
        memmap = TensorDictReplayBuffer(
            storage=LazyMemmapStorage(10, scratch_dir=tmp_path / "a"), batch_size=2
        )
        memmap.extend(TensorDict({"x": torch.arange(float(n)).unsqueeze(-1)}, batch_size=[n]))
        save_run_checkpoint(tmp_path / "c", {"frames": n}, replay_buffer=memmap)
        assert load_tensordict(tmp_path / "c" / "replay.pt")["x"].flatten().tolist() == (
            memmap.storage[: len(memmap)]["x"].flatten().tolist()  # plain tensors, no memmap class
        )
        restored = [
            TensorDictReplayBuffer(
                storage=LazyMemmapStorage(10, scratch_dir=tmp_path / "b"), batch_size=2
            ),
            _buffer(),
        ]
        for rb in restored:
            load_run_checkpoint(tmp_path / "c", replay_buffer=rb)
            assert torch.equal(rb.storage[: len(rb)]["x"], memmap.storage[: len(memmap)]["x"])
            assert rb.writer.state_dict() == memmap.writer.state_dict()
        # and back: a memory buffer's checkpoint fills a memmap one
        save_run_checkpoint(tmp_path / "d", {"frames": n}, replay_buffer=restored[1])
        again = TensorDictReplayBuffer(
            storage=LazyMemmapStorage(10, scratch_dir=tmp_path / "e"), batch_size=2
        )
        load_run_checkpoint(tmp_path / "d", replay_buffer=again)
        assert torch.equal(again.storage[: len(again)]["x"], memmap.storage[: len(memmap)]["x"])

    @pytest.mark.parametrize("damage", list(DAMAGES))
    def test_damaged_newest_is_refused_by_name_and_the_previous_used(self, tmp_path, damage):
        folder = tmp_path / "checkpoint"
        save_run_checkpoint(folder, {"frames": 4}, replay_buffer=_filled(4))
        save_run_checkpoint(folder, {"frames": 6}, replay_buffer=_filled(6))
        spoil, message = DAMAGES[damage]
        spoil(folder)
        with pytest.raises(CheckpointError, match=message):
            load_run_checkpoint(folder, replay_buffer=_buffer())
        with pytest.warns(UserWarning, match=f"skipping checkpoint {folder}: .*{message}"):
            found = find_run_checkpoint(folder)
        assert found == tmp_path / "checkpoint.old"
        restored = _buffer()
        assert load_run_checkpoint(found, replay_buffer=restored)["frames"] == 4
        assert len(restored) == 4
        # the next write never keeps the damaged folder as the fallback
        save_run_checkpoint(folder, {"frames": 8}, replay_buffer=_filled(8))
        assert load_run_checkpoint(folder.with_name("checkpoint.old"))["frames"] == 4
        assert load_run_checkpoint(folder)["frames"] == 8

    def test_an_interrupted_write_leaves_the_previous_one(self, tmp_path):
        folder = tmp_path / "checkpoint"
        save_run_checkpoint(folder, {"frames": 4}, replay_buffer=_filled(4))
        # killed after moving the good one aside, the new one still in checkpoint.tmp
        folder.rename(tmp_path / "checkpoint.old")
        (tmp_path / "checkpoint.tmp").mkdir()
        assert find_run_checkpoint(folder) == tmp_path / "checkpoint.old"
        assert find_run_checkpoint(tmp_path / "nothing") is None

    def test_an_old_checkpoint_stays_as_the_fallback_of_the_first_new_one(self, tmp_path):
        folder = tmp_path / "checkpoint"
        save_checkpoint({"frames": 3, "replay": {"size": 0}}, folder / "state.pt")  # no manifest
        save_run_checkpoint(folder, {"frames": 5})
        assert load_run_checkpoint(folder)["frames"] == 5
        old = tmp_path / "checkpoint.old"
        assert load_run_checkpoint(old, allow_unverified=True)["frames"] == 3

    def test_refuses_a_buffer_that_cannot_take_the_items(self, tmp_path):
        save_run_checkpoint(tmp_path / "c", {"frames": 6}, replay_buffer=_filled(6))
        with pytest.raises(CheckpointError, match="holds 6 replay items but the buffer takes 5"):
            load_run_checkpoint(tmp_path / "c", replay_buffer=_buffer(5))
        with pytest.raises(CheckpointError, match="needs an empty replay buffer"):
            load_run_checkpoint(tmp_path / "c", replay_buffer=_filled(2))

    def test_an_old_unverified_checkpoint_reads_only_when_allowed(self, tmp_path):
        # the layout written before manifests: state.pt, the replay as a TensorDict memmap
        folder = tmp_path / "checkpoint"
        rb = _filled(n=13, size=10)
        save_checkpoint({"frames": 13, "replay": {"size": 10, "cursor": 3}}, folder / "state.pt")
        rb.storage[:10].memmap(folder / "replay")
        with pytest.raises(CheckpointError, match=r"has no manifest\.json"):
            load_run_checkpoint(folder)
        assert find_run_checkpoint(folder, allow_unverified=True) == folder
        restored = _buffer()
        with pytest.warns(UserWarning, match="read unverified"):
            state = load_run_checkpoint(folder, replay_buffer=restored, allow_unverified=True)
        assert state["frames"] == 13 and restored.writer.state_dict()["_cursor"] == 3
        assert torch.equal(restored.storage[:10]["x"], rb.storage[:10]["x"])
        # a truncated memmap is refused by name, never read as zeros
        (folder / "replay" / "x.memmap").write_bytes(b"\0" * 8)
        with pytest.warns(UserWarning, match="read unverified"):
            with pytest.raises(
                CheckpointError, match=r"x\.memmap is damaged: 8 bytes, expected 40"
            ):
                load_run_checkpoint(folder, replay_buffer=_buffer(), allow_unverified=True)
