"""Runs ``recipes/multigoal_reacher.py`` and SIGKILLs itself at a chosen moment (the crash test).

    python crash_runner.py kill_at=<moment>:<frames> <hydra overrides...>

``eval:F``: right after the evaluation rows at ``F`` frames, before their checkpoint;
``checkpoint:F``: inside the checkpoint write at ``F`` (``state.pt`` written, the replay not);
``first_checkpoint:F``: as the first checkpoint (at ``F``) starts, before anything is written.
The recipe itself is unchanged: only these functions are wrapped.
"""

from __future__ import annotations

import os
import runpy
import signal
import sys
from pathlib import Path

from acsf_torchrl.checkpoint import run as checkpoint_format
from acsf_torchrl.training import records, run_state

ROOT = Path(__file__).resolve().parents[2]


def die() -> None:
    os.kill(os.getpid(), signal.SIGKILL)


def main() -> None:
    (kill_at,) = [a for a in sys.argv[1:] if a.startswith("kill_at=")]
    moment, frames = kill_at.removeprefix("kill_at=").split(":")
    frames = int(frames)
    overrides = [a for a in sys.argv[1:] if a != kill_at]
    sys.argv = [str(ROOT / "recipes" / "multigoal_reacher.py"), *overrides]
    append_csv, save_run, save_replay = (
        records.append_csv,
        run_state.save_run,
        checkpoint_format.save_tensordict_chunked,
    )
    saving = {}

    def append_then_die(path, row):
        append_csv(path, row)
        if moment == "eval" and row["frames"] == frames and row["split"] == "test":
            die()

    def save_run_noting(ckpt_dir, *, state, replay_buffer):
        if moment == "first_checkpoint" and state["frames"] == frames:
            die()
        saving["frames"] = state["frames"]
        save_run(ckpt_dir, state=state, replay_buffer=replay_buffer)

    def save_replay_dying(data, path):
        if moment == "checkpoint" and saving.get("frames") == frames:
            die()
        return save_replay(data, path)

    # the training loop calls them as records.append_csv and run_state.save_run
    records.append_csv = append_then_die
    run_state.save_run = save_run_noting
    checkpoint_format.save_tensordict_chunked = save_replay_dying
    # run as a script, as a user would; the loop it runs calls the functions wrapped here
    runpy.run_path(sys.argv[0], run_name="__main__")


if __name__ == "__main__":
    main()
