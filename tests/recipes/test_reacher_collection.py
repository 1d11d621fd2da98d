"""recipes/multigoal_reacher.py past one process: collector workers, memmap replay, devices."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from recipe_runner import ROOT, TINY, read_rows, run_recipe

from acsf_torchrl.checkpoint import load_checkpoint, load_replay
from acsf_torchrl.training import loop


def _same_replay(a: Path, b: Path) -> None:
    first, second = load_replay(a / "acsf" / "checkpoint"), load_replay(b / "acsf" / "checkpoint")
    assert first.batch_size == second.batch_size and len(first) > 0
    assert sorted(map(str, first.keys(True, True))) == sorted(map(str, second.keys(True, True)))
    for key, value in first.items(True, True):
        assert torch.equal(second[key], value), key


@pytest.fixture(scope="module")
def two_workers(tmp_path_factory) -> Path:
    """A finished run of TINY collected by two worker processes."""
    run_dir = tmp_path_factory.mktemp("workers") / "run"
    run_recipe(run_dir, *TINY, "collector.num_workers=2", in_process=False)
    return run_dir


class TestCollectorWorkers:
    def test_two_workers_train_deterministically_and_refuse_to_resume(self, tmp_path, two_workers):
        rows = read_rows(two_workers / "acsf" / "eval.csv")
        assert [(r["frames"], r["split"]) for r in rows] == [
            (f, s) for f in ("0", "300", "600") for s in ("train", "test")
        ]
        state = load_checkpoint(two_workers / "acsf" / "checkpoint" / "state.pt")
        # 6 batches of 100 frames (50 from each worker); the last 5 are followed by 50 updates
        assert state["frames"] == 600 and state["replay"]["size"] == 600
        assert state["updates"] == 5 * 50
        assert state["settings"]["collector.num_workers"] == 2
        replay = load_replay(two_workers / "acsf" / "checkpoint")
        # a batch stacks the workers' 50 steps: worker 1's episode starts elsewhere than worker 0's
        assert not torch.equal(replay["observation"][0], replay["observation"][50])
        again = tmp_path / "again"
        run_recipe(again, *TINY, "collector.num_workers=2", in_process=False)
        _same_replay(two_workers, again)  # seeded from `seed`: the same run twice
        assert rows == read_rows(again / "acsf" / "eval.csv")
        # the workers' RNG states are not checkpointed: no resume, and the reason is named
        refused = run_recipe(again, *TINY, "collector.num_workers=2", "resume=true", fails=True)
        assert "resume=true with collector.num_workers=2" in refused.stderr
        single = run_recipe(again, *TINY, "resume=true", fails=True)
        assert (
            "checkpoint was written with collector.num_workers=2 but the config has "
            "collector.num_workers=1" in single.stderr
        )

    def test_ray_actors_collect_what_the_worker_processes_do(self, tmp_path, two_workers):
        pytest.importorskip("ray")
        run_dir = tmp_path / "ray"
        # RayCollector starts a local Ray instance in the recipe's process (no RAY_ADDRESS set)
        ray_run = (*TINY, "collector.num_workers=2", "collector.backend=ray")
        run_recipe(run_dir, *ray_run, in_process=False)
        _same_replay(two_workers, run_dir)  # the same seeded worker envs, the same weights
        assert read_rows(run_dir / "acsf" / "eval.csv") == read_rows(
            two_workers / "acsf" / "eval.csv"
        )
        state = load_checkpoint(run_dir / "acsf" / "checkpoint" / "state.pt")
        assert state["settings"]["collector.backend"] == "ray" and state["frames"] == 600
        refused = run_recipe(run_dir, *ray_run, "resume=true", fails=True)
        assert "collector.backend=ray: a checkpoint keeps the RNG state" in refused.stderr


class TestMemmapReplayStorage:
    def test_a_resumed_memmap_run_replays_the_in_memory_one(self, tmp_path):
        memory, memmap = tmp_path / "memory", tmp_path / "memmap"
        run_recipe(memory, *TINY)
        # interrupted after 300 frames: the checkpoint at 200 is resumed into a fresh memmap
        run_recipe(memmap, *TINY, "replay_buffer.storage=memmap", "stop_after_frames=300")
        files = memmap / "acsf" / "replay_memmap"
        assert (files / "observation.memmap").stat().st_size == 100000 * 8 * 4  # replay_buffer.size
        run_recipe(memmap, *TINY, "replay_buffer.storage=memmap", "resume=true")
        _same_replay(memory, memmap)
        a, b = (
            load_checkpoint(run / "acsf" / "checkpoint" / "state.pt") for run in (memory, memmap)
        )
        assert (a["frames"], a["updates"]) == (b["frames"], b["updates"]) == (600, 250)
        for name, value in a["loss"].items():  # the same samples, so the same updates
            assert torch.equal(b["loss"][name], value), name
        assert read_rows(memory / "acsf" / "eval.csv") == read_rows(memmap / "acsf" / "eval.csv")


class Built(Exception):
    """Raised by the spy once the collector's arguments are recorded."""


class TestDevices:
    @pytest.mark.parametrize("storage", ["memory", "memmap"])
    def test_env_on_cpu_actor_on_the_run_device_batches_where_the_buffer_is(
        self, tmp_path, monkeypatch, storage
    ):
        import multigoal_reacher as recipe

        # device=cuda without a GPU: get_device answers CPU, the wiring is what is checked
        run_device = torch.device("cpu")
        monkeypatch.setattr(loop, "get_device", lambda name: run_device)
        seen = {}

        def spy(env, actor, **kwargs):
            seen.update(kwargs, env=env, actor=actor)
            raise Built

        monkeypatch.setattr(loop, "make_collector", spy)
        with initialize_config_dir(str(ROOT / "recipes"), version_base="1.3"):
            cfg = compose(
                "multigoal_reacher",
                [f"run_dir={tmp_path}", *TINY, "device=cuda", f"replay_buffer.storage={storage}"],
            )
        setup = recipe.reacher_setup(cfg, run_device)
        with pytest.raises(Built):
            loop.train(cfg, "acsf", tmp_path / "acsf", setup)
        assert seen["device"] is run_device  # get_device's answer, not the config's string
        assert (
            seen["env"].device == torch.device("cpu") and seen["env"].base_env.device.type == "cpu"
        )
        assert seen["storing_device"] == torch.device("cpu")  # both storages' here
        assert seen["make_env"] is setup.make_train_env
        assert {p.device for p in seen["actor"].parameters()} == {run_device}
