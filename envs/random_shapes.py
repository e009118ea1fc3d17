"""Random shapes: objects the distance regressor sees so that it learns shape, not three.

Tobin et al. ("Domain randomization and generative models for robotic grasping", IROS 2018,
§III-A) train grasping on procedurally generated objects, unions of random convex primitives,
so that what is learnt transfers to real objects. We use the same idea for the regressor's
images (Beltran-Hernandez et al. §III-B pretrain the policy's conv layers on the three
primitives alone): a regressor that has only seen a 3.6 cm cube, cylinder and sphere reads an
object's position from cues that hold for those three (the height of its blob in the image, its
outline) and misplaces a lower or irregular object by a centimetre or more.

Two kinds (:data:`KINDS`). A ``compound`` shape is one URDF link of one to three primitives
(boxes, cylinders, spheres) of random sizes, offsets and yaws, standing on its first part's
flat bottom. A ``blob`` follows Tobin et al.'s recipe (unions of random convex polytopes)
more closely: a chain of two to six convex hulls of random points, each overlapping an
earlier one, flat or tall, thin or round, with much of its bounding box empty (one OBJ of
convex parts, which PyBullet collides as a compound of hulls). Both are written once to the
disk cache. Loaded like any URDF object (:mod:`envs.objects`), a shape is scaled to the
world's object size, set down in the pose it rests in, and its grasp posture is the
planner's top grasp over its bounding box, the same rule as for every object brought by a
user.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from envs.cache import cache_dir
from gps.utils.io import atomic_write_text

__all__ = ["KINDS", "SHAPES_VERSION", "random_blob_urdf", "random_shape_urdf", "random_shapes"]

KINDS = ("compound", "blob", "mixed")
"""Kinds of :func:`random_shapes`: compound primitives, blobs of hulls, or both alternating."""

SHAPES_VERSION = 2
"""Bumped when the shape distribution changes, so that old files and data sets are not reused."""
_FOOTPRINT = (0.5, 1.0)
"""Range of the first part's box sides and cylinder diameter (the loader rescales the whole
shape so that its largest extent is the object size: only ratios matter)."""
_HEIGHT = (0.2, 1.0)
"""Range of the first part's height: from flat (a nut, a lid) to as tall as it is wide."""
_PART_SIZE = (0.2, 0.8)
"""Range of a later part's box sides, cylinder length and sphere or cylinder diameter."""
_LIFT = 0.02
"""Height of the later parts' bottoms above the ground: the first part alone touches it, so
the shape stands on one flat face (several coplanar faces make Bullet's contacts rock)."""
_OFFSET = 0.35
"""Later parts' centres lie within ± this of the first part's in x and y (same units)."""


def random_shape_urdf(rng: np.random.Generator, name: str = "random_shape") -> str:
    """A URDF (text) of one link made of 1–3 random primitives standing on the ground.

    The first part is a box or an upright cylinder (a flat bottom to stand on); each later
    part is a box, an upright or lying cylinder or a sphere, offset within :data:`_OFFSET` of
    it; the first part stands on the ground, the others just above it (:data:`_LIFT`), each
    with a random yaw. The first part's footprint and height are uniform in
    :data:`_FOOTPRINT` and :data:`_HEIGHT`, the later parts' sizes in :data:`_PART_SIZE`.
    Draws whose parts' volume centre is not over the first part's footprint, which would not
    stand as solid bodies, are redrawn. The file has no ``<inertial>``, so PyBullet puts the
    centre of mass at the link origin, the first part's bottom centre, and every shape stands.
    """
    while True:
        parts = [_random_part(rng, first=True)]
        parts += [_random_part(rng, first=False) for _ in range(int(rng.integers(0, 3)))]
        if _stands(parts):
            break
    body = "".join(
        f"    <{tag}><origin xyz=\"{x:.4f} {y:.4f} {(k > 0) * _LIFT + height / 2:.4f}\" "
        f"rpy=\"{roll:.4f} 0 {yaw:.4f}\"/><geometry>{geometry}</geometry></{tag}>\n"
        for k, (geometry, x, y, height, roll, yaw, _, _) in enumerate(parts)
        for tag in ("visual", "collision"))
    return (f'<?xml version="1.0"?>\n<robot name="{name}">\n  <link name="base">\n'
            f"{body}  </link>\n</robot>\n")


_Part = tuple[str, float, float, float, float, float, float, tuple[float, float] | None]
"""(geometry XML, x, y, height, roll, yaw, volume, footprint half sides or None)."""


def _random_part(rng: np.random.Generator, first: bool) -> _Part:
    """One primitive: its URDF geometry, centre (x, y), height, roll, yaw and volume."""
    kinds = ["box", "cylinder"] if first else ["box", "cylinder", "lying", "sphere"]
    kind = str(rng.choice(kinds))
    if first:
        a, c = rng.uniform(*_FOOTPRINT, 2)
        b = rng.uniform(*_HEIGHT)  # the box's or the upright cylinder's height
        if kind == "box":
            b, c = c, b
    else:
        a, b, c = rng.uniform(*_PART_SIZE, 3)
    x, y = (0.0, 0.0) if first else rng.uniform(-_OFFSET, _OFFSET, 2)
    yaw = float(rng.uniform(-math.pi, math.pi))
    if kind == "box":
        return (f'<box size="{a:.4f} {b:.4f} {c:.4f}"/>', x, y, c, 0.0, yaw, a * b * c,
                (a / 2, b / 2))
    if kind in ("cylinder", "lying"):
        geometry = f'<cylinder radius="{a / 2:.4f}" length="{b:.4f}"/>'
        volume = math.pi * a * a / 4 * b
        if kind == "lying":
            return geometry, x, y, a, math.pi / 2, yaw, volume, None
        return geometry, x, y, b, 0.0, yaw, volume, (a / 2 / math.sqrt(2),) * 2
    return f'<sphere radius="{a / 2:.4f}"/>', x, y, a, 0.0, yaw, math.pi * a**3 / 6, None


def _stands(parts: list[_Part]) -> bool:
    """True if the parts' centre of mass lies well inside the first part's footprint.

    The footprint is the first part's bottom rectangle (a cylinder's inscribed square), shrunk
    to 80 %; overlapping volumes count twice, which only moves the estimate towards the
    larger parts.
    """
    volumes = np.array([part[6] for part in parts])
    centres = np.array([part[1:3] for part in parts])
    com = volumes @ centres / volumes.sum()
    yaw, half = parts[0][5], parts[0][7]
    assert half is not None  # the first part has a flat bottom
    local = np.array([[math.cos(yaw), math.sin(yaw)], [-math.sin(yaw), math.cos(yaw)]]) @ com
    return bool(np.all(np.abs(local) < 0.8 * np.asarray(half)))


_BLOB_PARTS = (2, 6)
"""Range of a blob's number of convex parts."""
_BLOB_POINTS = 12
"""Random points per part (its convex hull is the part)."""
_BLOB_PART_SIZE = (0.15, 0.6)
"""Range of a part's three semi-axes (the loader rescales the blob: only ratios matter)."""
_BLOB_FLATTEN = (0.3, 1.0)
"""Range of the factor on every part's height: one draw per blob, from flat to round."""


def random_blob_urdf(rng: np.random.Generator, mesh_file: Path,
                     name: str = "random_blob") -> str:
    """A URDF (text) of a blob, its convex parts written to ``mesh_file`` (OBJ).

    Each part is the convex hull of :data:`_BLOB_POINTS` points drawn in an ellipsoid of
    semi-axes uniform in :data:`_BLOB_PART_SIZE`, the height scaled by the blob's factor in
    :data:`_BLOB_FLATTEN`; each later part's centre is a random step of about one part size
    from a random earlier part's, so the parts overlap and make one body, which branches.
    Every point below the first part's centre is raised to it: the blob stands on a flat
    base, and draws whose centre of mass is not well inside that base are redrawn, so that
    it stands as it is drawn (the world refuses objects that tip).
    """
    import trimesh

    from envs.meshes import write_obj

    while True:
        flatten = rng.uniform(*_BLOB_FLATTEN)
        centres = [np.zeros(3)]
        clouds = []
        for k in range(int(rng.integers(_BLOB_PARTS[0], _BLOB_PARTS[1] + 1))):
            axes = rng.uniform(*_BLOB_PART_SIZE, 3) * np.array([1.0, 1.0, flatten])
            if k:
                direction = rng.standard_normal(3) * np.array([1.0, 1.0, flatten])
                step = direction / np.linalg.norm(direction) * rng.uniform(0.5, 1.0) * axes.max()
                centres.append(centres[int(rng.integers(len(centres)))] + step)
            points = rng.standard_normal((_BLOB_POINTS, 3))
            points *= rng.uniform(0.0, 1.0, (_BLOB_POINTS, 1)) ** (1 / 3) / np.linalg.norm(
                points, axis=1, keepdims=True)
            cloud = centres[-1] + points * axes
            cloud[:, 2] = np.maximum(cloud[:, 2], 0.0)
            clouds.append(cloud)
        with np.errstate(invalid="ignore", divide="ignore"):  # a flat part has no volume
            parts = [trimesh.convex.convex_hull(cloud) for cloud in clouds]
            solid = all(part.volume > 1e-6 for part in parts)
        if solid and _blob_stands(parts):
            break
    write_obj(mesh_file, parts)
    geometry = f'<geometry><mesh filename="{mesh_file.name}"/></geometry>'
    return (f'<?xml version="1.0"?>\n<robot name="{name}">\n  <link name="base">\n'
            f"    <visual>{geometry}</visual>\n    <collision>{geometry}</collision>\n"
            "  </link>\n</robot>\n")


def _blob_stands(parts: list) -> bool:
    """True if the parts' centre of mass lies inside their base (at z = 0) shrunk to 80 %."""
    from scipy.spatial import ConvexHull, QhullError

    volumes = np.array([part.volume for part in parts])
    com = volumes @ np.array([part.center_mass[:2] for part in parts]) / volumes.sum()
    base = np.concatenate([part.vertices[np.abs(part.vertices[:, 2]) < 1e-9, :2]
                           for part in parts])
    if len(base) < 3:
        return False
    base = base.mean(axis=0) + 0.8 * (base - base.mean(axis=0))
    try:
        hull = ConvexHull(base)
    except QhullError:  # a degenerate (line-like) base
        return False
    return bool(np.all(hull.equations[:, :2] @ com + hull.equations[:, 2] < 0.0))


def random_shapes(count: int, seed: int = 0, root: Path | None = None,
                  kind: str = "compound") -> tuple[str, ...]:
    """Paths of ``count`` random shapes (URDF files), written to the cache on first use.

    Shape ``i`` is a function of ``(seed, kind, i)`` alone, so the same seed gives the same
    shapes and a longer list starts with a shorter one's; ``mixed`` alternates a compound
    shape and a blob.
    """
    if count < 0:
        raise ValueError(f"count must be >= 0, got {count}")
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    root = root or cache_dir("shapes")
    paths = []
    for i in range(count):
        blob = kind == "blob" or (kind == "mixed" and i % 2 == 1)
        family = "blob" if blob else "random"
        path = root / f"{family}-v{SHAPES_VERSION}-seed{seed}" / f"shape-{i:03d}.urdf"
        if not path.is_file():
            rng = np.random.default_rng([seed, i])
            text = (random_blob_urdf(rng, path.with_suffix(".obj"), f"random_blob_{i}")
                    if blob else random_shape_urdf(rng, f"random_shape_{i}"))
            atomic_write_text(path, text)
        paths.append(str(path))
    return tuple(paths)
