"""The training loop's clock: when a period of frames is crossed, and the wall time per phase.

:class:`LoopTimes` is what :func:`~acsf_torchrl.training.loop.train` returns
(``benchmarks/profile_loop.py`` and ``benchmarks/throughput.py`` read it); :func:`crossed` is
the loop's "every N frames" test, shared with ``recipes/halfcheetah_sfsac.py``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Iterator

from torch.profiler import record_function

__all__ = ["PHASES", "LoopTimes", "crossed"]


def crossed(frames: int, new_frames: int, every: int) -> bool:
    """Whether the last ``new_frames`` frames crossed a multiple of ``every``.

    Examples:
        >>> crossed(300, 100, 250), crossed(300, 100, 400)
        (True, False)
    """
    return frames // every > (frames - new_frames) // every


# the phases LoopTimes times; each is also a torch.profiler region, loop/<stage>/<phase>
PHASES = ("collect", "extend", "sample", "update", "log", "evaluate", "checkpoint")


@dataclasses.dataclass
class LoopTimes:
    """Seconds per phase and frame counts of one training run, random and learning stages apart.

    Attributes:
        random: ``{phase: seconds}`` of the collector batches before updates start.
        learning: ``{phase: seconds}`` of the batches followed by updates.
        random_frames, learning_frames: frames collected in each stage.
        updates: gradient updates done.

    Examples:
        >>> times = LoopTimes()
        >>> with times.phase("collect", learning=True):
        ...     pass
        >>> times.learning_frames = 200
        >>> times.learning["collect"] >= 0.0, sorted(times.learning) == sorted(PHASES)
        (True, True)
        >>> times.frames_per_s(learning=True, without=("sample", "update")) > 0
        True
    """

    random: dict[str, float] = dataclasses.field(default_factory=lambda: dict.fromkeys(PHASES, 0.0))
    learning: dict[str, float] = dataclasses.field(
        default_factory=lambda: dict.fromkeys(PHASES, 0.0)
    )
    random_frames: int = 0
    learning_frames: int = 0
    updates: int = 0

    @contextlib.contextmanager
    def phase(self, name: str, *, learning: bool) -> Iterator[None]:
        """Adds the wall time of the block to ``name`` (a ``loop/<stage>/<name>`` profiler region)."""
        start = time.perf_counter()
        with record_function(f"loop/{'learning' if learning else 'random'}/{name}"):
            yield
        (self.learning if learning else self.random)[name] += time.perf_counter() - start

    def frames_per_s(self, *, learning: bool, without: tuple[str, ...] = ()) -> float:
        """Frames per second of a stage, over its collect..log phases less ``without``.

        Evaluation and checkpoints are left out: they are paid per run, not per frame.
        """
        seconds = self.learning if learning else self.random
        frames = self.learning_frames if learning else self.random_frames
        spent = sum(s for p, s in seconds.items() if p not in ("evaluate", "checkpoint", *without))
        return frames / spent if spent > 0 else float("nan")
