"""The hostile cases on files and training: damaged or crafted checkpoints, datasets and
phi / w files, and NaN during training. Their outcomes are read as in ``robustness_actions.py``.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from collections.abc import Callable
from pathlib import Path

import torch
from tensordict import NonTensorData, TensorDict

from benchmarks.robustness_actions import (
    CLEAR_ERROR,
    CODE_EXECUTION,
    CONFUSING_ERROR,
    CORRECT,
    DATA_LOST,
    NAN_ENV_RUNNER,
    REFUSED_FALLBACK,
    SILENT_GARBAGE,
    TINY,
    Outcome,
    Workspace,
    expect_error,
    expect_refusal,
    last_error,
    run_recipe,
)


# ---------------------------------------------------------------- damaged checkpoints
class _RunsCode:
    """Unpickling this calls ``os.mkdir(marker)``: a stand-in for attacker code."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return (os.mkdir, (self.marker,))


def _rewrite_manifest(folder: Path) -> None:
    # an attacker can recompute the hashes: they guard against damage, not intent
    manifest = json.loads((folder / "manifest.json").read_text())
    for name in manifest["files"]:
        data = (folder / name).read_bytes()
        manifest["files"][name] = {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    (folder / "manifest.json").write_text(json.dumps(manifest))


def garble_state(ckpt: Path, marker: Path) -> None:
    with (ckpt / "state.pt").open("r+b") as f:
        f.seek(200)
        f.write(bytes(range(256)))


def truncate_replay(ckpt: Path, marker: Path) -> None:
    path = ckpt / "replay.pt"
    path.write_bytes(path.read_bytes()[:-100])


def truncate_replay_data(ckpt: Path, marker: Path) -> None:
    path = min(ckpt.glob("replay.*.raw"))  # the rows of one replay entry, beside its index
    path.write_bytes(path.read_bytes()[:-100])


def delete_replay(ckpt: Path, marker: Path) -> None:
    (ckpt / "replay.pt").unlink()


def pickle_in_replay(ckpt: Path, marker: Path) -> None:
    torch.save({"format": "acsf_torchrl.tensordict", "obj": _RunsCode(marker)}, ckpt / "replay.pt")
    _rewrite_manifest(ckpt)


def pickle_in_legacy_memmap(ckpt: Path, marker: Path) -> None:
    # the layout from before manifests, which load_run read with TensorDict.load_memmap
    (ckpt / "manifest.json").unlink()
    (ckpt / "replay.pt").unlink()
    n = 4
    evil = TensorDict(
        {"x": torch.ones(n, 1), "e": NonTensorData(_RunsCode(marker), batch_size=[n])}, [n]
    )
    evil.memmap(ckpt / "replay")


def _checkpoint_health(ckpt: Path) -> tuple[int, int, bool]:
    """Frames, intact replay items and whether every float of the checkpoint is finite."""
    from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

    from acsf_torchrl.checkpoint import load_run_checkpoint

    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(100_000))
    state = load_run_checkpoint(ckpt, replay_buffer=rb)
    items = rb.storage[: len(rb)]
    tensors = [v for v in items.values(True, True) if v.is_floating_point()]
    tensors += [v for v in state["loss"].values() if v.is_floating_point()]
    finite = all(bool(v.isfinite().all()) for v in tensors)
    # a replay restored as zeros: observations hold cos and sin of the joints, never all zero
    zero_rows = int((items.get("observation").abs().sum(-1) == 0).sum()) if len(rb) else 0
    return int(state["frames"]), len(rb) - zero_rows, finite


def damaged(spoil: Callable[[Path, Path], None], names: str) -> Callable[[Workspace], Outcome]:
    """Spoils the newest checkpoint of a finished run, resumes it and checks what it continued."""

    def run(ws: Workspace) -> Outcome:
        run_dir = ws.copy_of_trained_run(spoil.__name__)
        marker = run_dir.parent / "attacker_code_ran"
        spoil(run_dir / "acsf" / "checkpoint", marker)
        result = run_recipe(run_dir, *TINY, "resume=true")
        if marker.exists():
            return Outcome(CODE_EXECUTION, f"the pickle ran os.mkdir (exit {result.returncode})")
        if result.returncode != 0:
            message = last_error(result.stderr)
            good = re.search(names, message)
            return Outcome(CLEAR_ERROR if good else CONFUSING_ERROR, message)
        skipped = re.findall(r"skipping checkpoint .*", result.stderr)
        frames, intact, finite = _checkpoint_health(run_dir / "acsf" / "checkpoint")
        if frames != 400 or intact != 400 or not finite:
            return Outcome(
                DATA_LOST, f"resumed to {frames} frames, {intact} intact replay items, {finite=}"
            )
        if not skipped or not re.search(names, skipped[0]):
            return Outcome(SILENT_GARBAGE, "resumed from the damaged checkpoint without a word")
        return Outcome(REFUSED_FALLBACK, skipped[0].split(": ", 1)[1] + " (checkpoint.old used)")

    return run


def resume_changed(override: str, match: str) -> Callable[[Workspace], Outcome]:
    """Resumes a finished run with one setting changed; its recorded config must stay its own."""

    def run(ws: Workspace) -> Outcome:
        run_dir = ws.copy_of_trained_run(f"resume {override}")
        record = run_dir / ".hydra" / "config.yaml"
        before = record.read_text()
        outcome = expect_refusal(run_recipe(run_dir, *TINY, "resume=true", override), match)
        if record.read_text() != before:
            return Outcome(DATA_LOST, f"{record.name} rewritten by the refused resume")
        return outcome

    return run


def _garble_middle(path: Path) -> None:
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    data[middle : middle + 256] = bytes(range(256))
    path.write_bytes(bytes(data))


def garbled_dataset(ws: Workspace) -> Outcome:
    """256 garbled bytes in the middle of a saved dataset's ``data.pt`` (its tensor bytes)."""
    from acsf_torchrl.data import load_dataset, save_dataset

    folder = ws.folder("dataset") / "train"
    data = TensorDict(observation=torch.randn(500, 8), action=torch.rand(500, 2), batch_size=[500])
    save_dataset(data, folder)
    _garble_middle(folder / "data.pt")
    outcome = expect_error(lambda: load_dataset(folder), r"data\.pt is damaged")
    if outcome.category == SILENT_GARBAGE:
        loaded, _ = load_dataset(folder)
        if (loaded == data).all():  # the bytes hit nothing read: a harmless case
            return Outcome(CORRECT, "loaded, unchanged")
    return outcome


def pickle_in_dataset(ws: Workspace) -> Outcome:
    from acsf_torchrl.data import load_dataset, save_dataset

    folder = ws.folder("dataset_pickle") / "train"
    marker = folder.parent / "attacker_code_ran"
    save_dataset(TensorDict(x=torch.ones(4, 1), batch_size=[4]), folder)
    torch.save({"format": "acsf_torchrl.tensordict", "obj": _RunsCode(marker)}, folder / "data.pt")
    if (folder / "manifest.json").is_file():
        _rewrite_manifest(folder)
    outcome = expect_error(lambda: load_dataset(folder), r"data\.pt")
    if marker.exists():
        return Outcome(CODE_EXECUTION, "the pickle ran os.mkdir")
    return outcome


def garbled_features(ws: Workspace) -> Outcome:
    """256 garbled bytes in the middle of a ``phi`` / ``w`` checkpoint (``features_checkpoint=``)."""
    from acsf_torchrl.checkpoint.features import build_module
    from acsf_torchrl.objectives import load_decomposition, save_decomposition

    spec = {"class": "FeatureNet", "args": [8, 2, 4], "kwargs": {"num_cells": [64, 64]}}
    torch.manual_seed(0)
    phi = build_module(spec)
    path = save_decomposition(
        ws.folder("features") / "phi_w.pt", method="joint", phi_spec=spec, phi=phi
    )
    _garble_middle(path)
    outcome = expect_error(lambda: load_decomposition(path, feature_dim=4), r"phi_w\.pt is damaged")
    if outcome.category == SILENT_GARBAGE:
        loaded, _, _ = load_decomposition(path, feature_dim=4)
        same = all(
            torch.equal(a, b) for a, b in zip(phi.parameters(), loaded.parameters(), strict=True)
        )
        return Outcome(CORRECT, "loaded, unchanged") if same else outcome
    return outcome


# ---------------------------------------------------------------- NaN in training
def nan_reward(ws: Workspace) -> Outcome:
    """agent=sac whose training env's reward turns NaN after 250 steps; then resumed, healthy."""
    run_dir = ws.folder("nan_reward") / "run"
    overrides = (*TINY, "agent=sac")
    stopped = run_recipe(run_dir, "nan_after=250", *overrides, script=NAN_ENV_RUNNER)
    outcome = expect_refusal(stopped, r"NonFiniteError: .*\('next', 'reward'\)")
    if outcome.category != CLEAR_ERROR:
        return outcome
    resumed = run_recipe(run_dir, *overrides, "resume=true")
    if resumed.returncode != 0:
        return Outcome(DATA_LOST, "the resume after the NaN failed: " + last_error(resumed.stderr))
    return outcome


def diverged_update(ws: Workspace) -> Outcome:
    """Adam's first steps are about lr in size: with lr=1e30 the networks overflow at once."""
    run_dir = ws.folder("diverged") / "run"
    # a checkpoint at 100 frames; the first updates come with the batch that reaches 200
    overrides = ("collector.init_random_frames=200", "checkpoint.every_frames=100")
    outcome = expect_refusal(
        run_recipe(run_dir, *TINY, *overrides, "optim.lr=1e30"),
        r"NonFiniteError: .*stopped before optimizer.step\(\)",
    )
    if outcome.category != CLEAR_ERROR:
        return outcome
    frames, _, finite = _checkpoint_health(run_dir / "acsf" / "checkpoint")
    if frames != 100 or not finite:
        return Outcome(DATA_LOST, f"the last checkpoint: {frames} frames, {finite=}")
    return outcome
