"""phi and w for a recipe run: pretrained (eq. 11) by ``recipes/pretrain_features.py``, loaded, scaled."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import ConfigKeyError
from tensordict import TensorDict
from tensordict.nn import TensorDictModule

from acsf_torchrl.modules import FeatureStandardizer, ResidualFeatures, ResidualTaskWeights
from acsf_torchrl.objectives import load_decomposition
from acsf_torchrl.training.agent import TaskSetup
from acsf_torchrl.training.collection import on_device
from acsf_torchrl.training.run_state import load_state

__all__ = [
    "AUTO_WEIGHT_L1",
    "FEATURE_SCALINGS",
    "feature_scaler",
    "load_features",
    "online_features",
    "pretrain_features",
    "residual_features",
    "weight_l1_for",
]


def pretrain_features(
    out: Path,
    *,
    script: Path,
    env_name: str,
    feature_dim: int,
    seed: int,
    overrides: Mapping[str, Any],
) -> Path:
    """Runs the pretraining recipe ``script`` (joint decomposition, eq. 11) into ``out``.

    For ``features=learned`` without a ``features_checkpoint``: phi and w are pretrained
    in the same run, on the expert / random mixture, then frozen for RL. A checkpoint
    already at ``out`` (a resumed run) is reused.

    ``script`` is ``recipes/pretrain_features.py`` (the RL recipe passes it: recipes never
    import each other). Its YAML beside it, with the run's seed and sizes and ``overrides``
    merged in, is written to ``<out stem>_config.yaml`` and run in a fresh interpreter, as
    ``python <script> --config-dir ... --config-name ...`` would be. An override that is no
    field of that YAML raises a ``ValueError`` before anything runs.
    """
    out = Path(out).resolve()
    if out.is_file():
        return out
    script = Path(script)
    cfg = OmegaConf.load(script.with_suffix(".yaml"))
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
            f"pretrain override {err.full_key!r} is not a field of {script.with_suffix('.yaml').name}."
        ) from err
    out.parent.mkdir(parents=True, exist_ok=True)
    record = out.with_name(f"{out.stem}_config.yaml")
    record.write_text(OmegaConf.to_yaml(cfg))
    command = [
        sys.executable,
        str(script),
        f"--config-dir={record.parent}",
        f"--config-name={record.stem}",
        f"hydra.run.dir={out.parent}",
        "hydra.output_subdir=null",
        "hydra.job.chdir=false",
    ]
    subprocess.run(command, check=True, env={**os.environ})
    if not out.is_file():
        raise FileNotFoundError(f"{script.name} finished without writing {out}.")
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


def residual_features(
    cfg: DictConfig, phi: TensorDictModule, w: TensorDictModule, dim: int
) -> tuple[TensorDictModule, TensorDictModule, int]:
    """``(phi, w, D)`` as the run uses them: with ``features_residual`` the reward's residual
    ``r - phi . w(g)`` is appended as feature ``D + 1`` with weight 1
    (:class:`~acsf_torchrl.modules.ResidualFeatures`), so ``phi . w`` is the reward exactly."""
    if not cfg.get("features_residual", False):
        return phi, w, dim
    return ResidualFeatures(phi, w), ResidualTaskWeights(w), dim + 1


def online_features(
    cfg: DictConfig, phi: TensorDictModule | None
) -> tuple[TensorDictModule | None, TensorDictModule | None]:
    """``(phi, online_phi)`` as :class:`TaskSetup` takes them: with ``features_online`` the
    learned phi is not attached at collection time but regressed on the replay's rewards at
    every update (``w`` stays fixed: the loop's Figure 2 regression), from its pretrained
    weights; otherwise ``(phi, None)``."""
    if not cfg.get("features_online", False):
        return phi, None
    return None, phi.requires_grad_(True)  # validate_config: only for features=learned


FEATURE_SCALINGS = ("standardize", "drop_constant", "none")
# feature_scaling.weight_l1=auto on eq. 8's raw features: Q's reward part then moves under Adam
# about as fast as SAC's Q (docs/results/learning.md, "The default's early held-out gap")
AUTO_WEIGHT_L1 = 0.2


def _trains_phi_or_w(setup: TaskSetup) -> bool:
    return setup.phi is None or setup.task_weights is None or bool(setup.train_task_weights)


def weight_l1_for(
    setting: float | str | None, setup: TaskSetup, *, agent: str, method: str, psi_head: str
) -> float | None:
    """What ``feature_scaling.weight_l1`` gives this run (None: no rescaling).

    ``"auto"`` is :data:`AUTO_WEIGHT_L1` where the rescaling was measured and is exact: ACSF
    with ``method="none"``, phi and w both fixed, the train goals known and a ``"plain"`` psi
    head (the others read the loss's ``w`` in closed form); else None. A number is kept as it
    is for ACSF (:func:`feature_scaler` refuses it where it cannot hold); SAC has no features.

    Example:
        >>> from types import SimpleNamespace
        >>> fixed = SimpleNamespace(phi=object(), task_weights=object(),
        ...                         train_task_weights=False, train_goals=object())
        >>> options = {"method": "none", "psi_head": "plain"}
        >>> weight_l1_for("auto", fixed, agent="acsf", **options)
        0.2
        >>> weight_l1_for("auto", fixed, agent="sac", **options) is None
        True
        >>> fixed.train_task_weights = True  # w regressed: no rescaling
        >>> weight_l1_for("auto", fixed, agent="acsf", **options) is None
        True
    """
    if agent != "acsf":
        return None
    if setting != "auto":
        return setting
    exact = not _trains_phi_or_w(setup) and setup.train_goals is not None
    return AUTO_WEIGHT_L1 if exact and method == "none" and psi_head == "plain" else None


def feature_scaler(
    method: str,
    setup: TaskSetup,
    *,
    frames: int,
    seed: int,
    checkpoint: Path | None,
    weight_l1: float | None = None,
) -> FeatureStandardizer | None:
    """The run's :class:`FeatureStandardizer` (``feature_scaling.method``), or None for ``"none"``.

    ``"standardize"``: every feature standardised, constant ones dropped; ``"drop_constant"``:
    only the constant features dropped, the others raw (the recipe's default, so it also means
    raw features, None, in a run that trains phi or w: no feature of theirs is known constant).
    ``weight_l1``: then every kept feature multiplied by one factor (``w`` divided by it) so
    that the train goals' mean ``||w'(g)||_1`` is ``weight_l1``
    (:meth:`FeatureStandardizer.rescaled`); with ``"none"`` the raw features, constant ones
    kept, rescaled alike.

    A resumed run reads the statistics it was calibrated with from ``checkpoint``; a new one
    (or a checkpoint without them) calibrates them on ``frames`` random transitions of a fresh
    training env (the global RNG untouched). Standardising and rescaling need phi and w both
    fixed: Figure 2's regressed variants and ``features_online`` train one of them.
    """
    if method not in FEATURE_SCALINGS:
        raise ValueError(
            f"unknown feature_scaling.method {method!r}: expected one of {FEATURE_SCALINGS}."
        )
    trained = _trains_phi_or_w(setup)
    if weight_l1 is None and (method == "none" or (method == "drop_constant" and trained)):
        return None
    if trained:
        what = "standardize" if weight_l1 is None else f"{method} with weight_l1={weight_l1}"
        raise ValueError(
            f"feature_scaling.method={what} needs fixed phi and w; this run trains one of them "
            "(Figure 2's regressed variants, features_online): set feature_scaling.method=none"
            " and feature_scaling.weight_l1=null."
        )
    if weight_l1 is not None and setup.train_goals is None:
        raise ValueError("feature_scaling.weight_l1 needs the task setup's train_goals.")
    saved = None if checkpoint is None else load_state(checkpoint).get("feature_scaler")
    if saved is not None:
        return FeatureStandardizer.from_state_dict(saved)
    # a checkpoint written without scaling is calibrated anew here, and refused by the run's
    # check of its sizes (feature_scaling), which names the setting it was written with
    if method == "none":
        scaler = FeatureStandardizer.identity(setup.feature_dim)
    else:
        env = setup.make_train_env()  # phi runs on its transitions, on its device (CPU)
        scaler = FeatureStandardizer.calibrate(
            env,
            on_device(setup.phi, env.device),
            frames=frames,
            seed=seed,
            standardize=method == "standardize",
        )
    if weight_l1 is None:
        return scaler
    w = setup.task_weights
    goals = TensorDict({w.in_keys[0]: setup.train_goals.cpu()}, [len(setup.train_goals)])
    with torch.no_grad():
        weights = on_device(w, torch.device("cpu"))(goals).get(w.out_keys[0])
    mean_l1 = scaler.standardize_weights(weights).abs().sum(-1).mean()
    return scaler.rescaled(float(mean_l1) / weight_l1)
