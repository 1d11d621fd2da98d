"""What the robustness catalogue's cases do, and how their outcomes are classified.

Each action does one hostile thing and classifies what happened from the evidence (the
exception and its message, the exit status and stderr of a recipe run, what a checkpoint
holds afterwards, whether attacker code left its marker), never from what it expects.
Recipe actions call ``recipes/multigoal_reacher.py`` through its command line in a
subprocess, as a user would, on tiny sizes: they need nothing from ``recipes/`` but the
script and its Hydra overrides. The cases themselves are listed in ``robustness_cases.py``.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule

from benchmarks import recipe_process

ROOT = recipe_process.ROOT
RECIPE = recipe_process.RECIPES / "multigoal_reacher.py"
NAN_ENV_RUNNER = Path(__file__).with_name("robustness_nan_env.py")

# outcome categories
CLEAR_ERROR = "clear error"  # refused, the message names the value and what was expected
ANSWER_AND_WARNING = "answer + warning"  # a usable answer, and a warning naming the problem
CORRECT = "correct result"  # the input is legitimate once handled properly, and it is
REFUSED_FALLBACK = "refused + fallback"  # a damaged checkpoint refused by name, the previous used
CONFUSING_ERROR = "confusing error"  # it stops, but the message does not say what was wrong
SILENT_GARBAGE = "silent garbage"  # no error, and a wrong result or a run that did nothing
DATA_LOST = "data lost"  # a checkpoint or record lost or replaced by a worse one
CODE_EXECUTION = "code execution"  # loading ran code from the file
BAD = (SILENT_GARBAGE, DATA_LOST, CODE_EXECUTION)
CATEGORIES = (
    CLEAR_ERROR,
    ANSWER_AND_WARNING,
    CORRECT,
    REFUSED_FALLBACK,
    CONFUSING_ERROR,
    *BAD,
)

# the sizes of a tiny acsf run whose checkpoints, every 200 frames, fall between episodes (50
# steps); tests/recipes/test_crash_resume.py runs them for longer
TINY_SIZES = (
    "collector.init_random_frames=100",
    "collector.frames_per_batch=100",
    "checkpoint.every_frames=200",
    "network.num_cells=[16,16]",
    "optim.batch_size=16",
    "optim.utd_ratio=0.1",
    "env.max_episode_steps=50",
    "logger.backend=csv",
)
# a tiny acsf run: checkpoints at 200 and 400 frames (the first kept as checkpoint.old)
TINY = ("collector.total_frames=400", "eval.every_frames=400", *TINY_SIZES)


@dataclass(frozen=True)
class Outcome:
    category: str
    message: str


class Workspace:
    """Scratch folders of one catalogue run, and the trained run the checkpoint cases damage.

    ``in_process`` runs the config cases' recipe runs in this process
    (:mod:`benchmarks.recipe_process`): they read only the error a run stops with, the same
    either way, without a fresh interpreter's imports each. The other cases' runs, which read
    what a process leaves on disk and prints, always run as processes.
    """

    def __init__(self, root: Path, *, in_process: bool = False):
        self.root = Path(root)
        self.in_process = in_process
        self._trained: Path | None = None

    def folder(self, name: str) -> Path:
        path = self.root / re.sub(r"[^\w.-]", "_", name)
        shutil.rmtree(path, ignore_errors=True)
        path.mkdir(parents=True)
        return path

    def trained_run(self) -> Path:
        """A finished tiny run (made once): ``acsf/checkpoint`` at 400 frames, ``.old`` at 200."""
        if self._trained is None:
            run_dir = self.folder("trained") / "run"
            result = run_recipe(run_dir, *TINY)
            if result.returncode != 0:
                raise RuntimeError(f"the tiny reference run failed:\n{result.stderr[-3000:]}")
            self._trained = run_dir
        return self._trained

    def copy_of_trained_run(self, name: str) -> Path:
        run_dir = self.folder(name) / "run"
        shutil.copytree(self.trained_run(), run_dir)
        return run_dir


def run_recipe(
    run_dir: Path, *overrides: str, script: Path = RECIPE
) -> subprocess.CompletedProcess:
    """``python <script> run_dir=<run_dir> <overrides>`` from the run's parent folder."""
    return recipe_process.run_recipe(run_dir, overrides, script=script)


def last_error(stderr: str) -> str:
    """The last ``SomethingError: message`` line of a traceback (Hydra prints only that line)."""
    lines = [line for line in stderr.splitlines() if re.match(r"^[\w.]*(Error|Exception)\b", line)]
    return lines[-1] if lines else stderr.strip()[-300:]


def expect_error(call: Callable[[], object], match: str) -> Outcome:
    """Calls ``call``: an exception whose ``Type: message`` matches ``match`` is a clear error."""
    try:
        call()
    except Exception as err:
        message = f"{type(err).__name__}: {err}"
        return Outcome(CLEAR_ERROR if re.search(match, message) else CONFUSING_ERROR, message)
    return Outcome(SILENT_GARBAGE, "accepted without an error")


def expect_refusal(result: subprocess.CompletedProcess, match: str) -> Outcome:
    """A recipe run that must stop with an error matching ``match``."""
    if result.returncode == 0:
        return Outcome(
            SILENT_GARBAGE, "exit 0: " + (result.stdout.strip().splitlines() or [""])[-1]
        )
    message = last_error(result.stderr)
    return Outcome(CLEAR_ERROR if re.search(match, message) else CONFUSING_ERROR, message)


# ---------------------------------------------------------------- SFSACLoss batches
OBS, ACT, GOAL, D, B = 3, 2, 2, 4, 8


def _loss_and_batch():
    from torchrl.objectives import SoftUpdate

    from acsf_torchrl import keys
    from acsf_torchrl.modules import SuccessorFeatureNet, make_actor
    from acsf_torchrl.objectives import SFSACLoss

    torch.manual_seed(0)
    actor = make_actor(OBS, GOAL, action_dim=ACT, num_cells=(16,))
    psi = SuccessorFeatureNet(OBS, ACT, GOAL, D, num_cells=(16,))
    loss = SFSACLoss(actor, psi)
    loss.make_value_estimator(gamma=0.9)
    SoftUpdate(loss, tau=0.1)
    terminated = torch.rand(B, 1) < 0.3
    goal = torch.randn(B, GOAL)
    batch = TensorDict(
        {
            keys.OBSERVATION: torch.randn(B, OBS),
            keys.ACTION: torch.rand(B, ACT) * 2 - 1,
            keys.GOAL: goal,
            keys.TASK_WEIGHTS: torch.randn(B, D),
            "next": {
                keys.OBSERVATION: torch.randn(B, OBS),
                keys.GOAL: goal,
                keys.FEATURES_LEAF: torch.randn(B, D),
                keys.REWARD: torch.randn(B, 1),
                keys.TERMINATED: terminated,
                keys.TRUNCATED: torch.zeros_like(terminated),
                keys.DONE: terminated.clone(),
            },
        },
        batch_size=[B],
    )
    return loss, batch


def loss_on(
    spoil: Callable[[TensorDict], TensorDict], match: str
) -> Callable[[Workspace], Outcome]:
    def run(_: Workspace) -> Outcome:
        loss, batch = _loss_and_batch()
        return expect_error(lambda: loss(spoil(batch)), match)

    return run


def nan_at(key: str) -> Callable[[TensorDict], TensorDict]:
    def spoil(batch: TensorDict) -> TensorDict:
        batch.get(key)[1, 0] = float("nan")
        return batch

    return spoil


def int_terminated(batch: TensorDict) -> TensorDict:
    from acsf_torchrl import keys

    batch.set(keys.NEXT_TERMINATED, batch.get(keys.NEXT_TERMINATED).long())
    return batch


def float64(batch: TensorDict) -> TensorDict:
    return batch.apply(lambda x: x.double() if x.is_floating_point() else x)


# ---------------------------------------------------------------- envs, transforms, eq. 9, GPI
def reacher(match: str, **kwargs) -> Callable[[Workspace], Outcome]:
    def run(_: Workspace) -> Outcome:
        from acsf_torchrl.envs import make_multigoal_reacher

        return expect_error(lambda: make_multigoal_reacher(**kwargs), match)

    return run


def phi_wrong_shape(_: Workspace) -> Outcome:
    from acsf_torchrl.envs import FeatureTransform, make_multigoal_reacher
    from acsf_torchrl.modules import ReacherL2Features

    phi = ReacherL2Features()
    # a phi whose output has an extra dimension: [B, 1, D] instead of [B, D]
    bad = TensorDictModule(
        lambda *xs: phi.module(*xs).unsqueeze(1), in_keys=phi.in_keys, out_keys=phi.out_keys
    )
    rollout = make_multigoal_reacher(seed=0, max_episode_steps=5).rollout(2)
    return expect_error(
        lambda: FeatureTransform(bad, feature_dim=4)(rollout),
        r"ValueError: .*shape \(2, 1, 4\).*expected \(2, 4\)",
    )


def near_duplicate_features(scale: float) -> tuple[torch.Tensor, torch.Tensor]:
    """float32 features whose third column is the first plus ``scale`` noise."""
    g = torch.Generator().manual_seed(0)
    a = torch.randn(100, 2, generator=g)
    third = a[:, 0] + scale * torch.randn(100, generator=g)
    phi = torch.stack([a[:, 0], a[:, 1], third], -1)
    rewards = phi @ torch.tensor([1.0, 1.0, 0.0]) + 1e-3 * torch.randn(100, generator=g)
    return phi, rewards


def rank_deficient(_: Workspace) -> Outcome:
    from acsf_torchrl import infer_task_weights

    # differs from a copy of the first column by float32 rounding only: lstsq gives a huge w
    phi, rewards = near_duplicate_features(1e-6)
    return expect_error(
        lambda: infer_task_weights(phi, rewards), r"ValueError: .*rank deficient.*rank 2 < D = 3"
    )


def ill_conditioned(_: Workspace) -> Outcome:
    from acsf_torchrl import infer_task_weights

    phi, rewards = near_duplicate_features(1e-4)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        outcome = expect_error(lambda: infer_task_weights(phi, rewards), r"^$")
    if outcome.category != SILENT_GARBAGE:  # it raised
        return outcome
    named = [str(w.message) for w in caught if "rank deficient" in str(w.message)]
    if named:
        return Outcome(ANSWER_AND_WARNING, f"UserWarning: {named[0]}")
    return Outcome(SILENT_GARBAGE, "an ill-conditioned w returned without a word")


def int_features(_: Workspace) -> Outcome:
    from acsf_torchrl import infer_task_weights

    g = torch.Generator().manual_seed(0)
    phi = torch.randint(0, 5, (40, 2), generator=g)
    w_true = torch.tensor([0.5, -1.5])
    w_hat, _ = infer_task_weights(phi, phi.float() @ w_true)
    message = f"w = {[round(x, 4) for x in w_hat.tolist()]} ({w_hat.dtype}), true w = [0.5, -1.5]"
    good = w_hat.is_floating_point() and torch.allclose(w_hat.float(), w_true, atol=1e-4)
    return Outcome(CORRECT if good else SILENT_GARBAGE, message)


def gpi_wrong_d(_: Workspace) -> Outcome:
    from acsf_torchrl.modules import ReacherL2TaskWeights, SuccessorFeatureNet, make_actor
    from acsf_torchrl.objectives import SFSACLoss
    from acsf_torchrl.transfer import GPIPolicy, TwinSuccessorFeatures

    torch.manual_seed(0)
    actor = make_actor(8, 2, action_dim=2, num_cells=(8,))
    psi = SuccessorFeatureNet(8, 2, 2, 4, num_cells=(8,), entropy_component=True)
    loss = SFSACLoss(actor, psi, task_weight_network=ReacherL2TaskWeights(), entropy_in="separate")
    goals = torch.tensor([[0.1, 0.0], [0.0, 0.1]])
    policy = GPIPolicy(
        actor, TwinSuccessorFeatures.from_loss(loss), goals, task_weights=torch.ones(4)
    )
    # psi has D = 4 and an entropy component: a w of D = 5 would read psi_H as a feature
    return expect_error(
        lambda: policy.set_task_weights(torch.ones(5)), r"ValueError: .*D = 5 .*predicts D = 4"
    )


# ---------------------------------------------------------------- config values (the recipe CLI)
def config(override: str, match: str, *extra: str) -> Callable[[Workspace], Outcome]:
    def run(ws: Workspace) -> Outcome:
        run_dir = ws.folder(override) / "run"
        overrides = (*TINY, *extra, override)
        result = recipe_process.run_recipe(run_dir, overrides, in_process=ws.in_process)
        return expect_refusal(result, match)

    return run


def exp_name_escapes(ws: Workspace) -> Outcome:
    base = ws.folder("exp_name")
    run_dir = base / "a" / "b" / "run"
    outcome = expect_refusal(
        run_recipe(run_dir, *TINY, "logger.exp_name=../.."), r"logger.exp_name='../..'"
    )
    outside = [p for p in base.rglob("*") if p.is_file() and run_dir not in p.parents]
    if outside:
        return Outcome(SILENT_GARBAGE, f"wrote outside run_dir: {outside[0].relative_to(base)}")
    return outcome
