"""A recipe run's config: the checks of its values, its plain values, its record.

:func:`validate_config` is the one place a training config is checked before anything
runs; :func:`check_compatible` is the resume check against a checkpoint's settings.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from acsf_torchrl.modules.psi_head import PSI_HEADS
from acsf_torchrl.training.agent import BASELINE_FEATURES, PSI_BASELINES, STORAGES
from acsf_torchrl.training.collection import BACKENDS
from acsf_torchrl.training.relabel import RELABEL_SOURCES

__all__ = [
    "TRAIN_CONFIG_RULES",
    "ConfigRule",
    "check_compatible",
    "config_value",
    "validate_config",
    "write_run_record",
]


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
    ConfigRule("collector.num_workers", "an integer >= 1", _integer(1)),
    ConfigRule("collector.backend", f"one of {BACKENDS}", lambda v: v in BACKENDS),
    ConfigRule("eval.every_frames", "an integer >= 1", _integer(1)),
    ConfigRule("eval.episodes_per_goal", "an integer >= 1", _integer(1)),
    ConfigRule("eval.batched", "true or false", lambda v: isinstance(v, bool)),
    ConfigRule("eval.episodes_per_task", "an integer >= 1", _integer(1)),
    ConfigRule("checkpoint.every_frames", "an integer >= 1", _integer(1)),
    ConfigRule("replay_buffer.size", "an integer >= 1", _integer(1)),
    ConfigRule("replay_buffer.relabel_goals", "a fraction in [0, 1]", _number(0, 1)),
    ConfigRule("replay_buffer.storage", f"one of {STORAGES}", lambda v: v in STORAGES),
    ConfigRule(
        "replay_buffer.relabel_from", f"one of {RELABEL_SOURCES}", lambda v: v in RELABEL_SOURCES
    ),
    ConfigRule("replay_buffer.batches_per_call", "an integer >= 1", _integer(1)),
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
    ConfigRule("loss.deactivate_vmap", "true or false", lambda v: isinstance(v, bool)),
    ConfigRule("optim.fused", "true or false", lambda v: isinstance(v, bool)),
    ConfigRule("network.goal_offset", "true or false", lambda v: isinstance(v, bool)),
    ConfigRule("network.standardize_inputs", "true or false", lambda v: isinstance(v, bool)),
    ConfigRule("network.input_frames", "an integer >= 2", _integer(2)),
    ConfigRule(
        "network.psi_baseline",
        f"one of {('auto', *PSI_BASELINES)}",
        lambda v: v == "auto" or v in PSI_BASELINES,
    ),
    ConfigRule("network.psi_head", f"one of {PSI_HEADS}", lambda v: v in PSI_HEADS),
    ConfigRule("env.max_episode_steps", "an integer >= 1", _integer(1)),
    ConfigRule("env.frame_skip", "an integer >= 1", _integer(1)),
    ConfigRule("env.num_envs", "null or an integer >= 1", _optional(_integer(1))),
    ConfigRule("feature_scaling.frames", "an integer >= 1", _integer(1)),
    ConfigRule(
        "feature_scaling.weight_l1",
        "null, auto or a number > 0",
        lambda v: v == "auto" or _optional(_number(0, math.inf, low_open=True, high_open=True))(v),
    ),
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
    if OmegaConf.select(cfg, "features_online") and OmegaConf.select(cfg, "features") != "learned":
        raise ValueError(
            f"features_online=true regresses learned features online: it needs features=learned, "
            f"got features={OmegaConf.select(cfg, 'features')!r}."
        )
    baseline = OmegaConf.select(cfg, "network.psi_baseline", default="none")
    features = OmegaConf.select(cfg, "features")
    if baseline not in ("none", "auto") and features not in BASELINE_FEATURES:
        raise ValueError(
            f"network.psi_baseline={baseline} computes phi of the state it starts psi at: it "
            f"needs features of the next observation alone, features in {BASELINE_FEATURES}, got "
            f"features={features!r} (network.psi_baseline=auto: one where it can be built)."
        )
    head = OmegaConf.select(cfg, "network.psi_head", default="plain")
    scaling = OmegaConf.select(cfg, "feature_scaling.method", default="none")
    weight_l1 = OmegaConf.select(cfg, "feature_scaling.weight_l1", default=None)
    raw = scaling == "none" and weight_l1 in (None, "auto")  # auto: raw for these heads
    if head != "plain" and (features not in BASELINE_FEATURES or not raw):
        raise ValueError(
            f"network.psi_head={head} reads the loss's w(g) in closed form: it needs features in "
            f"{BASELINE_FEATURES}, feature_scaling.method=none and feature_scaling.weight_l1=null, "
            f"got features={features!r}, feature_scaling.method={scaling!r}, "
            f"feature_scaling.weight_l1={weight_l1!r}."
        )
    if OmegaConf.select(cfg, "features_residual"):
        features = OmegaConf.select(cfg, "features")
        relabel = OmegaConf.select(cfg, "replay_buffer.relabel_goals") or 0
        if features != "learned" or OmegaConf.select(cfg, "features_online") or relabel:
            raise ValueError(
                "features_residual=true appends r - phi . w(g) for the goal and the phi a "
                "transition was collected with: it needs features=learned, features_online=false "
                f"and replay_buffer.relabel_goals=0, got features={features!r}, features_online="
                f"{OmegaConf.select(cfg, 'features_online')}, relabel_goals={relabel}."
            )
    workers, frames = (
        OmegaConf.select(cfg, n) for n in ("collector.num_workers", "collector.frames_per_batch")
    )
    if workers is not None and frames is not None and frames % workers:
        raise ValueError(
            f"collector.frames_per_batch={frames} is not a multiple of collector.num_workers="
            f"{workers}: expected a batch that the workers share equally."
        )
    batch, size = (OmegaConf.select(cfg, n) for n in ("optim.batch_size", "replay_buffer.size"))
    if batch is not None and size is not None and batch > size:
        raise ValueError(
            f"optim.batch_size={batch} is larger than replay_buffer.size={size}: "
            "expected a batch that the buffer can hold."
        )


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


def check_compatible(
    saved: Mapping[str, Any],
    current: Mapping[str, Any],
    names: Iterable[str],
    *,
    defaults: Mapping[str, Any] | None = None,
) -> None:
    """Raises when a checkpoint was written with other sizes than the current config.

    A setting added after the checkpoint was written is taken at ``defaults[name]`` (what
    runs did before it existed), or passes when the config has it off (a falsy value).

    Examples:
        >>> check_compatible({"seed": 0}, {"seed": 0, "workers": 1}, ["seed", "workers"],
        ...                  defaults={"workers": 1})
        >>> check_compatible({"seed": 0}, {"seed": 0, "workers": 2}, ["workers"],
        ...                  defaults={"workers": 1})
        Traceback (most recent call last):
        ...
        ValueError: checkpoint was written with workers=1 but the config has workers=2: resume with the same settings or use another run_dir.
    """
    defaults = defaults or {}
    for name in names:
        if name not in saved and name not in defaults and not current.get(name):
            continue  # a setting added after the checkpoint was written, at its off default
        value = saved.get(name, defaults.get(name))
        if value != current.get(name):
            raise ValueError(
                f"checkpoint was written with {name}={value!r} but the config has "
                f"{name}={current.get(name)!r}: resume with the same settings or use another run_dir."
            )
