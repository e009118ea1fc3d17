"""The grasp objects of seed 002 (section IV), and any OBJ/STL/URDF the user brings.

Every object is scaled so the largest extent of its bounding box equals ``ObjectSpec.size``
(3.6 cm by default). ``cylinder``, ``cube`` and ``sphere`` are PyBullet primitives; ``duck``
(PyBullet's own model), ``nut`` and ``mechanical_part`` (machined parts generated in
``envs.meshes``) and bring-your-own meshes are drawn with their full mesh and collide through a
cached coacd convex decomposition, so bores and channels stay open. A mesh object's base frame
(and centre of mass) is the centre of its bounding box, so its base position is its centre.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as p
import pybullet_data
import trimesh

from envs.cache import cache_dir
from envs.meshes import (
    canonical_transform,
    convex_decomposition,
    hex_nut_mesh,
    load_hulls,
    mesh_hash,
    u_bracket_mesh,
    write_obj,
)

__all__ = ["OBJECT_NAMES", "LoadedObject", "ObjectSpec", "load_object"]

OBJECT_NAMES: tuple[str, ...] = ("cylinder", "cube", "sphere", "duck", "nut", "mechanical_part")
_MESH_SUFFIXES = (".obj", ".stl")
_PRIMITIVE = {"cylinder": "cylinder", "cube": "box", "sphere": "sphere", "duck": "box",
              "nut": "cylinder", "mechanical_part": "box"}
"""The grasp planner's approximation of each named object; any custom object is a box."""
_RGBA = {"cylinder": (0.85, 0.2, 0.2, 1.0), "cube": (0.2, 0.45, 0.85, 1.0),
         "sphere": (0.2, 0.7, 0.3, 1.0), "duck": (1.0, 0.85, 0.1, 1.0),
         "nut": (0.7, 0.7, 0.72, 1.0), "mechanical_part": (0.55, 0.6, 0.7, 1.0)}
_CUSTOM_RGBA = (0.8, 0.5, 0.2, 1.0)
_DUCK_UP = trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0])
"""PyBullet's duck is modelled y-up; this turns it z-up."""
_HULL_MARGIN = 0.001
"""Collision margin of mesh objects, metres (Bullet inflates convex hulls by it)."""


@dataclass(frozen=True)
class ObjectSpec:
    """What to load: a named object or a mesh/URDF path, its size, mass and friction."""

    name: str
    """One of ``OBJECT_NAMES``, or a path to an ``.obj``/``.stl`` mesh or a ``.urdf``."""
    size: float = 0.036
    """Metres: the largest extent of the object's bounding box is scaled to this."""
    mass: float = 0.1
    """Kilograms (ignored for a URDF, which brings its own inertials)."""
    lateral_friction: float = 1.0
    """Coulomb friction against the table and the fingers."""
    spinning_friction: float = 0.001
    """Torsional friction: damps spinning about the contact normal."""
    rolling_friction: float = 0.0001
    """Rolling resistance, so the sphere and a cylinder on its side don't roll away."""

    def __post_init__(self) -> None:
        if not 0.005 < self.size <= 0.3:
            raise ValueError(f"ObjectSpec.size must be in (0.005, 0.3] m, got {self.size!r}")
        if not self.mass > 0:
            raise ValueError(f"ObjectSpec.mass must be > 0 kg, got {self.mass!r}")
        for field in ("lateral_friction", "spinning_friction", "rolling_friction"):
            if not getattr(self, field) >= 0:
                raise ValueError(f"ObjectSpec.{field} must be >= 0, got {getattr(self, field)!r}")
        if self.name in OBJECT_NAMES:
            return
        suffix = Path(self.name).suffix.lower()
        if suffix not in (*_MESH_SUFFIXES, ".urdf"):
            raise ValueError(f"unknown object {self.name!r}: expected one of {OBJECT_NAMES} "
                             "or a path to an .obj, .stl or .urdf file")
        if not Path(self.name).is_file():
            raise FileNotFoundError(f"object file not found: {self.name}")


@dataclass(frozen=True)
class LoadedObject:
    """An object in a PyBullet world, with the geometry the world and the planner need."""

    body_id: int
    """PyBullet body unique id."""
    spec: ObjectSpec
    """What was loaded."""
    half_extents: np.ndarray
    """(3,) half sizes of the object's bounding box in its own frame, metres."""
    bottom_offset: float
    """Height of the base frame above the object's lowest point: rest it at table_top + this."""
    primitive: str
    """The grasp planner's approximation: ``"box"``, ``"cylinder"`` or ``"sphere"``."""


def load_object(
    spec: ObjectSpec | str,
    client: int,
    position: Sequence[float] = (0.0, 0.0, 0.0),
    yaw: float = 0.0,
) -> LoadedObject:
    """Load an object resting on a table whose top is at ``position[2]``.

    Args:
        spec: The object, or just its name or path (default size, mass and friction).
        client: PyBullet physics client id.
        position: (x, y, table-top z), metres. The object's base is placed at
            z = table top + ``bottom_offset``, so it rests on the table without falling.
        yaw: Rotation about the world z axis, radians.

    Returns:
        The loaded object.

    Raises:
        ValueError: For an unknown name, a bad size/mass/friction, or an unreadable file.
        FileNotFoundError: For a missing file.
    """
    spec = ObjectSpec(spec) if isinstance(spec, str) else spec
    if spec.name in ("cube", "cylinder", "sphere"):
        body, half, bottom = _create_primitive(spec, client)
    elif Path(spec.name).suffix.lower() == ".urdf" and spec.name not in OBJECT_NAMES:
        body, half, bottom = _load_urdf(spec, client)
    else:
        body, half, bottom = _create_mesh_body(spec, client)
    p.changeDynamics(body, -1, lateralFriction=spec.lateral_friction,
                     spinningFriction=spec.spinning_friction,
                     rollingFriction=spec.rolling_friction, restitution=0.0,
                     physicsClientId=client)
    x, y, table_top = (float(v) for v in position)
    p.resetBasePositionAndOrientation(body, (x, y, table_top + bottom),
                                      p.getQuaternionFromEuler((0.0, 0.0, yaw)),
                                      physicsClientId=client)
    primitive = _PRIMITIVE.get(spec.name, "box")
    return LoadedObject(body, spec, half, bottom, primitive)


def _create_primitive(spec: ObjectSpec, client: int) -> tuple[int, np.ndarray, float]:
    """Create a PyBullet box, cylinder or sphere; return (body, half extents, bottom offset)."""
    r = spec.size / 2
    half = np.full(3, r)
    shape = {"cube": dict(shapeType=p.GEOM_BOX, halfExtents=half.tolist()),
             "cylinder": dict(shapeType=p.GEOM_CYLINDER, radius=r),
             "sphere": dict(shapeType=p.GEOM_SPHERE, radius=r)}[spec.name]
    # PyBullet names a cylinder's length "height" for collisions, "length" for visuals.
    height = {"height": spec.size} if spec.name == "cylinder" else {}
    collision = p.createCollisionShape(**shape, **height, physicsClientId=client)
    visual = p.createVisualShape(**shape, length=spec.size, rgbaColor=_RGBA[spec.name],
                                 physicsClientId=client)
    body = p.createMultiBody(spec.mass, collision, visual, physicsClientId=client)
    return body, half, r


def _create_mesh_body(spec: ObjectSpec, client: int) -> tuple[int, np.ndarray, float]:
    """Create a mesh object (full mesh drawn, hulls collide); return as ``_create_primitive``.

    The inertia is Bullet's, of the hulls' bounding box; the bottom offset includes the
    collision margin by which Bullet inflates the hulls, so the object doesn't drop on load.
    """
    visual_file, collision_file, extents = _mesh_files(spec.name)
    scale = [spec.size] * 3
    collision = p.createCollisionShape(p.GEOM_MESH, fileName=str(collision_file),
                                       meshScale=scale, physicsClientId=client)
    visual = p.createVisualShape(p.GEOM_MESH, fileName=str(visual_file), meshScale=scale,
                                 rgbaColor=_RGBA.get(spec.name, _CUSTOM_RGBA),
                                 physicsClientId=client)
    body = p.createMultiBody(spec.mass, collision, visual, physicsClientId=client)
    p.changeDynamics(body, -1, collisionMargin=_HULL_MARGIN, physicsClientId=client)
    half = extents * spec.size / 2
    return body, half, float(half[2]) + _HULL_MARGIN


def _mesh_files(name: str) -> tuple[Path, Path, np.ndarray]:
    """Return (visual OBJ, collision OBJ, extents) of a mesh object at canonical unit size.

    Both files live in the disk cache, so only the first call for a mesh runs coacd. The duck
    collides through the convex decomposition PyBullet ships with it (duck_vhacd.obj): coacd
    needs ~7 s on its 4 k triangles and gives no better hulls.
    """
    mesh = _source_mesh(name)
    transform = canonical_transform(mesh)
    mesh.apply_transform(transform)
    visual = cache_dir("meshes") / f"{mesh_hash(mesh)}.obj"
    if not visual.is_file():
        write_obj(visual, [mesh])
    if name == "duck":
        hulls = load_hulls(Path(pybullet_data.getDataPath()) / "duck_vhacd.obj")
        for hull in hulls:
            hull.apply_transform(transform @ _DUCK_UP)
        collision = cache_dir("meshes") / f"{mesh_hash(mesh)}_vhacd.obj"
        if not collision.is_file():
            write_obj(collision, hulls)
    else:
        collision = convex_decomposition(mesh)
    return visual, collision, np.asarray(mesh.extents, dtype=np.float64)


def _source_mesh(name: str) -> trimesh.Trimesh:
    """Return a named object's mesh (z up), or read a user's OBJ/STL file."""
    if name == "nut":
        return hex_nut_mesh()
    if name == "mechanical_part":
        return u_bracket_mesh()
    path = Path(pybullet_data.getDataPath()) / "duck.obj" if name == "duck" else Path(name)
    try:
        mesh = trimesh.load(path, force="mesh")
    except FileNotFoundError:
        raise
    except Exception as err:  # trimesh raises many types for unreadable files
        raise ValueError(f"cannot read mesh file {path}: {err}") from err
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"mesh file {path} holds no triangles")
    if name == "duck":
        mesh.apply_transform(_DUCK_UP)
    return mesh


def _load_urdf(spec: ObjectSpec, client: int) -> tuple[int, np.ndarray, float]:
    """Load a user URDF scaled so its bounding box's largest extent is ``spec.size``."""
    body = _try_load_urdf(spec.name, 1.0, client)
    low, high = _aabb_extents(body, client)
    extent = float(np.max(high - low))
    p.removeBody(body, physicsClientId=client)
    if not extent > 0:
        raise ValueError(f"URDF {spec.name} has no collision geometry to size it by")
    body = _try_load_urdf(spec.name, spec.size / extent, client)
    low, high = _aabb_extents(body, client)
    base_z = p.getBasePositionAndOrientation(body, physicsClientId=client)[0][2]
    return body, (high - low) / 2, float(base_z - low[2])


def _try_load_urdf(path: str, scaling: float, client: int) -> int:
    try:
        return p.loadURDF(path, globalScaling=scaling, physicsClientId=client)
    except p.error as err:
        raise ValueError(f"cannot load URDF file {path}: {err}") from err


def _aabb_extents(body: int, client: int) -> tuple[np.ndarray, np.ndarray]:
    """Return the (low, high) corners of the union of a body's link AABBs."""
    boxes = [p.getAABB(body, link, physicsClientId=client)
             for link in range(-1, p.getNumJoints(body, physicsClientId=client))]
    return (np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0))
