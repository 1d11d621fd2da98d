"""The chunked replay format: a memmap buffer saved and restored a chunk at a time, exactly."""

from __future__ import annotations

import hashlib
import json
import tracemalloc

import pytest
import torch
from tensordict import TensorDict
from torch.profiler import ProfilerActivity, profile
from torchrl.data import LazyMemmapStorage, LazyTensorStorage, TensorDictReplayBuffer

from acsf_torchrl.checkpoint import (
    CheckpointError,
    TensorDictChunks,
    chunked,
    find_run_checkpoint,
    load_replay,
    load_run_checkpoint,
    save_checkpoint,
    save_run_checkpoint,
    save_tensordict,
    save_tensordict_chunked,
)
from acsf_torchrl.checkpoint import run as run_format
from acsf_torchrl.training.agent import make_replay_buffer
from acsf_torchrl.training.run_state import load_run, save_run

CPU = torch.device("cpu")


def _transitions(n: int, start: int = 0, width: int = 8) -> TensorDict:
    steps = torch.arange(start, start + n, dtype=torch.float32).unsqueeze(-1)
    return TensorDict(
        {
            "observation": steps + torch.linspace(0, 1, width),
            "action": torch.sin(steps),
            "next": {
                "observation": steps + 1 + torch.linspace(0, 1, width),
                "reward": steps * 0.5,
                "done": (steps % 7 == 0),
                "step": steps.long(),
            },
        },
        [n],
    )


def _memmap(tmp_path, name: str, size: int) -> TensorDictReplayBuffer:
    return make_replay_buffer(size, 16, CPU, storage="memmap", scratch_dir=tmp_path / name)


def _save_run_checkpoint_v1(folder, state, replay_buffer) -> None:
    """A run checkpoint as written before the chunked format (run format version 1)."""
    size = len(replay_buffer)
    replay = {"size": size, "writer": replay_buffer.writer.state_dict()}
    save_checkpoint({**state, "replay": replay}, folder / "state.pt")
    save_tensordict(replay_buffer.storage[:size], folder / "replay.pt")
    files = {}
    for name in ("state.pt", "replay.pt"):
        data = (folder / name).read_bytes()
        files[name] = {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    manifest = {"format": "acsf_torchrl.run_checkpoint", "version": 1, "files": files}
    (folder / "manifest.json").write_text(json.dumps(manifest))


def _assert_equal(expected: TensorDict, found: TensorDict) -> None:
    assert set(expected.keys(True, True)) == set(found.keys(True, True))
    for key in expected.keys(True, True):
        assert torch.equal(expected[key], found[key]), key


def _assert_same(a: TensorDictReplayBuffer, b: TensorDictReplayBuffer) -> None:
    assert len(a) == len(b)
    assert a.writer.state_dict() == b.writer.state_dict()
    _assert_equal(a.storage[: len(a)], b.storage[: len(b)])


class TestMemmapBufferRoundTrip:
    @pytest.mark.parametrize("n", [150, 400, 530])  # part-filled, full, wrapped around
    def test_save_run_load_run_restores_contents_cursor_and_samples(self, tmp_path, monkeypatch, n):
        monkeypatch.setattr(chunked, "CHUNK_BYTES", 1024)  # several chunks per leaf
        rb = _memmap(tmp_path, "a", 400)
        for start in range(0, n, 100):  # extended as a run does, batch after batch
            rb.extend(_transitions(min(100, n - start), start))
        save_run(tmp_path / "checkpoint", state={"frames": n}, replay_buffer=rb)
        after_save = rb.sample()  # the RNG as saved
        raw = sorted((tmp_path / "checkpoint").glob("replay.*.raw"))
        assert len(raw) == len(list(rb.storage[:1].keys(True, True)))
        restored = _memmap(tmp_path, "b", 400)
        assert load_run(tmp_path / "checkpoint", restored)["frames"] == n
        assert isinstance(restored.storage, LazyMemmapStorage)
        assert (tmp_path / "b" / "next" / "observation.memmap").is_file()  # refilled into files
        _assert_same(rb, restored)
        resumed = restored.sample()  # load_run set the RNG back as saved
        for key in after_save.keys(True, True):
            assert torch.equal(after_save[key], resumed[key]), key
        # the next write lands where the saved buffer's would
        rb.extend(_transitions(90, 10_000))
        restored.extend(_transitions(90, 10_000))
        _assert_same(rb, restored)

    def test_memory_buffer_round_trips_unchanged(self, tmp_path, monkeypatch):
        monkeypatch.setattr(chunked, "CHUNK_BYTES", 512)
        rb = make_replay_buffer(50, 4, CPU)
        rb.extend(_transitions(73))
        save_run_checkpoint(tmp_path / "c", {"frames": 73}, replay_buffer=rb)
        restored = make_replay_buffer(50, 4, CPU)
        load_run_checkpoint(tmp_path / "c", replay_buffer=restored)
        _assert_same(rb, restored)
        assert isinstance(restored.storage, LazyTensorStorage)
        _assert_equal(rb.storage[: len(rb)], load_replay(tmp_path / "c"))


def _largest_allocation(fn) -> int:
    """The largest single CPU tensor allocation while ``fn`` runs.

    ``aten::from_file`` is left out: a memmap storage maps its files (created at its first
    ``extend``, at full capacity) rather than allocate memory.
    """
    with profile(activities=[ProfilerActivity.CPU], profile_memory=True) as prof:
        fn()
    sizes = [e.cpu_memory_usage for e in prof.events() if e.name != "aten::from_file"]
    return max([0, *sizes])


def _python_peak(fn) -> int:
    """The peak of Python's own allocations (bytes objects, NumPy arrays) while ``fn`` runs."""
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


class TestBoundedMemory:
    ROWS, WIDTH, CHUNK = 6_000, 256, 64 << 10
    LEAF_BYTES = ROWS * WIDTH * 4  # the largest leaf of the buffer

    @pytest.mark.parametrize("measure", [_largest_allocation, _python_peak])
    def test_no_allocation_of_a_whole_leaf_while_saving_or_loading(
        self, tmp_path, monkeypatch, measure
    ):
        monkeypatch.setattr(chunked, "CHUNK_BYTES", self.CHUNK)
        # the torch allocations: at most a chunk; Python's: below a leaf (the manifest check
        # hashes files a block of 1 MiB at a time)
        bound = self.CHUNK if measure is _largest_allocation else self.LEAF_BYTES
        assert self.LEAF_BYTES > 4 * (1 << 20) and self.LEAF_BYTES > 40 * self.CHUNK
        rb = _memmap(tmp_path, "a", self.ROWS + 500)  # part-filled: a slice of the storage
        rb.extend(_transitions(self.ROWS, width=self.WIDTH))
        folder = tmp_path / "checkpoint"
        assert measure(lambda: save_run_checkpoint(folder, {}, replay_buffer=rb)) <= bound

        restored = _memmap(tmp_path, "b", self.ROWS + 500)
        extends, extend = [], restored.extend
        monkeypatch.setattr(
            restored, "extend", lambda data: extends.append(len(data)) or extend(data)
        )
        assert measure(lambda: load_run_checkpoint(folder, replay_buffer=restored)) <= bound
        row_bytes = sum(v[0].nbytes for v in rb.storage[:1].values(True, True))
        assert sum(extends) == self.ROWS and len(extends) > 40
        assert max(extends) * row_bytes <= self.CHUNK
        _assert_same(rb, restored)

    def test_chunks_hold_at_most_chunk_bytes(self, tmp_path):
        data = _transitions(100)
        path = save_tensordict_chunked(data, tmp_path / "d.pt", chunk_bytes=300)[0]
        chunks = list(TensorDictChunks(path, chunk_bytes=300))
        assert all(sum(v.nbytes for v in c.values(True, True)) <= 300 for c in chunks)
        assert sum(len(c) for c in chunks) == 100
        _assert_equal(data, torch.cat(chunks))
        # a row larger than a chunk still goes: one row at a time
        assert [len(c) for c in TensorDictChunks(path, chunk_bytes=1)] == [1] * 100


def _flip_byte(path, at: int = 5) -> None:
    with path.open("r+b") as f:
        f.seek(at)
        byte = f.read(1)
        f.seek(at)
        f.write(bytes([byte[0] ^ 0xFF]))


class TestDamagedChunkedFiles:
    @pytest.fixture
    def saved(self, tmp_path):
        return save_tensordict_chunked(_transitions(20), tmp_path / "d.pt", chunk_bytes=64)

    def test_truncated_raw_file_is_refused_by_name(self, saved):
        raw = saved[2]
        raw.write_bytes(raw.read_bytes()[:-3])
        with pytest.raises(CheckpointError, match=rf"{raw.name} is damaged: \d+ bytes, but"):
            TensorDictChunks(saved[0])

    def test_flipped_byte_is_refused_by_name(self, saved):
        _flip_byte(saved[1])
        with pytest.raises(CheckpointError, match=rf"{saved[1].name} is damaged: its sha256"):
            list(TensorDictChunks(saved[0], chunk_bytes=64))
        with pytest.raises(CheckpointError, match=rf"{saved[1].name} is damaged: its sha256"):
            TensorDictChunks(saved[0]).load()

    def test_missing_raw_file_is_refused_by_name(self, saved):
        saved[3].unlink()
        with pytest.raises(CheckpointError, match=rf"{saved[3].name} is missing"):
            TensorDictChunks(saved[0])

    @pytest.mark.parametrize("damage", ["truncated", "flipped"])
    def test_damaged_newest_run_checkpoint_falls_back(self, tmp_path, damage):
        folder = tmp_path / "checkpoint"
        rb = _memmap(tmp_path, "a", 64)
        rb.extend(_transitions(30))
        save_run_checkpoint(folder, {"frames": 30}, replay_buffer=rb)
        rb.extend(_transitions(30, 30))
        save_run_checkpoint(folder, {"frames": 60}, replay_buffer=rb)
        raw = folder / "replay.0.raw"
        if damage == "truncated":
            raw.write_bytes(raw.read_bytes()[:-4])
            message = r"replay\.0\.raw is damaged: \d+ bytes, but"
        else:
            _flip_byte(raw)
            message = r"replay\.0\.raw is damaged: its sha256"
        with pytest.raises(CheckpointError, match=message):
            load_run_checkpoint(folder, replay_buffer=_memmap(tmp_path, "b", 64))
        with pytest.warns(UserWarning, match=f"skipping checkpoint {folder}: .*{message}"):
            found = find_run_checkpoint(folder)
        assert found == tmp_path / "checkpoint.old"
        restored = _memmap(tmp_path, "c", 64)
        assert load_run_checkpoint(found, replay_buffer=restored)["frames"] == 30
        assert torch.equal(restored.storage[:30]["observation"], _transitions(30)["observation"])

    def test_a_write_that_fails_midway_leaves_the_previous_checkpoint(self, tmp_path, monkeypatch):
        folder = tmp_path / "checkpoint"
        save_run_checkpoint(folder, {"frames": 4}, replay_buffer=_filled_memory(4))

        def dies_after_writing(data, path):
            save_tensordict_chunked(data[: len(data) // 2], path)
            raise KeyboardInterrupt

        monkeypatch.setattr(run_format, "save_tensordict_chunked", dies_after_writing)
        with pytest.raises(KeyboardInterrupt):
            save_run_checkpoint(folder, {"frames": 8}, replay_buffer=_filled_memory(8))
        assert find_run_checkpoint(folder) == folder
        assert load_run_checkpoint(folder)["frames"] == 4


def _filled_memory(n: int, size: int = 16) -> TensorDictReplayBuffer:
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(size), batch_size=2)
    if n:
        rb.extend(_transitions(n))
    return rb


class TestOldFormatStillLoads:
    def test_a_version_1_checkpoint_restores_either_storage(self, tmp_path):
        folder = tmp_path / "checkpoint"
        folder.mkdir()
        rb = _filled_memory(21)  # wrapped around
        _save_run_checkpoint_v1(folder, {"frames": 21}, rb)
        assert find_run_checkpoint(folder) == folder
        for restored in (_filled_memory(0), _memmap(tmp_path, "m", 16)):
            assert load_run_checkpoint(folder, replay_buffer=restored)["frames"] == 21
            _assert_same(rb, restored)
        _assert_equal(rb.storage[: len(rb)], load_replay(folder))

    def test_a_version_1_checkpoint_stays_the_fallback_of_a_new_one(self, tmp_path):
        folder = tmp_path / "checkpoint"
        folder.mkdir()
        _save_run_checkpoint_v1(folder, {"frames": 5}, _filled_memory(5))
        save_run_checkpoint(folder, {"frames": 9}, replay_buffer=_filled_memory(9))
        assert json.loads((folder / "manifest.json").read_text())["version"] == 2
        old = tmp_path / "checkpoint.old"
        restored = _filled_memory(0)
        assert load_run_checkpoint(old, replay_buffer=restored)["frames"] == 5
        assert len(restored) == 5
