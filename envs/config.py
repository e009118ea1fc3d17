"""Typed configuration of the grasping world (frozen dataclasses; loaded from YAML by the runs)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

__all__ = ["CameraConfig", "ConditionConfig", "PlacementConfig", "WorldConfig"]


@dataclass(frozen=True)
class CameraConfig:
    """A fixed off-screen RGB camera looking at the workspace.

    The default view looks down at the objects' region from in front of the table, close
    enough that a 3.6 cm object spans about 12 of the 64 pixels and a centimetre of table
    about 3: the policy must find the object to a few millimetres, which a spatial softmax
    resolves to a fraction of a pixel. The gripper enters the frame in the last part of its
    descent and does not hide the object, which stays between the fingers from this side.
    """

    width: int = 64
    """Image width in pixels (Beltran-Hernandez et al.'s was 150; 64 trains the CNN about 5x
    faster here)."""
    height: int = 64
    """Image height in pixels."""
    eye: tuple[float, float, float] = (0.98, -0.50, 0.12)
    """Camera position in the robot base frame, metres."""
    target: tuple[float, float, float] = (0.68, -0.50, -0.16)
    """Point the camera looks at, metres."""
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    """Up vector of the image."""
    fov_deg: float = 35.0
    """Vertical field of view in degrees."""
    near: float = 0.05
    """Near clipping plane, metres."""
    far: float = 3.0
    """Far clipping plane, metres."""

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if not 8 <= value <= 1024:
                raise ValueError(f"camera.{name} must be in [8, 1024] pixels, got {value}")
        if not 1.0 < self.fov_deg < 170.0:
            raise ValueError(f"camera.fov_deg must be in (1, 170), got {self.fov_deg}")
        if not 0.0 < self.near < self.far:
            raise ValueError(f"camera needs 0 < near < far, got near={self.near} far={self.far}")


@dataclass(frozen=True)
class ConditionConfig:
    """One training or test condition: an object, its pose on the table and the arm's start."""

    object: str = "cube"
    """Object name (see ``envs.objects.OBJECTS``) or a path to an OBJ/STL/URDF file."""
    position: tuple[float, float] = (0.68, -0.50)
    """Object centre (x, y) on the table in the robot base frame, metres."""
    yaw: float = 0.0
    """Object yaw about the vertical axis, radians."""
    initial_joints: tuple[float, ...] | None = None
    """Right-arm start configuration (7 joint angles, rad); ``None`` uses the world's default."""
    posture_error: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Error (dx, dy in metres, dyaw in radians) of the object pose the grasp planner is given
    (Beltran-Hernandez et al. §IV-C robustness experiment); the object itself stays at
    ``position``/``yaw``."""
    size: float | None = None
    """The object's largest extent, metres; None: the world's ``object_size``."""

    def __post_init__(self) -> None:
        if self.initial_joints is not None and len(self.initial_joints) != 7:
            raise ValueError("condition.initial_joints needs 7 joint angles, got "
                             f"{len(self.initial_joints)}")
        values = (*self.position, self.yaw, *self.posture_error, *(self.initial_joints or ()),
                  *(() if self.size is None else (self.size,)))
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"condition for {self.object!r} has a non-finite number")


@dataclass(frozen=True)
class PlacementConfig:
    """Where each noisy rollout puts the object, and how wrong the planner's pose of it is.

    The default is GPS with privileged local controllers (Levine, Finn, Darrell, Abbeel 2016,
    §4): the object lies anywhere in a rectangle around its condition's position, and the
    grasp planner is given its pose with an error; the local controllers' state and the cost
    use the true posture, while the global policy observes the erroneous one, so the camera
    image carries what the posture lacks. The error is uniform in a box that holds
    Beltran-Hernandez et al.'s Table II offsets (up to 1.5 cm, 15°) inside its support, so every
    tested error, the largest included, is as likely in training as a small one.

    The preset ``exact`` (``placement: exact`` in a run config) is the training of
    Beltran-Hernandez et al. as first reproduced here: a 3 mm Gaussian jitter around each position
    and an exact posture.
    """

    region: tuple[float, float] = (0.06, 0.06)
    """Side lengths (x, y) of the rectangle, centred on each position, over which the
    placement is uniform, metres; (0, 0): at the position."""
    jitter: float = 0.0
    """Std of a Gaussian jitter added to the placement, metres."""
    posture_error: tuple[float, float] = (0.02, 0.02)
    """Half-widths (x, y) of the uniform error of the planner's object position, metres."""
    posture_error_yaw: float = 20.0
    """Half-width of the uniform error of the planner's object yaw, degrees."""

    PRESETS: ClassVar[dict[str, PlacementConfig]]

    def __post_init__(self) -> None:
        for name in ("region", "jitter", "posture_error", "posture_error_yaw"):
            values = getattr(self, name)
            for v in values if isinstance(values, tuple) else (values,):
                if not (math.isfinite(v) and v >= 0):
                    raise ValueError(f"placement.{name} must be finite and >= 0, got {values}")

    def draw(self, rng: np.random.Generator) -> tuple[np.ndarray, tuple[float, float, float]]:
        """One rollout's placement offset (x, y) in metres and posture error (dx, dy, dyaw rad).

        Every rollout makes the same four draws, zero-width or not, so the random stream does
        not depend on which of them are switched on.
        """
        offset = rng.uniform(-0.5, 0.5, 2) * np.asarray(self.region)
        offset += rng.normal(0.0, 1.0, 2) * self.jitter
        dx, dy = rng.uniform(-1.0, 1.0, 2) * np.asarray(self.posture_error)
        dyaw = math.radians(self.posture_error_yaw) * float(rng.uniform(-1.0, 1.0))
        return offset, (float(dx), float(dy), dyaw)

    @property
    def varies(self) -> bool:
        """True if rollouts differ in placement or posture error at all."""
        return any(v > 0 for v in (*self.region, self.jitter, *self.posture_error,
                                   self.posture_error_yaw))

    def without_error(self) -> PlacementConfig:
        """The same placements with an exact posture."""
        return dataclasses.replace(self, posture_error=(0.0, 0.0), posture_error_yaw=0.0)


PlacementConfig.PRESETS = {
    "region": PlacementConfig(),
    "exact": PlacementConfig(region=(0.0, 0.0), jitter=0.003, posture_error=(0.0, 0.0),
                             posture_error_yaw=0.0),
}


@dataclass(frozen=True)
class WorldConfig:
    """The grasping world: timing, object properties, gripper and episode phases."""

    control_hz: float = 40.0
    """Torque control rate (Beltran-Hernandez et al. §IV: 40 Hz)."""
    physics_hz: float = 240.0
    """Physics rate; ``physics_hz / control_hz`` substeps run inside each control step."""
    episode_steps: int = 100
    """Control steps of policy torques per episode (Beltran-Hernandez et al. §IV: 100)."""
    object_size: float = 0.036
    """Largest extent of every object, metres (Beltran-Hernandez et al. §IV-B: 3.6 cm)."""
    object_mass: float = 0.1
    """Object mass, kg."""
    object_friction: float = 1.0
    """Lateral friction of the objects."""
    finger_friction: float = 1.5
    """Lateral friction of the gripper's finger pads."""
    grip_force: float = 20.0
    """Force of each finger when the gripper closes, newtons."""
    close_seconds: float = 0.5
    """Duration of the gripper-closing phase after the policy's steps."""
    retract_seconds: float = 1.5
    """Duration of the retraction to the start pose, seconds."""
    hold_height: float = 0.05
    """After the retraction the object must be this far above its resting height, metres."""
    table_top: float = -0.18
    """Height of the table top in the robot base frame, metres."""
    default_joints: tuple[float, ...] = (0.45, -0.70, 0.0, 1.25, 0.0, 1.02, 0.45)
    """Right-arm start configuration when a condition does not give one, rad."""
    robot_visual: str = "simplified"
    """Robot geometry drawn by the camera: ``simplified`` (decimated, cached), ``full``
    (the DAE meshes; ~35x slower frames) or ``none``."""
    camera: CameraConfig = field(default_factory=CameraConfig)
    """The fixed workspace camera."""

    def __post_init__(self) -> None:
        if self.control_hz <= 0 or self.physics_hz <= 0:
            raise ValueError("world.control_hz and world.physics_hz must be positive")
        ratio = self.physics_hz / self.control_hz
        if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
            raise ValueError(f"world.physics_hz ({self.physics_hz}) must be a whole multiple of "
                             f"world.control_hz ({self.control_hz})")
        if self.episode_steps < 1:
            raise ValueError(f"world.episode_steps must be >= 1, got {self.episode_steps}")
        if not 0.005 < self.object_size <= 0.3:
            raise ValueError(f"world.object_size must be in (0.005, 0.3] m, got {self.object_size}")
        if not self.object_mass > 0:
            raise ValueError(f"world.object_mass must be positive, got {self.object_mass}")
        if not self.grip_force > 0:
            raise ValueError(f"world.grip_force must be positive, got {self.grip_force}")
        if len(self.default_joints) != 7:
            raise ValueError("world.default_joints needs 7 joint angles")
        if self.robot_visual not in ("simplified", "full", "none"):
            raise ValueError("world.robot_visual must be 'simplified', 'full' or 'none', got "
                             f"{self.robot_visual!r}")

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return round(self.physics_hz / self.control_hz)
