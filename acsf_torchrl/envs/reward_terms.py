"""Named reward terms of an env (info-dict entries, or any keys) as the features ``phi``."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite, TensorSpec, Unbounded
from torchrl.envs import Transform

from acsf_torchrl import keys

__all__ = ["RewardTermsTransform"]


class RewardTermsTransform(Transform):
    """Stacks named reward terms of each step into ``("next", "features")``, ``[*B, D]`` float32.

    Many envs report their reward as a sum of terms (gymnasium's MuJoCo envs put
    ``reward_forward``, ``reward_ctrl``, ... in the info dict): those terms are features
    ``phi`` with ``r = phi . w`` for ``w = (1, ..., 1)``, and other ``w`` are other tasks.
    Each term is a scalar per step (``[*B]`` or ``[*B, 1]``) of any floating dtype; the
    features are float32, as their spec says, and a term that is also an observation entry
    (an info-dict entry read by TorchRL's info-dict reader) is rewritten as float32 too, so
    ``check_env_specs`` passes where the reader's lazily made spec (float32) disagrees with
    the info's float64. At reset the features are zeros (no transition yet), as
    :class:`~acsf_torchrl.envs.FeatureTransform`'s. Offline, calling the transform on a batch
    of transitions reads the terms under ``"next"``.

    Args:
        in_keys: the terms, in feature order, keys of the step's ``"next"`` data
            (e.g. ``["reward_forward", "reward_ctrl"]`` or ``["reward"]``).

    Keyword Args:
        out_key: where the features go; must be under ``"next"``.

    Examples:
        Gymnasium's HalfCheetah: the info dict holds the two reward terms; TorchRL's
        info-dict reader puts them in each step, this transform makes them ``phi``:

        >>> import torch
        >>> from torchrl.envs import GymEnv, TransformedEnv
        >>> from torchrl.envs.gym_like import default_info_dict_reader
        >>> from torchrl.envs.utils import check_env_specs
        >>> terms = ["reward_forward", "reward_ctrl"]
        >>> base = GymEnv("HalfCheetah-v5")
        >>> base = base.set_info_dict_reader(default_info_dict_reader(terms))
        >>> env = TransformedEnv(base, RewardTermsTransform(terms))
        >>> check_env_specs(env, seed=0)
        >>> td = env.rollout(3)
        >>> td["next", "features"].shape, td["next", "features"].dtype
        (torch.Size([3, 2]), torch.float32)
        >>> torch.allclose(td["next", "features"].sum(-1, keepdim=True), td["next", "reward"])
        True
    """

    def __init__(self, in_keys: Sequence[NestedKey], *, out_key: NestedKey = keys.FEATURES) -> None:
        in_keys = list(in_keys)
        if not in_keys:
            raise ValueError("RewardTermsTransform needs at least one term (in_keys=[...]).")
        if not (isinstance(out_key, tuple) and len(out_key) > 1 and out_key[0] == "next"):
            raise ValueError(
                f"out_key must be under 'next' (e.g. {keys.FEATURES}), got {out_key!r}."
            )
        self._leaf_key = out_key[1:] if len(out_key) > 2 else out_key[1]
        super().__init__(in_keys=in_keys, out_keys=[self._leaf_key])
        self.out_key = out_key
        self.feature_dim = len(in_keys)
        self._observed: set[NestedKey] | None = None  # terms that are observation entries

    def _features(self, step: TensorDictBase) -> torch.Tensor:
        batch = tuple(step.batch_size)
        columns = []
        for key in self.in_keys:
            term = step.get(key, None)
            if term is None:
                raise KeyError(
                    f"RewardTermsTransform: term {key!r} is not in the step; for an info-dict "
                    "entry, read it with env.set_info_dict_reader(default_info_dict_reader([...]))."
                )
            if tuple(term.shape) not in (batch, (*batch, 1)):
                raise ValueError(
                    f"RewardTermsTransform: term {key!r} has shape {tuple(term.shape)}, expected "
                    f"a scalar per step: {batch} or {(*batch, 1)}."
                )
            if not torch.is_floating_point(term):
                raise TypeError(f"RewardTermsTransform: term {key!r} has dtype {term.dtype}.")
            columns.append(term.reshape(*batch, 1).to(torch.float32))
        return torch.cat(columns, -1)

    def _cast_observed_terms(self, step: TensorDictBase) -> None:
        if self._observed is None and self.parent is not None:
            self.parent.observation_spec  # noqa: B018 (fills self._observed)
        for key in self._observed or ():
            term = step.get(key, None)
            if term is not None and term.dtype != torch.float32:
                step.set(key, term.to(torch.float32))

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        features = self._features(next_tensordict)
        self._cast_observed_terms(next_tensordict)
        next_tensordict.set(self._leaf_key, features)
        return next_tensordict

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        self._cast_observed_terms(tensordict_reset)
        zeros = torch.zeros(
            (*tensordict_reset.batch_size, self.feature_dim), device=tensordict_reset.device
        )
        tensordict_reset.set(self._leaf_key, zeros)
        return tensordict_reset

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Offline: writes ``out_key`` from the terms under ``"next"`` of a batch of transitions."""
        tensordict.set(self.out_key, self._features(tensordict.get("next")))
        return tensordict

    def transform_observation_spec(self, observation_spec: TensorSpec) -> TensorSpec:
        if not isinstance(observation_spec, Composite):
            raise TypeError(f"expected a Composite observation spec, got {type(observation_spec)}.")
        self._observed = set()
        for key in self.in_keys:
            spec = observation_spec.get(key, None)
            if spec is not None:
                self._observed.add(key)
                observation_spec[key] = spec.clone().to(torch.float32)
        observation_spec[self._leaf_key] = Unbounded(
            shape=(*observation_spec.shape, self.feature_dim),
            dtype=torch.float32,
            device=observation_spec.device,
        )
        return observation_spec
