"""The regressor's simulated data set (Beltran-Hernandez et al. §III-B): image -> gripper, object.

Each sample is one camera frame of the grasping world with a primitive shape (cylinder, cube or
sphere), or a random compound shape (:mod:`envs.random_shapes`), at a random table pose and
the arm in a random configuration whose gripper is in view, labelled with ``[gripper 3
points (9), object 3 points (9)]`` in metres: the gripper's points are
``world.eef_points()``, the object's are its grasp posture (``world.target_points``, i.e.
:func:`envs.grasp_posture.grasp_posture`), the encodings the policy's state uses.

Arm configurations: a gripper target is drawn in a box above the table spanning the start
pose and the objects, pointing down with a random closing-axis yaw and a small tilt; IK from
the start pose gives the joints, plus a little joint noise; a draw whose gripper points leave
the image or go below the table top is redrawn.

Each image is a posed scene, not a settled one: the object is put at its resting pose and the
arm at its joints, with no physics step (:meth:`envs.world.GraspWorld.pose_scene`).
Generation is chunked and cached: chunk ``i`` of a data set is a function of the parameters and
``(seed, i)`` alone (its own RNG; every image sets all it shows, so any world renders it the
same), chunks render side by side in worker processes, each chunk is written atomically
to ``cache_dir("datasets")/distance-<key>/chunk-<i>.npz`` with ``key`` a hash of every parameter
and of the world config, so a killed run resumes where it stopped and the same seed gives the
same data set.
"""

from __future__ import annotations

import io
import math
import multiprocessing
import queue
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from envs.cache import cache_dir
from envs.config import CameraConfig, ConditionConfig, WorldConfig
from envs.grasp_posture import NOMINAL_GRIP_YAW
from envs.random_shapes import KINDS, SHAPES_VERSION, random_shapes
from envs.world import GraspWorld
from gps.utils.io import atomic_write_bytes
from gps.utils.keys import content_key
from gps.utils.log import log_line

__all__ = ["DistanceDataConfig", "DistanceDataset", "dataset_dir", "dataset_key",
           "generate_distance_dataset", "make_world", "render_chunk"]

_VERSION = 2  # bump when the sampling changes, so old caches are not reused


@dataclass(frozen=True)
class DistanceDataConfig:
    """Parameters of the distance-regressor data set (all of them key the cache)."""

    images: int = 2000
    """Number of samples (Beltran-Hernandez et al.: about 2000)."""
    camera: CameraConfig = field(default_factory=CameraConfig)
    """The camera that renders the frames (the policy's)."""
    seed: int = 0
    """Seed of the sampling; chunk ``i`` uses ``np.random.default_rng([seed, i])``."""
    chunk_size: int = 25
    """Samples per cached chunk file (the unit of resumption)."""
    objects: tuple[str, ...] = ("cylinder", "cube", "sphere")
    """Objects drawn uniformly, one per image."""
    object_center: tuple[float, float] = (0.68, -0.50)
    """Centre of the object positions (x, y), metres."""
    object_spread: float = 0.05
    """Object positions are uniform within ``object_center ± object_spread`` in x and y."""
    gripper_low: tuple[float, float, float] = (0.60, -0.60, 0.03)
    """Lower corner of the gripper-target box (x, y, height above the table top), metres."""
    gripper_high: tuple[float, float, float] = (0.80, -0.40, 0.22)
    """Upper corner of the gripper-target box, metres."""
    grip_yaw_range: float = math.pi / 2
    """Closing-axis yaw uniform within ``NOMINAL_GRIP_YAW ± grip_yaw_range``, radians."""
    tilt: float = 0.25
    """Gripper tilt from vertical, uniform per horizontal axis within ± this, radians."""
    joint_noise: float = 0.05
    """Uniform noise added to each IK joint angle, ± radians."""
    ik_iterations: int = 50
    """Iterations of PyBullet's IK per draw. The labels are the gripper's points where the
    arm ends up, so the IK need not converge; the joint noise moves the gripper by
    centimetres anyway."""
    view_margin: float = 0.9
    """Gripper points must project within this share of the image half-width (NDC)."""
    object_scale: tuple[float, float] = (1.0, 1.0)
    """Each image scales its object's size by a factor uniform in this range, in steps of
    0.05 (e.g. (0.7, 1.3)), so that the regressor cannot read depth from an apparent size
    it has always seen; (1, 1): every object at the world's size."""
    object_colors: Literal["own", "random"] = "random"
    """``own``: each object in its own colour. ``random``: a colour uniform in RGB per image
    (domain randomisation, Tobin et al., IROS 2017), so that the regressor finds the object
    by its shape and contrast rather than by the three training colours, which the unseen
    objects do not share."""
    random_shapes: int = 0
    """Random compound shapes (:mod:`envs.random_shapes`, seeded by ``seed``) added to the
    objects; 0: the ``objects`` alone."""
    random_shape_kind: str = "compound"
    """Which random shapes: one of ``envs.random_shapes.KINDS``."""
    random_shape_share: float = 0.5
    """With ``random_shapes``: share of the images that show one of them (uniformly), the rest
    showing the ``objects``."""

    def __post_init__(self) -> None:
        if self.images < 1 or self.chunk_size < 1 or self.ik_iterations < 1:
            raise ValueError(f"images, chunk_size and ik_iterations must be >= 1, got "
                             f"{self.images}, {self.chunk_size} and {self.ik_iterations}")
        if not self.objects:
            raise ValueError("objects must name at least one object")
        low, high = self.object_scale
        if not 0.2 <= low <= high <= 3.0:
            raise ValueError(f"object_scale must be 0.2 <= low <= high <= 3, got "
                             f"{self.object_scale}")
        if self.random_shapes < 0 or not 0.0 <= self.random_shape_share <= 1.0:
            raise ValueError(f"random_shapes must be >= 0 and random_shape_share in [0, 1], "
                             f"got {self.random_shapes} and {self.random_shape_share}")
        if self.random_shape_kind not in KINDS:
            raise ValueError(f"random_shape_kind must be one of {KINDS}, got "
                             f"{self.random_shape_kind!r}")
        if self.object_colors not in ("own", "random"):
            raise ValueError(f"object_colors must be 'own' or 'random', got "
                             f"{self.object_colors!r}")

    @property
    def chunks(self) -> int:
        """Number of chunk files."""
        return -(-self.images // self.chunk_size)

    @property
    def pool(self) -> tuple[str, ...]:
        """Every object an image may show: ``objects``, then the random shapes' URDF paths."""
        return self.objects + random_shapes(self.random_shapes, self.seed,
                                            kind=self.random_shape_kind)

    def world_config(self) -> WorldConfig:
        """The world whose camera renders the images."""
        return WorldConfig(camera=self.camera)


class DistanceDataset(NamedTuple):
    """Samples of the distance regressor; N images of side S."""

    images: np.ndarray
    """(N, S, S, 3) uint8 camera frames."""
    labels: np.ndarray
    """(N, 18) float64: gripper 3 points (9), then object grasp-posture 3 points (9), metres."""
    joints: np.ndarray
    """(N, 7) right-arm joint angles of each image, radians."""
    objects: np.ndarray
    """(N,) int index into ``DistanceDataConfig.pool`` (the objects, then the random shapes)."""
    poses: np.ndarray
    """(N, 3) object pose (x, y, yaw), metres and radians."""


def make_world(config: DistanceDataConfig) -> GraspWorld:
    """The world that renders ``config``'s images (its pool's objects load as they appear)."""
    return GraspWorld(config.world_config(), [ConditionConfig(config.pool[0])])


def dataset_key(config: DistanceDataConfig) -> str:
    """Hash (16 hex digits) of every parameter of ``config`` and of its world config."""
    return content_key({"version": _VERSION, "shapes": SHAPES_VERSION, "data": asdict(config),
                        "world": repr(config.world_config())})


def dataset_dir(config: DistanceDataConfig, root: Path | None = None) -> Path:
    """Cache folder of ``config``'s chunks, under ``root`` or ``cache_dir("datasets")``."""
    return (root or cache_dir("datasets")) / f"distance-{dataset_key(config)}"


def generate_distance_dataset(config: DistanceDataConfig, root: Path | None = None,
                              progress: bool = True, workers: int = 1) -> DistanceDataset:
    """Load ``config``'s data set from the cache, generating the chunks that are missing.

    Args:
        config: Data-set parameters.
        root: Cache root (default ``cache_dir("datasets")``).
        progress: Show a tqdm bar over the images.
        workers: Processes that render the missing chunks side by side, each with its own
            world; the data set does not depend on it.

    Returns:
        The whole data set, chunks concatenated in order.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    folder = dataset_dir(config, root)
    paths = [folder / f"chunk-{i:04d}.npz" for i in range(config.chunks)]
    missing = [i for i, path in enumerate(paths) if not path.exists()]
    todo = sum(_chunk_length(config, i) for i in missing)
    if missing:
        log_line(f"distance data set: rendering {todo} of {config.images} images into "
                 f"{folder}" + (f" with {min(workers, len(missing))} workers"
                                if workers > 1 and len(missing) > 1 else ""))
    tic = time.perf_counter()
    bar = tqdm(total=config.images, initial=config.images - todo, desc="distance data set",
               unit="img", disable=None if progress else True)
    for i, chunk in _render_chunks(config, missing, workers, bar):
        buffer = io.BytesIO()
        np.savez(buffer, **chunk._asdict())
        atomic_write_bytes(paths[i], buffer.getvalue())
    bar.close()
    if missing:
        log_line(f"distance data set: done in {time.perf_counter() - tic:.0f} s")
    parts = []
    for path in paths:
        with np.load(path, allow_pickle=False) as data:
            parts.append(DistanceDataset(*(data[name] for name in DistanceDataset._fields)))
    return DistanceDataset(*(np.concatenate(field) for field in zip(*parts, strict=True)))


def _chunk_length(config: DistanceDataConfig, index: int) -> int:
    return min(config.chunk_size, config.images - index * config.chunk_size)


def _render_chunks(config: DistanceDataConfig, indices: list[int], workers: int, bar: tqdm
                   ) -> Iterator[tuple[int, DistanceDataset]]:
    """``(i, chunk i)`` for each index, rendered by this process and ``workers − 1`` others.

    The processes take the next chunk from one shared counter, so this process renders from
    the start while the others are still starting, and a slow process takes fewer chunks.
    Chunks come in the order they are finished.

    Raises:
        RuntimeError: A worker process failed (its error is in the message) or died.
    """
    if not indices:
        return
    helpers = min(workers, len(indices)) - 1
    ctx = multiprocessing.get_context("spawn")
    counter = ctx.Value("i", 0)
    results = ctx.Queue()
    processes = [ctx.Process(target=_worker, args=(config, indices, counter, results),
                             daemon=True) for _ in range(helpers)]
    for process in processes:
        process.start()
    world = make_world(config)
    pending = len(indices)
    try:
        while (k := _next(counter, len(indices))) is not None:
            yield indices[k], render_chunk(config, indices[k], world, bar.update)
            pending -= 1
            while pending and not results.empty():
                yield _received(results.get(), bar)
                pending -= 1
        while pending:
            try:
                yield _received(results.get(timeout=5.0), bar)
                pending -= 1
            except queue.Empty:
                if not any(process.is_alive() for process in processes):
                    raise RuntimeError("a data-set worker process died before it finished "
                                       "its chunks") from None
    finally:
        world.close()
        for process in processes:
            process.terminate()
            process.join()


def _next(counter: Any, total: int) -> int | None:
    """The next unclaimed position in the chunk list, or None when all are claimed."""
    with counter.get_lock():
        k = counter.value
        if k >= total:
            return None
        counter.value = k + 1
        return k


def _received(message: tuple[str, Any], bar: tqdm) -> tuple[int, DistanceDataset]:
    kind, payload = message
    if kind == "error":
        raise RuntimeError(f"a data-set worker process failed:\n{payload}")
    bar.update(len(payload[1].images))
    return payload


def _worker(config: DistanceDataConfig, indices: list[int], counter: Any,
            results: Any) -> None:
    """A helper process: render the chunks it claims and send them back."""
    try:
        world = make_world(config)
        while (k := _next(counter, len(indices))) is not None:
            results.put(("chunk", (indices[k], render_chunk(config, indices[k], world))))
        world.close()
    except Exception:  # noqa: BLE001 - the parent re-raises it with the traceback
        results.put(("error", traceback.format_exc()))


def render_chunk(config: DistanceDataConfig, index: int, world: GraspWorld,
                 rendered: Callable[[int], object] | None = None) -> DistanceDataset:
    """Chunk ``index`` of ``config``'s data set, rendered in ``world`` (from :func:`make_world`).

    The chunk depends on ``(config, index)`` alone: its own generator
    ``default_rng([seed, index])``, and every image sets all that it shows (object, pose,
    colour, arm), so a world that rendered other chunks before gives the same images.

    Args:
        config: Data-set parameters.
        index: Chunk index.
        world: The world to render in.
        rendered: Called with 1 after every image (a progress bar's ``update``).
    """
    rng = np.random.default_rng([config.seed, index])
    n = _chunk_length(config, index)
    pool = config.pool
    height, width = config.camera.height, config.camera.width
    out = DistanceDataset(np.zeros((n, height, width, 3), np.uint8), np.zeros((n, 18)),
                          np.zeros((n, 7)), np.zeros(n, np.int64), np.zeros((n, 3)))
    for k in range(n):
        if config.random_shapes and rng.random() < config.random_shape_share:
            obj = len(config.objects) + int(rng.integers(config.random_shapes))
        else:
            obj = int(rng.integers(len(config.objects)))
        xy = np.asarray(config.object_center) + rng.uniform(-1, 1, 2) * config.object_spread
        yaw = float(rng.uniform(-math.pi, math.pi))
        size = None
        if config.object_scale[0] < config.object_scale[1]:
            scale = round(round(float(rng.uniform(*config.object_scale)) / 0.05) * 0.05, 2)
            size = world.config.object_size * scale
        color = None
        if config.object_colors == "random":
            r, g, b = rng.uniform(0.05, 1.0, 3)
            color = (float(r), float(g), float(b), 1.0)
        target = world.pose_scene(ConditionConfig(pool[obj], position=(float(xy[0]),
                                                                       float(xy[1])),
                                                  yaw=yaw, size=size), color)
        q = _sample_arm(world, config, rng)
        world.robot.reset_joints(q)
        out.images[k] = world.render()
        out.labels[k] = np.concatenate([world.eef_points(), target])
        out.joints[k], out.objects[k], out.poses[k] = q, obj, (*xy, yaw)
        if rendered is not None:
            rendered(1)
    return out


def _sample_arm(world: GraspWorld, config: DistanceDataConfig,
                rng: np.random.Generator) -> np.ndarray:
    """Random arm joints (7,) whose gripper points are in view and above the table.

    Raises:
        RuntimeError: No such configuration in 100 draws (the box or margin is wrong).
    """
    robot = world.robot
    q0 = world.conditions[world.condition].initial_joints
    low, high = np.asarray(config.gripper_low), np.asarray(config.gripper_high)
    table_top = world.config.table_top
    for _ in range(100):
        target = rng.uniform(low, high) + (0.0, 0.0, table_top)
        grip_yaw = NOMINAL_GRIP_YAW + rng.uniform(-1, 1) * config.grip_yaw_range
        y_axis = np.array([math.cos(grip_yaw), math.sin(grip_yaw), 0.0])
        z_axis = np.array([0.0, 0.0, -1.0])
        down = np.column_stack([np.cross(y_axis, z_axis), y_axis, z_axis])
        tilt = Rotation.from_rotvec([*rng.uniform(-1, 1, 2) * config.tilt, 0.0]).as_matrix()
        robot.reset_joints(q0)  # IK starts from the same joints every draw
        q = robot.inverse_kinematics(target, tilt @ down, rest=q0,
                                       iterations=config.ik_iterations)
        q = np.clip(q + rng.uniform(-1, 1, 7) * config.joint_noise, robot.lower, robot.upper)
        robot.reset_joints(q)
        points = world.eef_points().reshape(3, 3)
        if points[:, 2].min() > table_top + 0.005 and _in_view(world, points, config.view_margin):
            return q
    raise RuntimeError("no arm configuration with the gripper in view in 100 draws; "
                       "check DistanceDataConfig.gripper_low/high and the camera")


def _in_view(world: GraspWorld, points: np.ndarray, margin: float) -> bool:
    """True if all ``points`` (n, 3) project inside ``margin`` of the camera's image (NDC)."""
    view = np.asarray(world.camera.view).reshape(4, 4).T  # PyBullet matrices are column-major
    projection = np.asarray(world.camera.projection).reshape(4, 4).T
    clip = projection @ view @ np.column_stack([points, np.ones(len(points))]).T
    if np.any(clip[3] <= 0):
        return False
    ndc = clip[:2] / clip[3]
    return bool(np.all(np.abs(ndc) < margin))
