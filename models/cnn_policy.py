"""The visuomotor CNN policy (Beltran-Hernandez et al. §III-B, Fig. 2): image + state -> torques.

Architecture: the conv trunk (:class:`models.conv.ConvTrunk`: three conv layers of 32 filters
and a spatial softmax, 64 feature points), concatenated with the non-image input (robot state
``[q, q̇, eef, eef velocity]``, 32 numbers, and the grasp posture, 9 numbers), then two fully
connected layers of 40 ReLU units and a linear output of the 7 joint torques.

With ``object_points`` the feature points also pass through an object head shaped like the
distance regressor's (a fully connected ELU layer and a linear read-out of the object's 3
posture points), initialised from the pretrained regressor with the trunk. From its estimate
``p̂`` the network forms the gripper's 3 points relative to the object it sees,
``eef − p̂`` (metres, in units of :data:`RELATIVE_SCALE`), the image's counterpart of the
state's ``eef − posture``, and feeds both it and the standardised estimate to the fully
connected layers with the state. The local controllers act on the gripper's position relative
to the true object, so this input is what a policy that corrects a wrong posture needs; the
network would otherwise have to discover the feature points' geometry from the few dozen
placements one S-step sees.

The state layout this needs: ``[q (7), q̇ (7), eef (9), eef velocity (9), posture (9)]`` with
``eef`` relative to the posture (``state_dim`` 41), or ``[q, q̇, eef, eef velocity]`` with
``eef`` absolute and no posture (``state_dim`` 32).

Flat observations. GPS samples store observations as flat arrays ``[T, dO]``; this module's
layout of one observation vector (see :meth:`CNNPolicy.forward_flat`) is::

    obs = [image pixels (3·H·W), state (state_dim)]

with the pixels float in [0, 1] in CHW order flattened (all of channel R row by row, then G,
then B), i.e. ``image.reshape(3 * H * W)`` of a (3, H, W) tensor, followed by the state.
"""

from __future__ import annotations

import typing
from dataclasses import dataclass

import torch
from torch import nn

from models.conv import ConvTrunk

__all__ = ["CNNPolicy", "CNNPolicyConfig", "flatten_observation"]

_CHANNELS = 3
_OBJECT_POINTS = 9
"""The object head's outputs: the object's 3 posture points, standardised."""
RELATIVE_SCALE = 0.05
"""Metres per unit of the gripper-to-estimated-object input (the scale of an approach)."""


@dataclass(frozen=True)
class CNNPolicyConfig:
    """Sizes of the CNN policy (defaults: Beltran-Hernandez et al.'s, for a 64x64 camera)."""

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
    object_points: bool = False
    """Feed an estimate of the object's 3 posture points (9 numbers, from the feature points)
    to the fully connected layers (see the module docstring)."""
    eef_columns: tuple[int, int] | None = None
    """(start, stop) of the gripper's 3 points in the state input (``envs.layout``), relative
    to the posture when ``posture_columns`` is set, else absolute; ``object_points`` needs
    them."""
    posture_columns: tuple[int, int] | None = None
    """(start, stop) of the observed grasp posture's 3 points in the state input; None: no
    posture input."""
    object_hidden: int = 64
    """Width of the object head's hidden ELU layer (the distance regressor's)."""
    fc_feature_points: bool = True
    """Feed the feature points themselves to the fully connected layers. False (needs
    ``object_points``): only the object estimate, the gripper relative to it and the state,
    so an object whose feature points differ from the training shapes' reaches the fully
    connected layers only through the object head's estimate."""

    def __post_init__(self) -> None:
        if self.filters < 1 or self.state_dim < 0 or self.action_dim < 1:
            raise ValueError(f"bad CNNPolicyConfig sizes: {self}")
        if any(units < 1 for units in self.fc_units):
            raise ValueError(f"fc_units must be positive, got {self.fc_units}")
        if not (self.fc_feature_points or self.object_points):
            raise ValueError("fc_feature_points=False needs object_points: the fully connected "
                             "layers would not see the image at all")
        for name in ("eef_columns", "posture_columns"):
            columns = getattr(self, name)
            if columns is not None and not (0 <= columns[0] and columns[1] - columns[0]
                                            == _OBJECT_POINTS and columns[1] <= self.state_dim):
                raise ValueError(f"{name} must be 9 columns of the state input (state_dim "
                                 f"{self.state_dim}), got {columns}")
        if self.object_points and self.eef_columns is None:
            raise ValueError("object_points needs eef_columns: the gripper's points in the "
                             "state input")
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
    object_mean: torch.Tensor
    object_std: torch.Tensor

    def __init__(self, config: CNNPolicyConfig | None = None):
        super().__init__()
        self.config = cfg = config or CNNPolicyConfig()
        self.trunk = ConvTrunk(cfg.filters, in_channels=_CHANNELS)
        self.object_head: nn.Sequential | None = None
        if cfg.object_points:
            self.object_head = nn.Sequential(
                nn.Linear(self.trunk.out_features, cfg.object_hidden), nn.ELU(),
                nn.Linear(cfg.object_hidden, _OBJECT_POINTS))
        layers: list[nn.Module] = []
        width = cfg.state_dim + (self.trunk.out_features if cfg.fc_feature_points else 0)
        width += 2 * _OBJECT_POINTS if cfg.object_points else 0
        for units in cfg.fc_units:
            layers += [nn.Linear(width, units), nn.ReLU()]
            width = units
        layers.append(nn.Linear(width, cfg.action_dim))
        self.head = nn.Sequential(*layers)
        self.register_buffer("state_mean", torch.zeros(cfg.state_dim))
        self.register_buffer("state_std", torch.ones(cfg.state_dim))
        self.register_buffer("object_mean", torch.zeros(_OBJECT_POINTS))
        self.register_buffer("object_std", torch.ones(_OBJECT_POINTS))

    def set_state_normalization(self, mean: torch.Tensor, std: torch.Tensor,
                                min_std: float = 1e-3) -> None:
        """Freeze the state normalisation to ``mean`` (dS,) and ``std`` (dS,).

        An entry whose ``std`` is below ``min_std`` (constant in the data, e.g. the posture's
        height when every training object has the same) gets std = ∞: it normalises to 0
        whatever its value, as it did in training, instead of being amplified by
        ``1/min_std`` when it changes at test time.
        """
        dS = self.config.state_dim
        if tuple(mean.shape) != (dS,) or tuple(std.shape) != (dS,):
            raise ValueError(f"mean and std must have shape ({dS},), got "
                             f"{tuple(mean.shape)} and {tuple(std.shape)}")
        self.state_mean.copy_(mean)
        self.state_std.copy_(torch.where(std < min_std, torch.inf, std))

    def feature_points(self, image: torch.Tensor) -> torch.Tensor:
        """Spatial-softmax feature points (B, 2·filters) in [-1, 1] of ``image`` (B, 3, H, W).

        Useful as extra state for the dynamics fit (Levine et al. 2016 §4.3).
        """
        return self.trunk(image)

    def forward(self, image: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """Torques (B, dU) for ``image`` (B, 3, H, W) float in [0, 1] and ``state`` (B, dS)."""
        return self.decode(self.encode(image, state))

    @property
    def vision_frozen(self) -> bool:
        """True if no parameter before the fully connected layers is trained."""
        vision = [self.trunk] + ([self.object_head] if self.object_head is not None else [])
        return not any(p.requires_grad for m in vision for p in m.parameters())

    def encode(self, image: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """The fully connected layers' input before the state's normalisation, (B, dZ).

        ``[feature points, object estimate, gripper relative to it, state]``, the state last
        and unchanged: a trainer may cache this for a frozen trunk and still perturb the
        state columns (see :meth:`decode`).
        """
        if state.dim() != 2 or state.shape[1] != self.config.state_dim:
            raise ValueError(f"state must be (B, {self.config.state_dim}), got "
                             f"{tuple(state.shape)}")
        features = self.trunk(image)
        parts = [features] if self.config.fc_feature_points else []
        if self.object_head is not None:
            estimate = self.object_head(features)
            cfg = self.config
            assert cfg.eef_columns is not None
            eef = state[:, slice(*cfg.eef_columns)]
            if cfg.posture_columns is not None:
                eef = eef + state[:, slice(*cfg.posture_columns)]
            relative = eef - (estimate * self.object_std + self.object_mean)
            parts += [estimate, relative / RELATIVE_SCALE]
        parts.append(state)
        return torch.cat(parts, dim=1)

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        """Torques (B, dU) from :meth:`encode`'s output: normalise the state, then the FC layers."""
        d = self.config.state_dim
        state = (z[:, z.shape[1] - d:] - self.state_mean) / self.state_std
        return self.head(torch.cat((z[:, :z.shape[1] - d], state), dim=1))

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
        # pixels are data: no gradient flows into them (the weights still get theirs), so a
        # derivative in the state, as the policy linearisation takes, skips the conv layers
        image = obs[:, :n].detach().reshape(-1, _CHANNELS, cfg.image_size, cfg.image_size)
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

    def load_object_head_from(self, source: nn.Module, rows: slice) -> None:
        """Copy a regressor's head into the object head, keeping its read-out rows ``rows``.

        ``source.head`` is the distance regressor's ``[Linear, ELU, Linear]``; ``rows`` picks
        the 9 outputs that are the object's posture points (which depends on the targets the
        regressor was trained on); the regressor's target mean and std of those rows become
        the scale that turns the head's standardised output into metres.

        Raises:
            ValueError: This policy has no object head, or the shapes differ.
        """
        if self.object_head is None:
            raise ValueError("this CNNPolicy has no object head (object_points is False)")
        head = getattr(source, "head", None)
        if not isinstance(head, nn.Sequential) or len(head) != 3:
            raise ValueError(f"{type(source).__name__} has no [Linear, ELU, Linear] 'head'")
        layers = (head[0], head[2], self.object_head[0], self.object_head[2])
        if not all(isinstance(layer, nn.Linear) for layer in layers):
            raise ValueError("object heads must be [Linear, ELU, Linear]")
        hidden, readout, mine_hidden, mine_readout = typing.cast(tuple[nn.Linear, ...], layers)
        if hidden.weight.shape != mine_hidden.weight.shape or \
                readout.weight[rows].shape != mine_readout.weight.shape:
            raise ValueError(f"object head shapes differ: {tuple(hidden.weight.shape)} / "
                             f"{tuple(readout.weight[rows].shape)}")
        with torch.no_grad():
            mine_hidden.weight.copy_(hidden.weight)
            mine_hidden.bias.copy_(hidden.bias)
            mine_readout.weight.copy_(readout.weight[rows])
            mine_readout.bias.copy_(readout.bias[rows])
            for mine, theirs in (("object_mean", "target_mean"), ("object_std", "target_std")):
                buffer = getattr(source, theirs, None)
                if isinstance(buffer, torch.Tensor):
                    getattr(self, mine).copy_(buffer[rows])
