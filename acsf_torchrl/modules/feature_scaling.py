"""Feature scale: standardised ``phi`` and rescaled ``w`` that keep ``phi . w = r`` exact.

Successor features inherit the scale of their features: ``psi_k ~ phi_k / (1 - gamma)``. A
constant feature (eq. 8's ``phi_1 = 1``) gives ``psi_1 = 1 / (1 - gamma) = 100`` at
``gamma = 0.99``, and small features give small ``psi_k`` whose errors the critic barely
sees. :class:`FeatureStandardizer` maps the features and the task weights to

    phi'(s, a, s') = (phi - loc) / scale,    w'(g) = scale * w(g),    (constant features dropped)

so that ``phi . w = phi' . w' + loc . w``. The offset ``loc . w(g)`` is the reward of an
action-independent constant feature: its successor feature is known in closed form,
``loc . w / (1 - gamma)`` while the episode does not terminate, so the critic never learns it,
and it changes neither the actor's gradient nor which policy GPI picks for a task. (With
terminations the offset is not action-independent in Q: it pays to end an episode early or
late. Standardise only features of envs that truncate, or keep ``loc = 0``.)

Examples:
    >>> import torch
    >>> from tensordict import TensorDict
    >>> from acsf_torchrl.modules import ReacherL2Features, ReacherL2TaskWeights
    >>> finger = torch.rand(256, 2) * 0.4 - 0.2
    >>> td = TensorDict({"next": {"observation": torch.cat([torch.zeros(256, 6), finger], -1)}}, [256])
    >>> scaler = FeatureStandardizer.from_features(ReacherL2Features()(td)["next", "features"])
    >>> scaler.kept.tolist()  # the constant feature of eq. 8 is dropped
    [False, True, True, True]
    >>> phi, w = scaler.features(ReacherL2Features()), scaler.task_weights(ReacherL2TaskWeights())
    >>> phi.feature_dim, w.feature_dim
    (3, 3)
    >>> td["goal"] = torch.full((256, 2), 0.1)
    >>> offset = scaler.reward_offset(ReacherL2TaskWeights()(td.clone())["task_weights"])
    >>> td = w(phi(td))
    >>> reward = -((finger - 0.1) ** 2).sum(-1)
    >>> r = (td["next", "features"] * td["task_weights"]).sum(-1) + offset
    >>> torch.allclose(r, reward, atol=1e-6)
    True
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torch import Tensor, nn
from torchrl.envs import EnvBase

__all__ = ["FeatureStandardizer", "random_transitions"]


def random_transitions(env: EnvBase, frames: int, *, seed: int) -> TensorDictBase:
    """``frames`` transitions of ``env`` under uniformly random actions, env and torch seeded
    by ``seed``, flattened to ``[frames]``; the global torch RNG is left as it was."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        env.set_seed(seed)
        rollout = env.rollout(frames, break_when_any_done=False)
    return rollout.reshape(-1)


class FeatureStandardizer(nn.Module):
    """Fixed feature statistics: standardises ``phi``, rescales ``w``, drops constant features.

    Args:
        loc: ``[D]`` feature means (the part of the reward moved into the offset).
        scale: ``[D]`` feature standard deviations; a feature with ``scale <= constant_tol *
            max(1, |loc|)`` is constant: it is dropped from ``phi'`` and ``w'``, its reward
            kept in :meth:`reward_offset`.

    Keyword Args:
        constant_tol: relative tolerance below which a feature counts as constant.

    Attributes:
        kept: ``[D]`` bool mask of the features that stay; ``feature_dim`` of them.
    """

    loc: Tensor
    scale: Tensor
    kept: Tensor

    def __init__(self, loc: Tensor, scale: Tensor, *, constant_tol: float = 1e-6) -> None:
        super().__init__()
        loc, scale = (
            torch.as_tensor(loc, dtype=torch.float32),
            torch.as_tensor(scale, dtype=torch.float32),
        )
        if loc.ndim != 1 or loc.shape != scale.shape:
            raise ValueError(
                f"loc and scale must be [D] vectors of one size, got {tuple(loc.shape)} and "
                f"{tuple(scale.shape)}."
            )
        if not (torch.isfinite(loc).all() and torch.isfinite(scale).all()) or (scale < 0).any():
            raise ValueError(f"loc and scale must be finite, scale >= 0: got {loc}, {scale}.")
        kept = ~_constant(loc, scale, constant_tol)
        if not kept.any():
            raise ValueError(
                f"every feature is constant (scale {scale.tolist()}): nothing to learn."
            )
        self.register_buffer("loc", loc)
        self.register_buffer("scale", torch.where(kept, scale, torch.ones_like(scale)))
        self.register_buffer("kept", kept)

    @classmethod
    def from_features(
        cls, features: Tensor, *, standardize: bool = True, constant_tol: float = 1e-6
    ) -> FeatureStandardizer:
        """Calibrated statistics: the mean and standard deviation of ``[N, D]`` feature samples.

        ``standardize=False`` only drops the constant features (and moves their reward into
        the offset): the others keep their raw values (``loc = 0``, ``scale = 1``).
        """
        features = features.reshape(-1, features.shape[-1]).float()
        if features.shape[0] < 2:
            raise ValueError(
                f"need at least 2 feature samples to calibrate, got {features.shape[0]}."
            )
        loc, scale = features.mean(0), features.std(0)
        if not standardize:
            constant = _constant(loc, scale, constant_tol)
            loc = torch.where(constant, loc, torch.zeros_like(loc))
            scale = torch.where(constant, torch.zeros_like(scale), torch.ones_like(scale))
        return cls(loc, scale, constant_tol=constant_tol)

    @classmethod
    def identity(cls, feature_dim: int) -> FeatureStandardizer:
        """``phi' = phi``, ``w' = w``: every feature kept raw (a start for :meth:`rescaled`)."""
        return cls(torch.zeros(feature_dim), torch.ones(feature_dim))

    def rescaled(self, factor: float) -> FeatureStandardizer:
        """This map with every kept feature multiplied by ``factor`` and ``w'`` divided by it.

        ``phi' . w'`` and the offset are unchanged; what changes is how much of ``Q`` each unit
        of ``psi'`` moves. Under Adam a parameter moves by about the learning rate whatever
        its gradient's size, so ``Q = psi' . w'`` learns its reward part about ``||w'||_1``
        times as fast as a critic with one output of weight 1 learns ``Q``.

        Examples:
            >>> scaler = FeatureStandardizer.identity(2).rescaled(4.0)
            >>> scaler.standardize_features(torch.ones(2)), scaler.standardize_weights(torch.ones(2))
            (tensor([4., 4.]), tensor([0.2500, 0.2500]))
        """
        if not (math.isfinite(factor) and factor > 0):
            raise ValueError(f"factor must be a finite number > 0, got {factor}.")
        scale = torch.where(self.kept, self.scale / factor, torch.zeros_like(self.scale))
        return type(self)(self.loc, scale)

    @classmethod
    def from_state_dict(cls, state: dict[str, Tensor]) -> FeatureStandardizer:
        """The standardiser a :meth:`state_dict` was taken from (e.g. a checkpoint's)."""
        scaler = cls(torch.zeros_like(state["loc"]), torch.ones_like(state["scale"]))
        scaler.load_state_dict(state)
        return scaler

    @classmethod
    @torch.no_grad()
    def calibrate(
        cls,
        env: EnvBase,
        phi: TensorDictModuleBase,
        *,
        frames: int = 2000,
        seed: int = 0,
        standardize: bool = True,
        constant_tol: float = 1e-6,
    ) -> FeatureStandardizer:
        """Statistics of ``phi`` on ``frames`` uniformly random transitions of ``env``.

        ``env`` is the bare env (``phi`` is applied here, to each transition). The global
        torch RNG is left as it was, so calibrating does not change the run that follows.
        ``standardize`` as in :meth:`from_features`.
        """
        if frames < 2:
            raise ValueError(f"frames must be >= 2 to calibrate, got {frames}.")
        rollout = random_transitions(env, frames, seed=seed)
        out_key = phi.out_keys[0]
        features = phi(rollout.reshape(-1)).get(out_key)
        return cls.from_features(features, standardize=standardize, constant_tol=constant_tol)

    @property
    def feature_dim(self) -> int:
        """``D'``: the number of features kept."""
        return int(self.kept.sum())

    def standardize_features(self, phi: Tensor) -> Tensor:
        """``[*B, D] -> [*B, D']``: ``(phi - loc) / scale`` on the kept features."""
        return ((phi - self.loc) / self.scale)[..., self.kept]

    def standardize_weights(self, w: Tensor) -> Tensor:
        """``[*B, D] -> [*B, D']``: ``scale * w`` on the kept features."""
        return (w * self.scale)[..., self.kept]

    def reward_offset(self, w: Tensor) -> Tensor:
        """``[*B, D] -> [*B]``: ``loc . w``, the reward that ``phi' . w'`` leaves out."""
        return (w * self.loc).sum(-1)

    def value_offset(self, w: Tensor, gamma: float) -> Tensor:
        """``[*B, D] -> [*B]``: the successor value of the offset, ``loc . w / (1 - gamma)``.

        Add it to ``psi' . w'`` for the task's Q (exact while the episode does not terminate).
        """
        return self.reward_offset(w) / (1.0 - gamma)

    def features(self, phi: TensorDictModuleBase) -> TensorDictSequential:
        """``phi`` followed by :meth:`standardize_features`, written to the same key."""
        return _Standardized(phi, _Apply(self, "standardize_features"), self.feature_dim)

    def task_weights(self, w: TensorDictModuleBase) -> TensorDictSequential:
        """``w`` followed by :meth:`standardize_weights`, written to the same key."""
        return _Standardized(w, _Apply(self, "standardize_weights"), self.feature_dim)


def _constant(loc: Tensor, scale: Tensor, tol: float) -> Tensor:
    """Which features are constant: a spread at most ``tol`` times their size (at least 1)."""
    return scale <= tol * loc.abs().clamp_min(1.0)


class _Apply(nn.Module):
    def __init__(self, scaler: FeatureStandardizer, method: str) -> None:
        super().__init__()
        self.scaler, self.method = scaler, method

    def forward(self, value: Tensor) -> Tensor:
        return getattr(self.scaler, self.method)(value)


class _Standardized(TensorDictSequential):
    """A phi or w module whose output is rescaled in place; ``feature_dim`` is ``D'``."""

    def __init__(self, inner: TensorDictModuleBase, step: nn.Module, feature_dim: int) -> None:
        key = inner.out_keys[0]
        super().__init__(inner, TensorDictModule(step, in_keys=[key], out_keys=[key]))
        self.feature_dim = feature_dim
