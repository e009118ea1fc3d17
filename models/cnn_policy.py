"""The visuomotor CNN policy of seed 002 §III-B (Fig. 2): image + robot state -> joint torques.

Architecture: the conv trunk (:class:`models.conv.ConvTrunk`: three conv layers of 32 filters
and a spatial softmax, 64 feature points), concatenated with the non-image input (robot state
``[q, q̇, eef, eef velocity]``, 32 numbers, and the grasp posture, 9 numbers), then two fully
connected layers of 40 ReLU units and a linear output of the 7 joint torques.

Flat observations. GPS samples store observations as flat arrays ``[T, dO]``; this module's
layout of one observation vector (see :meth:`CNNPolicy.forward_flat`) is::

    obs = [image pixels (3·H·W), state (state_dim)]

with the pixels float in [0, 1] in CHW order flattened (all of channel R row by row, then G,
then B), i.e. ``image.reshape(3 * H * W)`` of a (3, H, W) tensor, followed by the state.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from models.conv import ConvTrunk

__all__ = ["CNNPolicy", "CNNPolicyConfig", "flatten_observation"]

_CHANNELS = 3


@dataclass(frozen=True)
class CNNPolicyConfig:
    """Sizes of the CNN policy (defaults: seed 002 at the world's 64x64 camera)."""

    filters: int = 32
    """Filters in each of the three conv layers (64 feature-point numbers for 32)."""
    fc_units: tuple[int, ...] = (40, 40)
    """Units of the fully connected ReLU layers after the feature points."""
    image_size: int = 64
    """Side of the square input image, pixels (sets the flat observation layout)."""
    state_dim: int = 41
    """Non-image input: robot state (32) and grasp posture (9)."""
    action_dim: int = 7
    """Output: right-arm joint torques."""

    def __post_init__(self) -> None:
        if self.filters < 1 or self.state_dim < 0 or self.action_dim < 1:
            raise ValueError(f"bad CNNPolicyConfig sizes: {self}")
        if any(units < 1 for units in self.fc_units):
            raise ValueError(f"fc_units must be positive, got {self.fc_units}")
        if self.image_size < 23:  # 7x7/2 then two unpadded 5x5 need at least 23 pixels
            raise ValueError(f"image_size must be >= 23 pixels, got {self.image_size}")

    @property
    def image_numbers(self) -> int:
        """Numbers of one image in a flat observation, ``3 · image_size²``."""
        return _CHANNELS * self.image_size**2

    @property
    def observation_dim(self) -> int:
        """Length dO of a flat observation vector, image numbers plus ``state_dim``."""
        return self.image_numbers + self.state_dim


def flatten_observation(image: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
    """Flat observations ``[pixels (CHW), state]`` (B, 3·H·W + dS) of the layout in the module doc.

    Args:
        image: (B, 3, H, W) float images in [0, 1].
        state: (B, dS) non-image input.
    """
    return torch.cat((image.reshape(image.shape[0], -1), state), dim=1)


class CNNPolicy(nn.Module):
    """Spatial-softmax CNN policy; a plain ``nn.Module`` built from a :class:`CNNPolicyConfig`.

    The state input passes through a fixed normalisation ``(state − mean) / std`` kept in
    buffers (identity until :meth:`set_state_normalization` is called), so a saved state dict
    carries it; images are not normalised beyond the [0, 1] scaling.

    Args:
        config: Sizes of the network.
    """

    state_mean: torch.Tensor
    state_std: torch.Tensor

    def __init__(self, config: CNNPolicyConfig | None = None):
        super().__init__()
        self.config = cfg = config or CNNPolicyConfig()
        self.trunk = ConvTrunk(cfg.filters, in_channels=_CHANNELS)
        layers: list[nn.Module] = []
        width = self.trunk.out_features + cfg.state_dim
        for units in cfg.fc_units:
            layers += [nn.Linear(width, units), nn.ReLU()]
            width = units
        layers.append(nn.Linear(width, cfg.action_dim))
        self.head = nn.Sequential(*layers)
        self.register_buffer("state_mean", torch.zeros(cfg.state_dim))
        self.register_buffer("state_std", torch.ones(cfg.state_dim))

    def set_state_normalization(self, mean: torch.Tensor, std: torch.Tensor,
                                min_std: float = 1e-3) -> None:
        """Freeze the state normalisation to ``mean`` (dS,) and ``max(std, min_std)`` (dS,)."""
        dS = self.config.state_dim
        if tuple(mean.shape) != (dS,) or tuple(std.shape) != (dS,):
            raise ValueError(f"mean and std must have shape ({dS},), got "
                             f"{tuple(mean.shape)} and {tuple(std.shape)}")
        self.state_mean.copy_(mean)
        self.state_std.copy_(std.clamp_min(min_std))

    def feature_points(self, image: torch.Tensor) -> torch.Tensor:
        """Spatial-softmax feature points (B, 2·filters) in [-1, 1] of ``image`` (B, 3, H, W).

        Useful as extra state for the dynamics fit (Levine et al. 2016 §4.3).
        """
        return self.trunk(image)

    def forward(self, image: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """Torques (B, dU) for ``image`` (B, 3, H, W) float in [0, 1] and ``state`` (B, dS)."""
        if state.dim() != 2 or state.shape[1] != self.config.state_dim:
            raise ValueError(f"state must be (B, {self.config.state_dim}), got "
                             f"{tuple(state.shape)}")
        state = (state - self.state_mean) / self.state_std
        return self.head(torch.cat((self.trunk(image), state), dim=1))

    def forward_flat(self, obs: torch.Tensor) -> torch.Tensor:
        """Torques (B, dU) for flat observations ``obs`` (B, dO) of the module-doc layout.

        ``dO = 3·image_size² + state_dim`` (12329 at the defaults); the pixels come first in
        CHW order, the state last (see :func:`flatten_observation`).
        """
        cfg = self.config
        if obs.dim() != 2 or obs.shape[1] != cfg.observation_dim:
            raise ValueError(f"flat observations must be (B, {cfg.observation_dim}) = "
                             f"(B, 3·{cfg.image_size}² + {cfg.state_dim}), got "
                             f"{tuple(obs.shape)}")
        n = cfg.image_numbers
        image = obs[:, :n].reshape(-1, _CHANNELS, cfg.image_size, cfg.image_size)
        return self(image, obs[:, n:])

    def load_conv_from(self, source: nn.Module) -> None:
        """Copy the conv trunk (conv layers and spatial-softmax temperature) of ``source``.

        ``source`` is a pretrained :class:`models.distance_regressor.DistanceRegressor` (seed
        002 §III-B: its conv weights initialise the policy); any module with a matching
        ``trunk`` attribute works.

        Raises:
            ValueError: ``source`` has no ``trunk`` or its shapes differ.
        """
        trunk = getattr(source, "trunk", None)
        if not isinstance(trunk, ConvTrunk):
            raise ValueError(f"{type(source).__name__} has no ConvTrunk 'trunk' to copy")
        try:
            self.trunk.load_state_dict(trunk.state_dict())
        except RuntimeError as err:
            raise ValueError(f"conv trunk shapes differ: {err}") from err
