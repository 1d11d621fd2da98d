"""Which parts of SF-SAC to step at update ``i``: Table 1's update schedule.

pytorch_sac (the code the paper extends) updates the critic at every update, the
actor and temperature every ``actor_update_frequency`` updates and the critic target
every ``critic_target_update_frequency`` updates, all counted from update 0. Table 1
gives "Actor update rate 1" and "psi update rate 4": the actor steps with every psi
update and the psi target moves every 4 psi updates (section 3.2.1: "longer delayed
critic target updates were required").
"""

from __future__ import annotations

from dataclasses import dataclass

from tensordict import TensorDictBase
from torch import Tensor

__all__ = ["UpdateSchedule"]

ACTOR_LOSSES = ("loss_actor", "loss_alpha")


@dataclass(frozen=True)
class UpdateSchedule:
    """Table 1's schedule: psi every update, actor every ``actor_every``, target every ``target_every``.

    Attributes:
        actor_every: step ``loss_actor`` and ``loss_alpha`` every this many psi updates.
        target_every: update the psi target (``SoftUpdate.step()``) every this many psi updates.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from acsf_torchrl.objectives import UpdateSchedule
        >>> schedule = UpdateSchedule(actor_every=2, target_every=4)
        >>> [schedule.losses(i) for i in range(2)]
        [('loss_psi', 'loss_actor', 'loss_alpha'), ('loss_psi',)]
        >>> [i for i in range(9) if schedule.update_target(i)]
        [0, 4, 8]
        >>> out = TensorDict({"loss_psi": torch.tensor(1.0), "loss_actor": torch.tensor(2.0),
        ...                   "loss_alpha": torch.tensor(3.0), "alpha": torch.tensor(0.5)})
        >>> schedule.objective(out, 0).item(), schedule.objective(out, 1).item()
        (6.0, 1.0)
    """

    actor_every: int = 1
    target_every: int = 4

    def __post_init__(self) -> None:
        for name in ("actor_every", "target_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"UpdateSchedule.{name} must be >= 1, got {getattr(self, name)}.")

    def update_actor(self, step: int) -> bool:
        """Whether update ``step`` (counted from 0) steps the actor and the temperature.

        Examples:
            >>> UpdateSchedule(actor_every=3).update_actor(3)
            True
        """
        return step % self.actor_every == 0

    def update_target(self, step: int) -> bool:
        """Whether update ``step`` (counted from 0) is followed by a psi target update.

        Examples:
            >>> UpdateSchedule(target_every=4).update_target(2)
            False
        """
        return step % self.target_every == 0

    def losses(self, step: int, *, psi_losses: tuple[str, ...] = ("loss_psi",)) -> tuple[str, ...]:
        """The ``loss_*`` names to step at update ``step``.

        Args:
            step: the update counter, from 0.

        Keyword Args:
            psi_losses: the losses stepped at every update (add ``"loss_task_weights"``
                when the task weights are trained).

        Examples:
            >>> UpdateSchedule(actor_every=2).losses(1, psi_losses=("loss_psi", "loss_task_weights"))
            ('loss_psi', 'loss_task_weights')
        """
        return psi_losses + (ACTOR_LOSSES if self.update_actor(step) else ())

    def objective(self, loss_td: TensorDictBase, step: int) -> Tensor:
        """Sum of the ``loss_*`` entries of ``loss_td`` due at update ``step``.

        Every ``loss_*`` entry other than the actor's and the temperature's is stepped at every
        update. Backpropagating this sum leaves the actor and ``log_alpha`` without gradient on
        updates that skip them, so one optimizer (or several) can step as usual.

        Examples:
            >>> import torch
            >>> from tensordict import TensorDict
            >>> out = TensorDict({"loss_psi": torch.tensor(1.0), "loss_actor": torch.tensor(2.0)})
            >>> UpdateSchedule(actor_every=2).objective(out, 1).item()
            1.0
        """
        names = [k for k in loss_td.keys() if isinstance(k, str) and k.startswith("loss_")]
        psi_losses = tuple(k for k in names if k not in ACTOR_LOSSES)
        due = [k for k in self.losses(step, psi_losses=psi_losses) if k in names]
        return sum((loss_td.get(k) for k in due[1:]), loss_td.get(due[0]))
