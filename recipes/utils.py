"""Helpers shared by the RL recipes: agent and loss factories, logging, evaluation, checkpoints, plots.

The library never sees the config object: these helpers turn config fields into
constructor calls; the recipes keep the training loop visible.
"""

from __future__ import annotations

import csv
import dataclasses
import importlib.util
import math
import os
import warnings
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import torch
from omegaconf import OmegaConf
from omegaconf.errors import ConfigKeyError
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives import LossModule, SACLoss
from torchrl.record.loggers import Logger, get_logger

from acsf_torchrl import keys
from acsf_torchrl.modules import FeatureStandardizer, SuccessorFeatureNet, make_actor
from acsf_torchrl.objectives import SFSACLoss, load_decomposition
from acsf_torchrl.utils import (
    find_run_checkpoint,
    get_rng_state,
    load_run_checkpoint,
    save_run_checkpoint,
    set_rng_state,
)

AGENTS = ("acsf", "sac")
# names `network.activation` accepts (TorchRL's SAC recipe: relu)
ACTIVATIONS = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh, "elu": torch.nn.ELU}


@dataclasses.dataclass
class TaskSetup:
    """What a recipe's environment family gives the shared training loop.

    Attributes:
        observation_dim, goal_dim, feature_dim: input sizes and ``D``.
        make_train_env: builds the training env (without feature transform: the loop adds it).
        evaluate: ``actor -> {split: {metric: value}}``, deterministic.
        phi: features attached at every step (None: ``online_phi`` computes them at update time).
        task_weights: ``w`` for the loss (None: read ``"task_weights"`` from the batch).
        train_task_weights: whether the loss trains ``w`` (Figure 2: phi fixed, w regressed).
        online_phi: a phi trained by reward regression during RL (Figure 2: w fixed, phi regressed).
        train_goals: the goals training samples from, for goal relabelling (None: not offered).
    """

    observation_dim: int
    goal_dim: int
    feature_dim: int
    make_train_env: Callable[[], EnvBase]
    evaluate: Callable[[TensorDictModule], dict[str, dict[str, float]]]
    phi: TensorDictModule | None
    task_weights: TensorDictModule | None
    train_task_weights: bool = False
    online_phi: TensorDictModule | None = None
    train_goals: torch.Tensor | None = None


# ---------------------------------------------------------------- config checks
def _integer(low: int) -> Callable[[Any], bool]:
    return lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= low


def _number(low: float, high: float, *, low_open: bool = False, high_open: bool = False):
    def ok(v: Any) -> bool:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            return False
        return (v > low if low_open else v >= low) and (v < high if high_open else v <= high)

    return ok


def _optional(ok: Callable[[Any], bool]) -> Callable[[Any], bool]:
    return lambda v: v is None or ok(v)


def _plain_name(v: Any) -> bool:
    return isinstance(v, str) and Path(v).name == v and v not in ("", ".", "..") and "\\" not in v


@dataclasses.dataclass(frozen=True)
class ConfigRule:
    """One check of a config field: its dotted ``name``, what is ``expected``, and the test."""

    name: str
    expected: str
    ok: Callable[[Any], bool]


# the values a training run accepts; validate_config names the first one that breaks
TRAIN_CONFIG_RULES = (
    ConfigRule("seed", "an integer >= 0", _integer(0)),
    ConfigRule("collector.total_frames", "an integer >= 1", _integer(1)),
    ConfigRule("collector.frames_per_batch", "an integer >= 1", _integer(1)),
    ConfigRule("collector.init_random_frames", "an integer >= 0", _integer(0)),
    ConfigRule("eval.every_frames", "an integer >= 1", _integer(1)),
    ConfigRule("checkpoint.every_frames", "an integer >= 1", _integer(1)),
    ConfigRule("replay_buffer.size", "an integer >= 1", _integer(1)),
    ConfigRule("replay_buffer.relabel_goals", "a fraction in [0, 1]", _number(0, 1)),
    ConfigRule("optim.batch_size", "an integer >= 1", _integer(1)),
    ConfigRule("optim.lr", "a finite number > 0", _number(0, math.inf, low_open=True)),
    ConfigRule("optim.gamma", "a discount in [0, 1)", _number(0, 1, high_open=True)),
    ConfigRule("optim.tau", "a soft-update rate in (0, 1]", _number(0, 1, low_open=True)),
    ConfigRule("optim.utd_ratio", "a number > 0", _number(0, math.inf, low_open=True)),
    ConfigRule("optim.actor_every", "an integer >= 1", _integer(1)),
    ConfigRule("optim.target_every", "an integer >= 1", _integer(1)),
    ConfigRule(
        "optim.max_grad_norm",
        "null or a number > 0",
        _optional(_number(0, math.inf, low_open=True)),
    ),
    ConfigRule("loss.alpha_init", "a number > 0", _number(0, math.inf, low_open=True)),
    ConfigRule("env.max_episode_steps", "an integer >= 1", _integer(1)),
    ConfigRule("env.frame_skip", "an integer >= 1", _integer(1)),
    ConfigRule("env.num_envs", "null or an integer >= 1", _optional(_integer(1))),
    ConfigRule("feature_scaling.frames", "an integer >= 1", _integer(1)),
    ConfigRule("logger.exp_name", "a plain name (no path: logs stay in run_dir)", _plain_name),
)
_ABSENT = object()


def validate_config(cfg: Any, rules: Iterable[ConfigRule] = TRAIN_CONFIG_RULES) -> None:
    """Raises a ``ValueError`` naming the setting, its value and what was expected.

    The one place a recipe's config values are checked before anything runs; fields a
    config does not have (another recipe's) are skipped.
    """
    for rule in rules:
        value = OmegaConf.select(cfg, rule.name, default=_ABSENT)
        if value is not _ABSENT and not rule.ok(value):
            raise ValueError(f"{rule.name}={value!r}: expected {rule.expected}.")
    batch, size = (OmegaConf.select(cfg, n) for n in ("optim.batch_size", "replay_buffer.size"))
    if batch is not None and size is not None and batch > size:
        raise ValueError(
            f"optim.batch_size={batch} is larger than replay_buffer.size={size}: "
            "expected a batch that the buffer can hold."
        )


def pretrain_features(
    out: Path, *, env_name: str, feature_dim: int, seed: int, overrides: Mapping[str, Any]
) -> Path:
    """Runs ``recipes/pretrain_features.py`` (joint decomposition, eq. 11) into ``out``.

    For ``features=learned`` without a ``features_checkpoint``: phi and w are pretrained
    in the same run, on the expert / random mixture, then frozen for RL. A checkpoint
    already at ``out`` (a resumed run) is reused.
    """
    if out.is_file():
        return out
    import pretrain_features as pretrain  # recipes/pretrain_features.py

    cfg = OmegaConf.load(Path(__file__).with_name("pretrain_features.yaml"))
    cfg.merge_with(
        {
            "seed": seed,
            "method": "joint",
            "checkpoint": str(out),
            "threads": torch.get_num_threads(),
            "env": {"name": env_name},
            "model": {"feature_dim": feature_dim},
            "data": {"progress": False},
        }
    )
    OmegaConf.set_struct(cfg, True)  # a typo under +pretrain. is refused, not merged
    try:
        cfg.merge_with(dict(overrides))
    except ConfigKeyError as err:
        raise ValueError(
            f"pretrain override {err.full_key!r} is not a field of pretrain_features.yaml."
        ) from err
    pretrain.run(cfg)
    return out


def load_features(
    path: str | os.PathLike | None, feature_dim: int, device: torch.device
) -> tuple[TensorDictModule, TensorDictModule, int]:
    """Frozen phi and w from a ``recipes/pretrain_features.py`` checkpoint (``features=learned``)."""
    if path is None:
        raise ValueError(
            "features=learned needs features_checkpoint=<file written by pretrain_features.py>."
        )
    phi, w, _ = load_decomposition(path, feature_dim=feature_dim, device=device)
    if w is None:
        raise ValueError(f"{path} has no w(g) network (a stage-wise checkpoint?): ACSF needs one.")
    return phi.requires_grad_(False), w.requires_grad_(False), feature_dim


FEATURE_SCALINGS = ("standardize", "drop_constant", "none")


def feature_scaler(
    method: str,
    setup: TaskSetup,
    *,
    frames: int,
    seed: int,
    checkpoint: Path | None,
) -> FeatureStandardizer | None:
    """The run's :class:`FeatureStandardizer` (``feature_scaling.method``), or None for ``"none"``.

    ``"standardize"``: every feature standardised, constant ones dropped; ``"drop_constant"``:
    only the constant features dropped, the others raw.

    A resumed run reads the statistics it was calibrated with from ``checkpoint``; a new one
    calibrates them on ``frames`` random transitions of a fresh training env (the global RNG
    untouched). Needs phi and w both fixed: Figure 2's regressed variants train one of them.
    """
    if method not in FEATURE_SCALINGS:
        raise ValueError(
            f"unknown feature_scaling.method {method!r}: expected one of {FEATURE_SCALINGS}."
        )
    if method == "none":
        return None
    if setup.phi is None or setup.task_weights is None or setup.train_task_weights:
        raise ValueError(
            "feature_scaling.method=standardize needs fixed phi and w; this run trains one of "
            "them (Figure 2's regressed variants): set feature_scaling.method=none."
        )
    if checkpoint is not None:
        saved = load_state(checkpoint).get("feature_scaler")
        if saved is None:
            raise ValueError(
                f"{checkpoint} was written without feature scaling: resume with feature_scaling.method=none."
            )
        return FeatureStandardizer.from_state_dict(saved)
    return FeatureStandardizer.calibrate(
        setup.make_train_env(), setup.phi, frames=frames, seed=seed
    )


def crossed(frames: int, new_frames: int, every: int) -> bool:
    """Whether the last ``new_frames`` frames crossed a multiple of ``every``."""
    return frames // every > (frames - new_frames) // every


def get_device(name: str | None) -> torch.device:
    if name in (None, "", "auto"):
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    device = torch.device(name)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device={name!r} was asked for but CUDA is not available here.")
    return device


# ---------------------------------------------------------------- agent and loss
def make_agent_and_loss(
    agent: str,
    *,
    observation_dim: int,
    goal_dim: int,
    action_spec: Any,
    feature_dim: int,
    task_weights: TensorDictModule | None,
    train_task_weights: bool,
    num_cells: list[int],
    twin_rule: str,
    entropy_in: str,
    alpha_init: float,
    gamma: float,
    device: torch.device,
    activation: str = "relu",
    critic_activation: str | None = None,
    psi_loss: str = "per_feature",
    layer_norm: bool = False,
) -> tuple[TensorDictModule, LossModule, tuple[str, ...]]:
    """Actor and loss for ``agent``: SF-SAC on the features, or SAC on the true reward.

    Both use the same actor and critic sizes, activations (``critic_activation``, default
    ``activation``, is the critic's: psi or Q) and ``layer_norm`` (the critic's hidden layers,
    psi or Q), so ACSF and SAC compare on equal terms.
    Returns the actor, the loss module and the names of the critic losses.
    """
    if agent not in AGENTS:
        raise ValueError(f"unknown agent {agent!r}: expected one of {AGENTS}.")
    act_cls = activation_class(activation)
    critic_cls = activation_class(critic_activation or activation)
    action_dim = action_spec.shape[-1]
    actor = make_actor(
        observation_dim, goal_dim, action_spec=action_spec, num_cells=num_cells, activation=act_cls
    )
    if agent == "acsf":
        psi = SuccessorFeatureNet(
            observation_dim,
            action_dim,
            goal_dim,
            feature_dim,
            num_cells=num_cells,
            activation=critic_cls,
            entropy_component=entropy_in == "separate",
            layer_norm=layer_norm,
        )
        loss = SFSACLoss(
            actor,
            psi,
            task_weight_network=task_weights,
            train_task_weights=train_task_weights,
            twin_rule=twin_rule,
            entropy_in=entropy_in,
            psi_loss=psi_loss,
            alpha_init=alpha_init,
        )
        critic_losses = ("loss_psi",) + (("loss_task_weights",) if train_task_weights else ())
    else:
        # psi's own MLP with one output: the same activation (MLP's default Tanh is not psi's)
        # and the same layer norm
        critic = SuccessorFeatureNet(
            observation_dim,
            action_dim,
            goal_dim,
            1,
            num_cells=num_cells,
            activation=critic_cls,
            layer_norm=layer_norm,
        )
        qvalue = TensorDictModule(
            critic.module,
            in_keys=[keys.OBSERVATION, keys.ACTION, keys.GOAL],
            out_keys=["state_action_value"],
        )
        loss = SACLoss(actor, qvalue, num_qvalue_nets=2, loss_function="l2", alpha_init=alpha_init)
        critic_losses = ("loss_qvalue",)
    loss.make_value_estimator(gamma=gamma)
    return actor.to(device), loss.to(device), critic_losses


def activation_class(name: str) -> type[torch.nn.Module]:
    """The ``torch.nn`` activation class ``network.activation`` names."""
    if name not in ACTIVATIONS:
        raise ValueError(f"unknown activation {name!r}: expected one of {tuple(ACTIVATIONS)}.")
    return ACTIVATIONS[name]


def make_replay_buffer(
    size: int, batch_size: int, device: torch.device, *, transform: Any = None
) -> TensorDictReplayBuffer:
    """TorchRL's replay buffer on a ``LazyTensorStorage``; ``transform`` applies to samples."""
    return TensorDictReplayBuffer(
        storage=LazyTensorStorage(size, device=device), batch_size=batch_size, transform=transform
    )


# ---------------------------------------------------------------- training guards
class NonFiniteError(FloatingPointError):
    """A NaN or infinity in a transition, a loss, a gradient or a parameter: the run stops."""


def check_finite(
    named: Iterable[tuple[Any, torch.Tensor | None]], *, what: str, where: str
) -> None:
    """Raises :class:`NonFiniteError` naming the first non-finite tensor of ``named``.

    One device sync for all of them: the check costs a reduction per tensor, not a copy.
    """
    named = [(n, t) for n, t in named if t is not None and t.is_floating_point()]
    if not named:
        return
    finite = torch.stack([t.isfinite().all() for _, t in named])
    if bool(finite.all()):
        return
    bad = [name for (name, _), ok in zip(named, finite.tolist(), strict=True) if not ok]
    more = f" (and {len(bad) - 4} more)" if len(bad) > 4 else ""
    names = ", ".join(repr(name) for name in bad[:4])
    raise NonFiniteError(f"non-finite {what} {names}{more} {where}.")


def check_transitions(data: TensorDictBase, *, frames: int) -> None:
    """Refuses a collected batch with a NaN or infinity before it enters the replay buffer."""
    check_finite(
        data.items(include_nested=True, leaves_only=True),
        what="transition entries",
        where=f"in the batch collected after {frames} frames: it is not added to the replay "
        "buffer and the run stops (the env or the features produced it)",
    )


def check_update(
    losses: Mapping[str, torch.Tensor] | TensorDictBase, module: torch.nn.Module, *, step: int
) -> None:
    """Refuses an update whose ``loss_*`` or gradients are not finite, before ``optimizer.step()``."""
    where = f"at update {step}: stopped before optimizer.step(), the last checkpoint is untouched"
    check_finite(
        ((k, v) for k, v in losses.items() if k.startswith("loss_")), what="losses", where=where
    )
    check_finite(
        ((n, p.grad) for n, p in module.named_parameters()), what="gradients of", where=where
    )


# ---------------------------------------------------------------- logging
def make_logger(
    backend: str | None,
    run_dir: Path,
    *,
    exp_name: str,
    config: Mapping[str, Any],
    wandb: Mapping[str, Any],
) -> Logger | None:
    """TorchRL's logger for ``backend``; wandb runs offline unless ``WANDB_MODE`` says otherwise.

    A ``wandb`` backend without wandb installed falls back on the CSV logger, with a warning.
    """
    if backend == "wandb" and importlib.util.find_spec("wandb") is None:
        warnings.warn("wandb is not installed: logging to CSV instead.", stacklevel=2)
        backend = "csv"
    if not backend:
        return None
    wandb_kwargs = {
        "mode": os.environ.get("WANDB_MODE", wandb.get("mode") or "offline"),
        "project": wandb.get("project"),
        "entity": wandb.get("entity"),
        "group": wandb.get("group"),
        "config": dict(config),
        "dir": str(run_dir),
    }
    logger = get_logger(
        backend,
        logger_name=str(run_dir / "logs"),
        experiment_name=exp_name,
        wandb_kwargs=wandb_kwargs,
    )
    logger.log_hparams(dict(config))
    return logger


def log_metrics(logger: Logger | None, metrics: Mapping[str, float], step: int) -> None:
    if logger is None:
        return
    for name, value in metrics.items():
        logger.log_scalar(name, float(value), step=step)


def append_csv(path: Path, row: Mapping[str, Any]) -> None:
    new = not path.exists()
    with path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(row))
        if new:
            writer.writeheader()
        writer.writerow(row)


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


# ---------------------------------------------------------------- evaluation
@torch.no_grad()
def evaluate_goals(
    env: EnvBase,
    policy: TensorDictModule,
    goals: torch.Tensor | Iterable[TensorDictBase],
    *,
    max_steps: int,
    seed: int,
    success_fn: Callable[[TensorDictBase], torch.Tensor],
    distance_fn: Callable[[TensorDictBase], torch.Tensor] | None = None,
) -> dict[str, float]:
    """One deterministic episode per goal from seeded initial states; mean return, distance, success.

    ``goals`` is a ``[N, g]`` tensor of goals or reset tensordicts (e.g. a Meta-World
    ``task_id``), each passed as ``env.reset(td, set_state=True)``. Reseeding per
    episode makes successive evaluations start from the same states, so a learning
    curve moves with the policy only.
    """
    if isinstance(goals, torch.Tensor):
        goals = [TensorDict({keys.GOAL: goal}) for goal in goals]
    returns, successes, distances = [], [], []
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for i, start in enumerate(goals):
            env.set_seed(seed + i)
            start = env.reset(start.clone().to(env.device), set_state=True)
            rollout = env.rollout(max_steps, policy, auto_reset=False, tensordict=start)
            returns.append(rollout["next", keys.REWARD].sum().item())
            successes.append(float(success_fn(rollout)))
            if distance_fn is not None:
                distances.append(float(distance_fn(rollout)))
    metrics = {
        "return": sum(returns) / len(returns),
        "success": sum(successes) / len(successes),
    }
    if distances:
        metrics["final_distance"] = sum(distances) / len(distances)
    return metrics


# ---------------------------------------------------------------- checkpoints
def save_run(
    ckpt_dir: Path,
    *,
    state: Mapping[str, Any],
    replay_buffer: TensorDictReplayBuffer,
) -> None:
    """Writes a run checkpoint (``acsf_torchrl.utils.save_run_checkpoint``) with the RNG states.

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
    before ``loss.psi_loss`` and ``network.layer_norm`` used eq. 12's loss, no layer norm.
    """
    sizes = dict(state["sizes"])
    sizes.setdefault("activation", "relu")
    sizes.setdefault("critic_activation", "tanh" if sizes["agent"] == "sac" else "relu")
    sizes.setdefault("psi_loss", "per_feature")
    sizes.setdefault("layer_norm", False)
    sizes.setdefault("feature_scaling", "none")
    sizes.setdefault("relabel_goals", 0.0)
    return sizes


def load_agent(
    ckpt_dir: Path,
    *,
    action_spec: Any,
    task_weights: TensorDictModule | None,
    device: torch.device | str = "cpu",
) -> tuple[TensorDictModule, LossModule, dict[str, Any]]:
    """Rebuilds a trained agent (actor and loss with psi or Q) from a recipe checkpoint.

    ``task_weights`` must be the kind of ``w`` the run used (e.g. ``ReacherL2TaskWeights()``
    for hand-crafted features); trained ``w`` parameters are restored from the loss state.
    A run with feature scaling rescales it with the saved statistics (``state["feature_scaler"]``:
    rebuild it with ``FeatureStandardizer.from_state_dict`` for ``phi`` and the value offset).
    """
    found = find_checkpoint(Path(ckpt_dir))
    if found is None:
        raise FileNotFoundError(f"no checkpoint in {ckpt_dir}")
    state = load_state(found)
    sizes = checkpoint_sizes(state)
    agent = sizes.pop("agent")
    for run_only in ("features", "feature_scaling", "relabel_goals"):
        sizes.pop(run_only)
    if state.get("feature_scaler") is not None:
        task_weights = FeatureStandardizer.from_state_dict(state["feature_scaler"]).task_weights(
            task_weights
        )
    actor, loss, _ = make_agent_and_loss(
        agent,
        action_spec=action_spec,
        task_weights=task_weights,
        device=torch.device(device),
        **sizes,
    )
    loss.load_state_dict(state["loss"])
    return actor, loss, state


def config_value(cfg: Any, name: str) -> Any:
    """The plain value of the dotted config field ``name`` (None when the config has none)."""
    value = OmegaConf.select(cfg, name, default=None)
    return OmegaConf.to_container(value) if OmegaConf.is_config(value) else value


def write_run_record(cfg: Any) -> Path:
    """Writes the run's config to ``<run_dir>/.hydra/config.yaml`` once it starts for real.

    Hydra's own copy (``hydra.output_subdir``) is off: it is written before a resume is
    checked, so a refused resume would leave a record of settings that never ran.
    """
    path = Path(cfg.run_dir) / ".hydra" / "config.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(OmegaConf.to_yaml(cfg, resolve=True))
    os.replace(tmp, path)
    return path


def _cut_csv(path: Path, last_frame: int, *, header: bool) -> None:
    """Keeps the rows of ``path`` whose first column (the frame count) is <= ``last_frame``."""
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    head, body = (rows[:1], rows[1:]) if header else ([], rows)
    kept = [row for row in body if row and int(row[0]) <= last_frame]
    if len(kept) == len(body):
        return
    if not kept:  # a new file starts with its header again
        path.unlink()
        return
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="") as f:
        csv.writer(f).writerows(head + kept)
    os.replace(tmp, path)


def cut_records(out: Path, frames: int | None) -> None:
    """Drops the rows of ``out/eval.csv`` and of the CSV logger past ``frames`` (None: all).

    A resumed run repeats what came after its checkpoint: without the cut, those frames
    would have two rows. wandb and tensorboard records cannot be cut this way.
    """
    last_frame = -1 if frames is None else frames
    if (out / "eval.csv").is_file():
        _cut_csv(out / "eval.csv", last_frame, header=True)
    for path in (out / "logs").glob("*/scalars/**/*.csv"):
        _cut_csv(path, last_frame, header=False)


def check_compatible(
    saved: Mapping[str, Any], current: Mapping[str, Any], names: Iterable[str]
) -> None:
    """Raises when a checkpoint was written with other sizes than the current config."""
    for name in names:
        if saved.get(name) != current.get(name):
            raise ValueError(
                f"checkpoint was written with {name}={saved.get(name)!r} but the config has "
                f"{name}={current.get(name)!r}: resume with the same settings or use another run_dir."
            )


# ---------------------------------------------------------------- plots
def plot_learning_curves(run_dir: Path, out: Path, *, metric: str = "success") -> Path | None:
    """One panel per goal split, one line per agent, from every ``<run_dir>/*/eval.csv``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = sorted(run_dir.glob("*/eval.csv"))
    if not runs:
        return None
    splits = sorted({row["split"] for path in runs for row in read_csv(path)})
    fig, axes = plt.subplots(1, len(splits), figsize=(5 * len(splits), 3.5), squeeze=False)
    for ax, split in zip(axes[0], splits, strict=True):
        for path in runs:
            rows = [r for r in read_csv(path) if r["split"] == split]
            ax.plot(
                [int(r["frames"]) for r in rows],
                [float(r[metric]) for r in rows],
                marker="o",
                label=path.parent.name,
            )
        ax.set_title(f"{split} goals")
        ax.set_xlabel("frames")
        ax.set_ylabel(metric)
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out
