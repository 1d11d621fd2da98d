"""What a run writes besides checkpoints: TorchRL's logger, ``eval.csv``, learning curves.

:func:`cut_records` keeps the records of a resumed run free of repeated frames.
"""

from __future__ import annotations

import csv
import importlib.util
import os
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf
from torchrl.record.loggers import Logger, get_logger
from torchrl.record.loggers.wandb import WandbLogger

__all__ = [
    "append_csv",
    "cut_records",
    "log_metrics",
    "logger_state",
    "make_logger",
    "plot_learning_curves",
    "read_csv",
]


def make_logger(
    backend: str | None,
    run_dir: Path,
    *,
    exp_name: str,
    config: Mapping[str, Any],
    wandb: Mapping[str, Any],
    state: Mapping[str, Any] | None = None,
) -> Logger | None:
    """TorchRL's logger for ``backend``; wandb runs offline unless ``WANDB_MODE`` says otherwise.

    A ``wandb`` backend without wandb installed falls back on the CSV logger, with a warning.
    ``state`` (:func:`logger_state` of the run being resumed) continues that run's wandb run
    (TorchRL's ``get_logger(state_dict=...)``: the same run id, ``resume="must"``) instead
    of starting another; the logs stay in ``run_dir`` even if the run was moved.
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
    if state is not None and state.get("backend") != backend:
        state = None  # another backend (or none) before: nothing of it to continue
    logger = get_logger(
        backend,
        logger_name=str(run_dir / "logs"),
        experiment_name=exp_name,
        state_dict=None if state is None else {**state["logger"], "log_dir": str(run_dir / "logs")},
        wandb_kwargs=wandb_kwargs,
    )
    logger.log_hparams(dict(config))
    return logger


def run_logger(
    cfg: DictConfig, run_dir: Path, agent: str, *, state: Mapping[str, Any] | None = None
) -> Logger | None:
    """:func:`make_logger` from a recipe config's ``logger`` group: the run
    ``<logger.exp_name>_<agent>``, with the whole resolved config as its hyperparameters."""
    return make_logger(
        cfg.logger.backend,
        run_dir,
        exp_name=f"{cfg.logger.exp_name}_{agent}",
        config=OmegaConf.to_container(cfg, resolve=True),
        wandb=cfg.logger,
        state=state,
    )


def logger_state(logger: Logger | None) -> dict[str, Any] | None:
    """What a checkpoint keeps of a wandb logger to continue its run (None for the others).

    CSV records are cut back to the checkpoint by :func:`cut_records` instead; TorchRL's CSV
    logger state would hold every scalar logged so far.
    """
    if not isinstance(logger, WandbLogger):
        return None
    return {"backend": "wandb", "logger": logger.state_dict()}


def log_metrics(logger: Logger | None, metrics: Mapping[str, float], step: int) -> None:
    """Logs each of ``metrics`` as a scalar at ``step`` (nothing without a logger)."""
    if logger is None:
        return
    for name, value in metrics.items():
        logger.log_scalar(name, float(value), step=step)


def append_csv(path: Path, row: Mapping[str, Any]) -> None:
    """Appends ``row`` to the CSV file ``path``, with the header first when the file is new.

    Examples:
        >>> import tempfile
        >>> path = Path(tempfile.mkdtemp()) / "eval.csv"
        >>> append_csv(path, {"frames": 0, "return": -1.5})
        >>> append_csv(path, {"frames": 10, "return": -0.5})
        >>> read_csv(path)
        [{'frames': '0', 'return': '-1.5'}, {'frames': '10', 'return': '-0.5'}]
    """
    new = not path.exists()
    with path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(row))
        if new:
            writer.writeheader()
        writer.writerow(row)


def read_csv(path: Path) -> list[dict[str, str]]:
    """The rows of the CSV file ``path`` as dicts of strings (see :func:`append_csv`)."""
    with path.open() as f:
        return list(csv.DictReader(f))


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
    would have two rows. wandb and tensorboard records cannot be cut this way: a resumed wandb
    run continues its run id (:func:`make_logger`'s ``state``), where wandb keeps the first
    value logged at a step (online) and an exact resume logs the same values again; an
    offline run writes one folder per segment, all of that id;
    tensorboard's event files keep both (untested here: no tensorboard installed).
    """
    last_frame = -1 if frames is None else frames
    if (out / "eval.csv").is_file():
        _cut_csv(out / "eval.csv", last_frame, header=True)
    for path in (out / "logs").glob("*/scalars/**/*.csv"):
        _cut_csv(path, last_frame, header=False)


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
