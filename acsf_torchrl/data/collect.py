"""Expert / random mixture data for learning ``phi`` and ``w`` (paper section 4, appendix A.1).

A random policy alone does not cover the state space of a continuous control
task, so the paper trains the reward decomposition on a mixture: 75-85% of the
transitions come from a scripted expert, the rest from a random policy with
action noise. :func:`collect_mixture` does this per task (a goal for the
reacher, a task id for Meta-World) on any TorchRL env whose reset can pick the
task (``env.reset(task_td, set_state=True)``), with any expert policy.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import EnvBase
from tqdm.auto import tqdm

from acsf_torchrl import keys
from acsf_torchrl.checkpoint import (
    CheckpointError,
    load_tensordict,
    read_memmap_tensors,
    save_tensordict,
)

__all__ = [
    "TRANSITION_KEYS",
    "cat_datasets",
    "collect_mixture",
    "load_dataset",
    "save_dataset",
    "split_episodes",
]

#: The entries kept from each step (others, e.g. ``"success"``, are dropped).
TRANSITION_KEYS = (
    keys.OBSERVATION,
    keys.GOAL,
    keys.ACTION,
    keys.NEXT_OBSERVATION,
    keys.NEXT_REWARD,
    keys.NEXT_TERMINATED,
    ("next", keys.DONE),
    keys.TASK_ID,
)
_META_FILE = "collection.json"
_DATA_FILE = "data.pt"
_MANIFEST_FILE = "manifest.json"  # size and sha256 of data.pt: damage is refused, not read

Policy = Callable[[TensorDictBase], TensorDictBase]


class _Noisy:
    """``policy`` (or uniform random actions when None) plus clipped Gaussian noise."""

    def __init__(
        self, env: EnvBase, policy: Policy | None, noise: float, generator: torch.Generator
    ) -> None:
        spec = env.action_spec
        self.low, self.high = spec.space.low, spec.space.high
        self.policy, self.noise, self.generator = policy, noise, generator

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        if self.policy is None:
            u = torch.rand(self.low.shape, generator=self.generator).to(self.low.device)
            action = self.low + (self.high - self.low) * u
        else:
            with torch.no_grad():
                action = self.policy(td).get(keys.ACTION)
        if self.noise > 0:
            eps = torch.randn(action.shape, generator=self.generator).to(action.device)
            action = action + self.noise * eps
        td.set(keys.ACTION, torch.maximum(torch.minimum(action, self.high), self.low))
        return td


def collect_mixture(
    env: EnvBase,
    expert: Policy,
    tasks: Sequence[TensorDictBase],
    *,
    episodes_per_task: int,
    max_steps: int,
    expert_share: float = 0.8,
    action_noise: float = 0.1,
    expert_noise: float = 0.0,
    random_policy: Policy | None = None,
    seed: int = 0,
    progress: bool = True,
) -> TensorDict:
    """Collects transitions from an expert / random mixture, task by task.

    For each task, ``round(expert_share * episodes_per_task)`` episodes are run by
    ``expert`` and the rest by the random policy (uniform actions over the action
    spec, or ``random_policy``) with Gaussian ``action_noise`` added and clipped
    to the spec. With fixed-length episodes (no termination) the share of
    expert *transitions* is exactly the share of expert episodes.

    Each task is a reset tensordict: ``env.reset(task.clone(), set_state=True)``
    must start an episode of that task (``TensorDict(goal=g)`` for the
    multi-goal reacher, ``TensorDict(task_id=...)`` for Meta-World).

    Args:
        env: a TorchRL env with batch size ``[]`` whose reset honours ``set_state=True``.
        expert: a policy writing ``"action"`` (e.g. ``ReacherExpert()``).
        tasks: one reset tensordict per task.

    Keyword Args:
        episodes_per_task: episodes per task (expert and random together).
        max_steps: steps per episode (the episode also ends when the env says done).
        expert_share: fraction of episodes run by the expert, in ``[0, 1]``.
        action_noise: std of the Gaussian noise on the random part's actions.
        expert_noise: std of the Gaussian noise on the expert's actions.
        random_policy: policy of the random part; uniform random actions when None.
        seed: seeds the env and the action noise.
        progress: show a tqdm progress bar over episodes.

    Returns:
        A flat ``[N]`` TensorDict with the :data:`TRANSITION_KEYS` the env provides,
        plus ``"task_index"`` (index into ``tasks``), ``"episode"`` (a running
        episode number) and ``"expert"`` (True on expert transitions).

    Raises:
        ValueError: ``expert_share`` outside ``[0, 1]``, no tasks, or no episodes.

    Examples:
        >>> from acsf_torchrl.envs import REACHER_TRAIN_GOALS, ReacherExpert, make_multigoal_reacher
        >>> env = make_multigoal_reacher("train", seed=0)
        >>> tasks = [TensorDict(goal=g) for g in REACHER_TRAIN_GOALS[:2]]
        >>> data = collect_mixture(env, ReacherExpert(), tasks, episodes_per_task=4,
        ...                        max_steps=10, expert_share=0.75, progress=False)
        >>> data.batch_size, data["expert"].float().mean().item()
        (torch.Size([80]), 0.75)
        >>> torch.equal(data["goal"][data["task_index"] == 1][0], REACHER_TRAIN_GOALS[1])
        True
        >>> collect_mixture(env, ReacherExpert(), tasks, episodes_per_task=4, max_steps=10,
        ...                 expert_share=1.5)
        Traceback (most recent call last):
        ...
        ValueError: expert_share must be in [0, 1], got 1.5.
    """
    if not 0.0 <= expert_share <= 1.0:
        raise ValueError(f"expert_share must be in [0, 1], got {expert_share}.")
    if len(tasks) == 0:
        raise ValueError("tasks is empty: pass one reset tensordict per task.")
    if episodes_per_task < 1 or max_steps < 1:
        raise ValueError(
            f"episodes_per_task and max_steps must be >= 1, got {episodes_per_task} and {max_steps}."
        )
    generator = torch.Generator().manual_seed(seed)
    env.set_seed(seed)
    policies = {
        True: _Noisy(env, expert, expert_noise, generator),
        False: _Noisy(env, random_policy, action_noise, generator),
    }
    n_expert = round(expert_share * episodes_per_task)
    chunks, episode = [], 0
    bar = tqdm(total=len(tasks) * episodes_per_task, desc="collect", disable=not progress)
    for task_index, task in enumerate(tasks):
        for k in range(episodes_per_task):
            is_expert = k < n_expert
            start = env.reset(task.clone().to(env.device), set_state=True)
            rollout = env.rollout(
                max_steps, policies[is_expert], tensordict=start, auto_reset=False
            )
            steps = rollout.select(*TRANSITION_KEYS, strict=False).cpu()
            steps.set(keys.TASK_INDEX, torch.full(steps.batch_size, task_index))
            steps.set(keys.EPISODE, torch.full(steps.batch_size, episode))
            steps.set(keys.EXPERT, torch.full(steps.batch_size, is_expert))
            chunks.append(steps)
            episode += 1
            bar.update(1)
    bar.close()
    return torch.cat(chunks, 0)


def cat_datasets(datasets: Sequence[TensorDictBase]) -> TensorDict:
    """Concatenates datasets, renumbering ``"task_index"`` and ``"episode"`` to stay unique.

    Examples:
        >>> a = TensorDict(task_index=torch.tensor([0, 1]), episode=torch.tensor([0, 1]), batch_size=[2])
        >>> cat_datasets([a, a])["task_index"]
        tensor([0, 1, 2, 3])
    """
    if len(datasets) == 0:
        raise ValueError("cat_datasets needs at least one dataset.")
    out, task_offset, episode_offset = [], 0, 0
    for data in datasets:
        data = data.clone()
        data.set(keys.TASK_INDEX, data.get(keys.TASK_INDEX) + task_offset)
        data.set(keys.EPISODE, data.get(keys.EPISODE) + episode_offset)
        task_offset = int(data.get(keys.TASK_INDEX).max()) + 1
        episode_offset = int(data.get(keys.EPISODE).max()) + 1
        out.append(data)
    return torch.cat(out, 0)


def split_episodes(
    data: TensorDictBase, *, holdout_fraction: float, seed: int = 0
) -> tuple[TensorDictBase, TensorDictBase]:
    """Splits a dataset by whole episodes into ``(kept, held_out)``, per task.

    Transitions of one episode are strongly correlated, so a held-out set must
    hold whole episodes. Each task keeps at least one episode on each side when
    it has two or more.

    Examples:
        >>> data = TensorDict(task_index=torch.zeros(8, dtype=torch.long),
        ...                   episode=torch.arange(8) // 2, batch_size=[8])
        >>> kept, held = split_episodes(data, holdout_fraction=0.25)
        >>> kept.batch_size, held.batch_size, bool(set(held["episode"].tolist()) & set(kept["episode"].tolist()))
        (torch.Size([6]), torch.Size([2]), False)
    """
    if not 0.0 < holdout_fraction < 1.0:
        raise ValueError(f"holdout_fraction must be in (0, 1), got {holdout_fraction}.")
    generator = torch.Generator().manual_seed(seed)
    task, episode = data.get(keys.TASK_INDEX), data.get(keys.EPISODE)
    held_episodes = []
    for t in task.unique():
        eps = episode[task == t].unique()
        n_held = min(max(1, round(holdout_fraction * len(eps))), len(eps) - 1)
        held_episodes.append(eps[torch.randperm(len(eps), generator=generator)[:n_held]])
    held = torch.isin(episode, torch.cat(held_episodes))
    return data[~held], data[held]


def save_dataset(
    data: TensorDictBase, path: str | os.PathLike, *, metadata: dict[str, Any] | None = None
) -> Path:
    """Saves a dataset in the folder ``path``: ``data.pt`` (tensors only), its manifest, metadata.

    ``metadata`` (JSON-serialisable: how the data was collected) is written beside it.
    The format loads without unpickling (:func:`~acsf_torchrl.checkpoint.save_tensordict`);
    ``manifest.json`` records the size and sha256 of ``data.pt``, checked by :func:`load_dataset`.

    Examples:
        >>> import tempfile
        >>> folder = Path(tempfile.mkdtemp()) / "data"
        >>> data = TensorDict(task_index=torch.arange(3), episode=torch.arange(3), batch_size=[3])
        >>> _ = save_dataset(data, folder, metadata={"expert_share": 0.8})
        >>> loaded, meta = load_dataset(folder)
        >>> torch.equal(loaded["task_index"], data["task_index"]), meta
        (True, {'expert_share': 0.8})
        >>> save_dataset(data[:0], folder)
        Traceback (most recent call last):
        ...
        ValueError: refusing to save an empty dataset (0 transitions).
    """
    if data.batch_dims == 0 or data.batch_size.numel() == 0:
        raise ValueError("refusing to save an empty dataset (0 transitions).")
    path = Path(path)
    save_tensordict(data, path / _DATA_FILE)
    manifest = {"files": {_DATA_FILE: _file_record(path / _DATA_FILE)}}
    (path / _MANIFEST_FILE).write_text(json.dumps(manifest, indent=1))
    (path / _META_FILE).write_text(json.dumps(metadata or {}, indent=1))
    return path


def _file_record(path: Path) -> dict[str, Any]:
    return {"bytes": path.stat().st_size, "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}


def _verify_data_file(path: Path) -> None:
    """Checks ``data.pt`` against the manifest; a dataset saved without one is read with a warning."""
    manifest_path = path / _MANIFEST_FILE
    if not manifest_path.is_file():
        warnings.warn(
            f"{path} has no {_MANIFEST_FILE}: {_DATA_FILE} read unverified.", stacklevel=3
        )
        return
    try:
        expected = json.loads(manifest_path.read_text())["files"][_DATA_FILE]
    except (ValueError, KeyError, TypeError) as err:
        raise CheckpointError(f"{manifest_path} is damaged: {err!r}") from err
    found = _file_record(path / _DATA_FILE)
    if found["bytes"] != expected["bytes"]:
        raise CheckpointError(
            f"{path / _DATA_FILE} is damaged: {found['bytes']} bytes, "
            f"but {expected['bytes']} were written."
        )
    if found["sha256"] != expected["sha256"]:
        raise CheckpointError(
            f"{path / _DATA_FILE} is damaged: its sha256 differs from the one recorded when it "
            "was written."
        )


def load_dataset(path: str | os.PathLike) -> tuple[TensorDict, dict[str, Any]]:
    """Loads what :func:`save_dataset` wrote, into memory, with its metadata.

    Raises:
        FileNotFoundError: ``path`` holds no saved dataset.
        ValueError: the dataset is empty, or damaged (``CheckpointError``: ``data.pt``
            changed since it was written, or a non-tensor entry in the older memmap format,
            which is refused, never unpickled).

    Examples:
        >>> load_dataset("/nonexistent/data")
        Traceback (most recent call last):
        ...
        FileNotFoundError: no dataset at /nonexistent/data (expected a folder written by save_dataset).
    """
    path = Path(path)
    if not (path / _META_FILE).is_file():
        raise FileNotFoundError(
            f"no dataset at {path} (expected a folder written by save_dataset)."
        )
    if (path / _DATA_FILE).is_file():
        _verify_data_file(path)
        data = load_tensordict(path / _DATA_FILE)
    else:  # the older TensorDict memmap format: its plain tensors only, nothing unpickled
        data = read_memmap_tensors(path)
    if data.batch_dims == 0 or data.batch_size.numel() == 0:
        raise ValueError(f"the dataset at {path} is empty (0 transitions).")
    meta_file = path / _META_FILE
    metadata = json.loads(meta_file.read_text()) if meta_file.is_file() else {}
    return data, metadata
