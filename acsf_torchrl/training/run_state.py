"""A training run's checkpoint: its state, replay buffer and RNG states, and the agent it rebuilds.

The folder format is :mod:`acsf_torchrl.checkpoint.run`; this module adds what a recipe run
keeps in it (``state["sizes"]``, ``state["rng"]``) and rebuilds a trained agent from it.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
from tensordict.nn import TensorDictModule
from torchrl.data import TensorDictReplayBuffer
from torchrl.objectives import LossModule

from acsf_torchrl.checkpoint import (
    find_run_checkpoint,
    get_rng_state,
    load_run_checkpoint,
    save_run_checkpoint,
    set_rng_state,
)
from acsf_torchrl.modules import FeatureStandardizer
from acsf_torchrl.training.agent import make_agent_and_loss

__all__ = [
    "checkpoint_sizes",
    "find_checkpoint",
    "load_agent",
    "load_run",
    "load_state",
    "save_run",
]


def save_run(
    ckpt_dir: Path,
    *,
    state: Mapping[str, Any],
    replay_buffer: TensorDictReplayBuffer,
) -> None:
    """Writes a run checkpoint (:func:`~acsf_torchrl.checkpoint.save_run_checkpoint`) with the RNG states.

    The previous checkpoint stays as ``checkpoint.old`` until the new one is verified.
    """
    save_run_checkpoint(ckpt_dir, {**state, "rng": get_rng_state()}, replay_buffer=replay_buffer)


# Checkpoints written before manifests are read too (unverified, with a warning, and never
# unpickled): runs of earlier versions can still be resumed and evaluated.
def find_checkpoint(ckpt_dir: Path) -> Path | None:
    """The newest good checkpoint of ``ckpt_dir`` (a damaged newest one is skipped, by name)."""
    return find_run_checkpoint(ckpt_dir, allow_unverified=True)


def load_state(ckpt_dir: Path) -> dict[str, Any]:
    """A checkpoint's state (verified), without its replay buffer."""
    return load_run_checkpoint(ckpt_dir, allow_unverified=True)


def load_run(ckpt_dir: Path, replay_buffer: TensorDictReplayBuffer) -> dict[str, Any]:
    """Verifies a checkpoint, restores the replay buffer and the RNG states; returns the state."""
    state = load_run_checkpoint(ckpt_dir, replay_buffer=replay_buffer, allow_unverified=True)
    set_rng_state(state["rng"])
    return state


def checkpoint_sizes(state: Mapping[str, Any]) -> dict[str, Any]:
    """The agent settings a checkpoint was written with (``state["sizes"]``), complete.

    Checkpoints written before ``network.activation`` existed carry no activations: their
    networks were ReLU but SAC's Q, which had TorchRL ``MLP``'s default Tanh. Those written
    before ``loss.psi_loss`` and ``network.layer_norm`` used eq. 12's loss, no layer norm;
    before ``loss.entropy_loss``, ``"in_q"``; before ``network.goal_offset`` and
    ``network.standardize_inputs``, neither; before ``network.psi_baseline``, none; before
    ``network.psi_head``, the plain head.
    """
    sizes = dict(state["sizes"])
    sizes.setdefault("activation", "relu")
    sizes.setdefault("critic_activation", "tanh" if sizes["agent"] == "sac" else "relu")
    sizes.setdefault("psi_loss", "per_feature")
    sizes.setdefault("entropy_loss", "in_q")
    sizes.setdefault("layer_norm", False)
    sizes.setdefault("goal_offset", None)
    sizes.setdefault("standardize_inputs", False)
    # psi_baseline was a bool for one day: true was the state's baseline
    baseline = sizes.get("psi_baseline", "none")
    sizes["psi_baseline"] = {True: "state", False: "none"}.get(baseline, baseline)
    sizes.setdefault("feature_scaling", "none")
    sizes.setdefault("relabel_goals", 0.0)
    sizes.setdefault("psi_head", "plain")
    return sizes


def load_agent(
    ckpt_dir: Path,
    *,
    action_spec: Any,
    task_weights: TensorDictModule | None,
    phi: TensorDictModule | None = None,
    device: torch.device | str = "cpu",
) -> tuple[TensorDictModule, LossModule, dict[str, Any]]:
    """Rebuilds a trained agent (actor and loss with psi or Q) from a recipe checkpoint.

    ``task_weights`` must be the kind of ``w`` the run used (e.g. ``ReacherL2TaskWeights()``
    for hand-crafted features); trained ``w`` parameters are restored from the loss state.
    A run with feature scaling rescales it with the saved statistics (``state["feature_scaler"]``:
    rebuild it with ``FeatureStandardizer.from_state_dict`` for ``phi`` and the value offset).
    ``phi``, the run's raw features (e.g. ``ReacherL2Features()``), is needed by a run whose
    psi has a baseline (``network.psi_baseline``) and read by no other.
    """
    found = find_checkpoint(Path(ckpt_dir))
    if found is None:
        raise FileNotFoundError(f"no checkpoint in {ckpt_dir}")
    state = load_state(found)
    sizes = checkpoint_sizes(state)
    agent = sizes.pop("agent")
    for run_only in ("features", "feature_scaling", "relabel_goals"):
        sizes.pop(run_only)
    scaler = None
    if state.get("feature_scaler") is not None:
        scaler = FeatureStandardizer.from_state_dict(state["feature_scaler"])
        task_weights = scaler.task_weights(task_weights)
    actor, loss = make_agent_and_loss(
        agent,
        action_spec=action_spec,
        task_weights=task_weights,
        device=torch.device(device),
        phi=phi,
        feature_scaler=scaler,
        **sizes,
    )
    loss.load_state_dict(state["loss"])
    return actor, loss, state
