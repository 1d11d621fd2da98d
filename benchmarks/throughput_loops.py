"""The two training loops issue 17 compares, each timed per phase (:class:`LoopTimes`):
the recipe's (:func:`recipe_run`: ``recipes/multigoal_reacher.py``'s config and task setup,
:func:`acsf_torchrl.training.loop.train`, in this process) and a hand-written CleanRL-style
goal-conditioned SAC loop in plain PyTorch and numpy (:func:`plain_loop`).

:data:`EQUAL_SIZES` are the recipe overrides at the plain loop's sizes: hidden 256x256, batch
256, UTD 1, no layer norm (CleanRL's critic has none), 1 torch thread. A recipe run stops
right after its last frame with updates (``stop_after_frames``: no final evaluation and
checkpoint, which are per run, not per frame).

The plain loop does equal work per frame to ``recipes/multigoal_reacher.py agent=sac``: the same dm_control
reacher physics (frame_skip 2), goals, observation (8 dims) and reward ``-||finger - goal||^2``,
100-step episodes ending truncated (no bootstrap cut), uniformly random actions for the first
frames, then one update of :class:`~throughput_updates.PlainSAC` per frame at ``utd_ratio=1``
on a uniform sample of a preallocated tensor buffer; the losses are read (``.item()``) every
100 updates, as CleanRL logs. No TorchRL, no TensorDict.
"""

from __future__ import annotations

import importlib.util
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from dm_control.suite import reacher as dm_reacher
from dm_control.suite.utils import randomizers
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig
from throughput_updates import PlainSAC

from acsf_torchrl.envs import REACHER_TRAIN_GOALS
from acsf_torchrl.training.agent import get_device
from acsf_torchrl.training.config import validate_config
from acsf_torchrl.training.loop import train
from acsf_torchrl.training.loop_times import LoopTimes

ROOT = Path(__file__).resolve().parents[1]
OBS, GOAL, ACT = 8, 2, 2
FRAMES_PER_BATCH = 200  # the recipe's default collector batch
EQUAL_SIZES = (
    "network.num_cells=[256,256]",
    "optim.batch_size=256",
    "optim.utd_ratio=1",
    "network.layer_norm=false",
    "threads=1",
)


def recipe_overrides(
    agent: str, run_dir: Path, *, frames: int, random_frames: int, extra: tuple[str, ...] = ()
) -> list[str]:
    """The reacher recipe's overrides at :data:`EQUAL_SIZES`: one evaluation, at frame 0."""
    end = random_frames + frames
    return [
        f"agent={agent}",
        f"run_dir={run_dir}",
        f"collector.frames_per_batch={FRAMES_PER_BATCH}",
        f"collector.total_frames={end + FRAMES_PER_BATCH}",
        f"stop_after_frames={end}",
        f"collector.init_random_frames={random_frames}",
        f"eval.every_frames={10 * end}",
        f"checkpoint.every_frames={10 * end}",
        "logger.backend=csv",
        *EQUAL_SIZES,
        *extra,
    ]


def recipe_config(
    agent: str, run_dir: Path, *, frames: int, random_frames: int, extra: tuple[str, ...] = ()
) -> DictConfig:
    """The recipe's config with :func:`recipe_overrides`."""
    overrides = recipe_overrides(
        agent, run_dir, frames=frames, random_frames=random_frames, extra=extra
    )
    with initialize_config_dir(str(ROOT / "recipes"), version_base="1.3"):
        return compose("multigoal_reacher", overrides=overrides)


def recipe_run(
    agent: str, *, frames: int, random_frames: int, extra: tuple[str, ...] = ()
) -> LoopTimes:
    """One fresh recipe training run (in a temporary run_dir); its per-phase wall times."""
    # the recipe's task setup, loaded from its file (recipes are scripts, not a package)
    spec = importlib.util.spec_from_file_location(
        "multigoal_reacher", ROOT / "recipes" / "multigoal_reacher.py"
    )
    recipe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(recipe)
    reacher_setup = recipe.reacher_setup

    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "run"
        cfg = recipe_config(agent, run_dir, frames=frames, random_frames=random_frames, extra=extra)
        validate_config(cfg)
        torch.set_num_threads(cfg.threads)
        setup = reacher_setup(cfg, get_device(cfg.device))
        return train(cfg, agent, run_dir / agent, setup)


class PlainReacher:
    """The multi-goal reacher in numpy: one dm_control ``Physics``, a goal drawn per episode."""

    def __init__(self, seed: int, *, frame_skip: int = 2, max_episode_steps: int = 100) -> None:
        self.physics = dm_reacher.Physics.from_xml_string(*dm_reacher.get_model_and_assets())
        self.finger = self.physics.model.name2id("finger", "geom")
        self.rng = np.random.RandomState(seed)
        self.goals = REACHER_TRAIN_GOALS.numpy()
        self.frame_skip, self.max_steps = frame_skip, max_episode_steps
        self.goal, self.steps = self.goals[0], 0

    def observe(self) -> np.ndarray:
        data = self.physics.data
        qpos = data.qpos
        finger = data.geom_xpos[self.finger, :2]
        return np.concatenate([np.cos(qpos), np.sin(qpos), data.qvel, finger]).astype(np.float32)

    def reset(self) -> np.ndarray:
        self.goal = self.goals[self.rng.randint(len(self.goals))]
        with self.physics.reset_context():
            randomizers.randomize_limited_and_rotational_joints(self.physics, self.rng)
            self.physics.named.model.geom_pos["target", "x"] = float(self.goal[0])
            self.physics.named.model.geom_pos["target", "y"] = float(self.goal[1])
        self.steps = 0
        return self.observe()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool]:
        self.physics.set_control(np.clip(action, -1.0, 1.0))
        for _ in range(self.frame_skip):
            self.physics.step()
        self.steps += 1
        obs = self.observe()
        reward = -float(((obs[-2:] - self.goal) ** 2).sum())
        return obs, reward, self.steps >= self.max_steps


def plain_loop(
    *,
    total_frames: int,
    init_random_frames: int,
    hidden: int = 256,
    fused: bool = False,
    batch_size: int = 256,
    utd_ratio: float = 1.0,
    seed: int = 0,
    log_every: int = 100,
) -> LoopTimes:
    """Trains plain SAC for ``total_frames`` frames; the wall time of each phase, as the recipe's.

    ``hidden`` and ``fused`` are :class:`~throughput_updates.PlainSAC`'s: its hidden width, and
    its Adams with torch's fused kernel (the recipe's ``optim.fused``).
    """
    torch.manual_seed(seed)
    env, sac = PlainReacher(seed), PlainSAC(OBS, GOAL, ACT, hidden, fused=fused)
    buf = {
        "s": torch.zeros(total_frames, OBS),
        "g": torch.zeros(total_frames, GOAL),
        "a": torch.zeros(total_frames, ACT),
        "r": torch.zeros(total_frames, 1),
        "s2": torch.zeros(total_frames, OBS),
        "term": torch.zeros(total_frames, 1),  # the time limit never terminates
    }
    times, obs, updates, owed = LoopTimes(), env.reset(), 0, 0.0
    losses: list[torch.Tensor] = []
    for frame in range(total_frames):
        learning = frame + 1 >= init_random_frames
        with times.phase("collect", learning=learning):
            s, g = torch.from_numpy(obs), torch.from_numpy(env.goal)
            if frame < init_random_frames:
                a = torch.rand(ACT) * 2 - 1
            else:
                a = sac.act(s, g)
            obs, reward, truncated = env.step(a.numpy())
        with times.phase("extend", learning=learning):
            for name, value in (("s", s), ("g", g), ("a", a), ("s2", torch.from_numpy(obs))):
                buf[name][frame] = value
            buf["r"][frame] = reward
            if truncated:
                obs = env.reset()
        if learning:
            times.learning_frames += 1
            owed += utd_ratio
            while owed >= 1.0:
                owed -= 1.0
                with times.phase("sample", learning=True):
                    idx = torch.randint(frame + 1, (batch_size,))
                    batch = [buf[k][idx] for k in ("s", "g", "a", "r", "s2", "term")]
                with times.phase("update", learning=True):
                    losses.append(torch.stack(sac.update(*batch)))
                updates += 1
                if updates % log_every == 0:
                    with times.phase("log", learning=True):
                        _ = torch.stack(losses).mean(0).tolist()
                        losses.clear()
        else:
            times.random_frames += 1
    times.updates = updates
    return times


def interleaved_runs(
    fns: dict[str, Callable[[], LoopTimes]], rounds: int
) -> dict[str, list[LoopTimes]]:
    """Each training run ``rounds`` times, round-robin in rotating order: a change of the
    machine's load hits every loop alike."""
    names = list(fns)
    out: dict[str, list[LoopTimes]] = {n: [] for n in names}
    for r in range(rounds):
        for name in names[r % len(names) :] + names[: r % len(names)]:
            start = time.perf_counter()
            out[name].append(fns[name]())
            print(f"round {r}: {name} in {time.perf_counter() - start:.0f} s", flush=True)
    return out
