"""A left/right mirrored PPO policy for the two-sided tensioner env.

The vehicle and its road statistics are the same on both sides, so the
right tensioner should act on the right side's state as the left one acts
on the left's. :class:`MirroredPolicy` builds that in: one network ``h``
gives the left action from the observation ``o`` and the right action from
the mirrored observation ``M o`` (the sides' features exchanged, roll's
sign flipped), so ``π(M o) = swap(π(o))`` holds exactly and each sample
trains both sides. The critic is ``V(o) = g(o) + g(M o)``, mirror-invariant.
One log-std serves both actions.

The mirror is applied to the normalised observation, which commutes with
``VecNormalize`` only if mirrored features share their statistics:
:class:`MirroredRunningMeanStd` keeps them so by updating on every batch and
its mirror image. Needs the ``sb3`` extra.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.running_mean_std import RunningMeanStd
from torch import nn

FLIPPED = ("roll",)
"""Features whose sign a left/right mirror flips (the hull's roll angle)."""


def mirror_of(names: Sequence[str]) -> tuple[list[int], list[int]]:
    """The mirror of an observation with these feature names: ``(index,
    flipped)`` with ``(M o)[i] = ± o[index[i]]``, negative for the positions
    in ``flipped``. A feature's partner is its name with ``left`` and
    ``right`` exchanged; a feature with neither is its own.

    Raises:
        ValueError: a side's feature has no partner on the other side.
    """
    position = {name: i for i, name in enumerate(names)}
    index = []
    for name in names:
        partner = "_".join({"left": "right", "right": "left"}.get(part, part) for part in name.split("_"))
        if partner not in position:
            raise ValueError(f"observation feature {name!r} has no mirror {partner!r}: cannot mirror this observation")
        index.append(position[partner])
    return index, [i for i, name in enumerate(names) if name in FLIPPED]


def _signs(size: int, flipped: Sequence[int]) -> np.ndarray:
    signs = np.ones(size)
    signs[list(flipped)] = -1.0
    return signs


class MirroredRunningMeanStd(RunningMeanStd):
    """``VecNormalize``'s observation statistics, kept mirror-symmetric:
    every update also sees the batch's mirror image, so a feature and its
    mirror get the same mean and variance (a flipped feature mean zero)."""

    def __init__(self, index: Sequence[int], flipped: Sequence[int], epsilon: float = 1e-4) -> None:
        super().__init__(epsilon=epsilon, shape=(len(index),))
        self.index = list(index)
        self.signs = _signs(len(index), flipped)

    def update(self, arr: np.ndarray) -> None:
        super().update(np.concatenate([arr, arr[:, self.index] * self.signs]))


def _mlp(inputs: int, widths: Sequence[int], activation: type[nn.Module]) -> tuple[nn.Sequential, int]:
    layers: list[nn.Module] = []
    for width in widths:
        layers += [nn.Linear(inputs, width), activation()]
        inputs = width
    return nn.Sequential(*layers), inputs


class _MirroredExtractor(nn.Module):
    """Latents for :class:`MirroredPolicy`: the actor's is ``[h(o), h(M o)]``
    (one half per side), the critic's ``g(o) + g(M o)``."""

    # Registered as buffers in __init__ (so that they follow the device).
    index: th.Tensor
    signs: th.Tensor

    def __init__(self, features: int, net_arch: Any, activation: type[nn.Module], index: Sequence[int],
                 flipped: Sequence[int]) -> None:
        super().__init__()
        if isinstance(net_arch, dict):
            pi_widths, vf_widths = net_arch.get("pi", []), net_arch.get("vf", [])
        else:
            pi_widths = vf_widths = list(net_arch)
        self.policy_net, side = _mlp(features, pi_widths, activation)
        self.value_net, self.latent_dim_vf = _mlp(features, vf_widths, activation)
        self.latent_dim_pi = 2 * side
        self.register_buffer("index", th.as_tensor(list(index), dtype=th.long))
        self.register_buffer("signs", th.as_tensor(_signs(len(index), flipped), dtype=th.float32))

    def _mirror(self, features: th.Tensor) -> th.Tensor:
        return features[:, self.index] * self.signs

    def forward(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)

    def forward_actor(self, features: th.Tensor) -> th.Tensor:
        return th.cat([self.policy_net(features), self.policy_net(self._mirror(features))], dim=1)

    def forward_critic(self, features: th.Tensor) -> th.Tensor:
        value: th.Tensor = self.value_net(features) + self.value_net(self._mirror(features))
        return value


class _PerSide(nn.Module):
    """One linear head applied to each side's half of the actor latent."""

    def __init__(self, side: int) -> None:
        super().__init__()
        self.head = nn.Linear(side, 1)

    def forward(self, latent: th.Tensor) -> th.Tensor:
        per_side: th.Tensor = self.head(latent.view(latent.shape[0], 2, -1))
        return per_side.view(latent.shape[0], 2)


class MirroredPolicy(ActorCriticPolicy):
    """PPO's actor-critic made left/right mirrored (see the module doc).

    Args:
        mirror: the observation's mirror as :func:`mirror_of` gives it:
            ``{"index": [...], "flipped": [...]}``.
        everything else: as ``ActorCriticPolicy`` (``net_arch``,
            ``activation_fn``, ``log_std_init``, ``ortho_init``, …), without
            ``use_sde``.
    """

    def __init__(self, observation_space: spaces.Space[Any], action_space: spaces.Space[Any], lr_schedule: Any, *,
                 mirror: dict[str, list[int]], **kwargs: Any) -> None:
        if not (isinstance(action_space, spaces.Box) and action_space.shape == (2,)):
            raise ValueError(f"a mirrored policy needs a (left, right) action, not {action_space}")
        if kwargs.get("use_sde"):
            raise ValueError("a mirrored policy does not take use_sde")
        if observation_space.shape is None:
            raise ValueError(f"a mirrored policy needs an observation of a fixed shape, not {observation_space}")
        size = int(np.prod(observation_space.shape))
        index, flipped = list(mirror["index"]), list(mirror.get("flipped", []))
        if sorted(index) != list(range(size)) or any(index[j] != i for i, j in enumerate(index)):
            raise ValueError(f"mirror index {index}: must be a pairing of the {size} observation features")
        self.mirror = {"index": index, "flipped": flipped}
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)

    def _build_mlp_extractor(self) -> None:
        # SB3 types the attribute as its MlpExtractor but uses only what
        # this provides too (forward_actor, forward_critic, the latent sizes).
        self.mlp_extractor = _MirroredExtractor(  # type: ignore[assignment]
            self.features_dim, self.net_arch, self.activation_fn, self.mirror["index"], self.mirror["flipped"]
        )

    def _build(self, lr_schedule: Any) -> None:
        super()._build(lr_schedule)
        # SB3 built a head mixing both sides' latents and a log-std per
        # action: replace them with a shared per-side head and one log-std.
        self.action_net = _PerSide(self.mlp_extractor.latent_dim_pi // 2)
        self.log_std = nn.Parameter(th.full((1,), float(self.log_std_init)))
        if self.ortho_init:
            self.action_net.apply(partial(self.init_weights, gain=0.01))
        # As SB3 builds it: the optimizer class takes `lr` though `Optimizer` is typed without it.
        self.optimizer = self.optimizer_class(  # type: ignore[call-arg]
            self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs
        )

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), "mirror": self.mirror}
