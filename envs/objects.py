"""The grasp objects of Beltran-Hernandez et al. (section IV), and any OBJ/STL/URDF the user brings.

Every object is scaled so the largest extent of its bounding box equals ``ObjectSpec.size``
(3.6 cm by default). ``cylinder``, ``cube`` and ``sphere`` are PyBullet primitives; ``duck``
(PyBullet's own model), ``nut`` and ``mechanical_part`` (machined parts generated in
``envs.meshes``) and bring-your-own meshes are drawn with their full mesh and collide through a
cached coacd convex decomposition, so bores and channels stay open. A mesh object's base frame
(and centre of mass) is the centre of its bounding box, so its base position is its centre.

A URDF keeps its own links, inertial frames and masses and is sized by the collision geometry
its file describes (primitives, and mesh vertices times their ``scale``, placed by their
``<origin>``), not by ``p.getAABB``, which pads every shape by its collision margin and AABB
slack. It is loaded in the pose it comes to rest in when set down from its file's pose, so an
object whose centre of mass is not over its footprint starts lying as it would fall. Its base
frame in PyBullet is its root link's inertial frame (PyBullet's ``getBasePositionAndOrientation``
convention), so :meth:`LoadedObject.base_pose` places it by its bounding-box centre instead.

Bad files raise :class:`ObjectFileError` (a ``ValueError``) or :class:`ObjectFileNotFoundError`
with a one-line message naming the file, before anything is written to the cache.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple
from xml.etree import ElementTree

import numpy as np
import pybullet as p
import pybullet_data
import trimesh

from envs.cache import cache_dir
from envs.meshes import (
    ObjectFileError,
    ObjectFileNotFoundError,
    canonical_transform,
    convex_decomposition,
    hex_nut_mesh,
    load_hulls,
    mesh_hash,
    read_mesh,
    u_bracket_mesh,
    write_obj,
)
from envs.quiet import quiet_output

__all__ = ["OBJECTS", "OBJECT_NAMES", "PYBULLET_DATA", "SIZE_RANGE", "TEST_SET", "LoadedObject",
           "NamedObject", "ObjectFileError", "ObjectFileNotFoundError", "ObjectSpec",
           "expand_objects", "load_object"]

SIZE_RANGE = (0.005, 0.3)
"""Open-closed range (low, high] of ``ObjectSpec.size``, metres."""
_MESH_SUFFIXES = (".obj", ".stl")
_CUSTOM_RGBA = (0.8, 0.5, 0.2, 1.0)
_DUCK_UP = trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0])
"""PyBullet's duck is modelled y-up; this turns it z-up."""
_HULL_MARGIN = 0.001
"""Collision margin of mesh objects, metres (Bullet inflates convex hulls by it)."""


def _duck_mesh() -> trimesh.Trimesh:
    mesh = read_mesh(Path(pybullet_data.getDataPath()) / "duck.obj")
    mesh.apply_transform(_DUCK_UP)
    return mesh


def _duck_hulls() -> list[trimesh.Trimesh]:
    """The convex decomposition PyBullet ships with its duck (duck_vhacd.obj).

    coacd needs about 7 s on the duck's 4 k triangles and gives no better hulls.
    """
    hulls = load_hulls(Path(pybullet_data.getDataPath()) / "duck_vhacd.obj")
    for hull in hulls:
        hull.apply_transform(_DUCK_UP)
    return hulls


@dataclass(frozen=True)
class NamedObject:
    """A shipped object: how it is built, how the grasp planner sees it and its colour."""

    planner: str
    """The grasp planner's approximation: ``"box"``, ``"cylinder"`` or ``"sphere"``."""
    rgba: tuple[float, float, float, float]
    """Its colour in the camera image."""
    mesh: Callable[[], trimesh.Trimesh] | None = None
    """Its mesh, z up, at any size; None: the PyBullet primitive that ``planner`` names."""
    hulls: Callable[[], list[trimesh.Trimesh]] | None = None
    """Convex hulls in the mesh's frame that it collides through; None: a cached coacd
    decomposition of the mesh."""


OBJECTS: dict[str, NamedObject] = {
    "cylinder": NamedObject("cylinder", (0.85, 0.2, 0.2, 1.0)),
    "cube": NamedObject("box", (0.2, 0.45, 0.85, 1.0)),
    "sphere": NamedObject("sphere", (0.2, 0.7, 0.3, 1.0)),
    "duck": NamedObject("box", (1.0, 0.85, 0.1, 1.0), _duck_mesh, _duck_hulls),
    "nut": NamedObject("cylinder", (0.7, 0.7, 0.72, 1.0), hex_nut_mesh),
    "mechanical_part": NamedObject("box", (0.55, 0.6, 0.7, 1.0), u_bracket_mesh),
}
"""The objects known by name (Beltran-Hernandez et al. §IV): shipping one is one entry."""
OBJECT_NAMES: tuple[str, ...] = tuple(OBJECTS)
TEST_SET: tuple[str, ...] = ("cylinder", "cube", "sphere", "duck", "nut", "mechanical_part")
"""The objects evaluations use unless told otherwise: the three training primitives and the
three unseen objects of Beltran-Hernandez et al. Table I."""


@dataclass(frozen=True)
class ObjectSpec:
    """What to load: a named object or a mesh/URDF path, its size, mass and friction."""

    name: str
    """One of ``OBJECT_NAMES``, or a path to an ``.obj``/``.stl`` mesh or a ``.urdf``."""
    size: float = 0.036
    """Metres: the largest extent of the object's bounding box is scaled to this."""
    mass: float = 0.1
    """Kilograms (a URDF brings its own; only its links without ``<inertial>`` share this)."""
    lateral_friction: float = 1.0
    """Coulomb friction against the table and the fingers."""
    spinning_friction: float = 0.001
    """Torsional friction: damps spinning about the contact normal."""
    rolling_friction: float = 0.0001
    """Rolling resistance, so the sphere and a cylinder on its side don't roll away."""

    def __post_init__(self) -> None:
        if not SIZE_RANGE[0] < self.size <= SIZE_RANGE[1]:
            raise ValueError(f"ObjectSpec.size must be in ({SIZE_RANGE[0]}, {SIZE_RANGE[1]}] m, "
                             f"got {self.size!r}")
        if not self.mass > 0:
            raise ValueError(f"ObjectSpec.mass must be > 0 kg, got {self.mass!r}")
        for name in ("lateral_friction", "spinning_friction", "rolling_friction"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"ObjectSpec.{name} must be >= 0, got {getattr(self, name)!r}")
        if self.name in OBJECTS:
            return
        suffix = Path(self.name).suffix.lower()
        if suffix not in (*_MESH_SUFFIXES, ".urdf"):
            raise ValueError(f"unknown object {self.name!r}: expected one of {tuple(OBJECTS)} "
                             "or a path to an .obj, .stl or .urdf file")
        if not Path(self.name).is_file():
            raise ObjectFileNotFoundError(f"object file not found: {self.name}")


PYBULLET_DATA = "pybullet_data/"
"""Prefix of a list file's entry that lies in the ``pybullet_data`` package
(``pybullet_data/random_urdfs/000/000.urdf``)."""


def expand_objects(items: Sequence[str]) -> list[str]:
    """Object names and files from names, files, folders and list files, in order.

    An item is an object name (:data:`OBJECTS`); an OBJ/STL/URDF file; a folder, which
    stands for every URDF under it (sorted by path), or every OBJ/STL when it holds no URDF
    (a URDF's meshes belong to it); or a ``.txt`` list file with one such name or file per
    line (``#`` starts a comment; relative paths are from the list's folder, and
    :data:`PYBULLET_DATA` paths from the ``pybullet_data`` package).

    Raises:
        ValueError: An item is none of these or names a missing file; the message names it.
    """
    out: list[str] = []
    for item in items:
        path = Path(item)
        if item in OBJECTS:
            out.append(item)
        elif path.is_dir():
            found = sorted(path.rglob("*.urdf")) or sorted(
                f for f in path.rglob("*") if f.suffix.lower() in _MESH_SUFFIXES)
            if not found:
                raise ValueError(f"object folder {item} holds no .urdf, .obj or .stl file")
            out += [str(f) for f in found]
        elif path.suffix.lower() == ".txt":
            if not path.is_file():
                raise ObjectFileNotFoundError(f"object list not found: {item}")
            out += expand_objects([_list_entry(line, path) for line in
                                   path.read_text().splitlines()
                                   if line.split("#", 1)[0].strip()])
        else:
            ObjectSpec(item)  # names the bad item
            out.append(item)
    return out


def _list_entry(line: str, listing: Path) -> str:
    """A list file's line as a name or path (see :func:`expand_objects`)."""
    entry = line.split("#", 1)[0].strip()
    if entry in OBJECTS:
        return entry
    if entry.startswith(PYBULLET_DATA):
        return str(Path(pybullet_data.getDataPath()) / entry[len(PYBULLET_DATA):])
    return str(listing.parent / entry) if not Path(entry).is_absolute() else entry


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
    base_offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """(3,) position of PyBullet's base frame relative to the bounding-box centre, in the
    object's frame, metres (zero but for a URDF, whose base frame is its inertial frame)."""
    base_orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    """Orientation (x, y, z, w) of PyBullet's base frame in the object's frame."""

    def base_pose(self, x: float, y: float, yaw: float, table_top: float
                  ) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
        """The PyBullet base pose that rests the object upright on a table, centred over (x, y).

        Args:
            x: Where the bounding-box centre goes, metres.
            y: Where the bounding-box centre goes, metres.
            yaw: Rotation of the object's frame about the world z axis, radians.
            table_top: Height of the table top, metres.

        Returns:
            (position, quaternion (x, y, z, w)) for ``p.resetBasePositionAndOrientation``.
        """
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = float(self.base_offset[0]), float(self.base_offset[1])
        position = (x + c * dx - s * dy, y + s * dx + c * dy, table_top + self.bottom_offset)
        turn = p.getQuaternionFromEuler((0.0, 0.0, yaw))
        _, orientation = p.multiplyTransforms((0, 0, 0), turn, (0, 0, 0), self.base_orientation)
        return position, tuple(orientation)

    def tilt(self, client: int) -> float:
        """Angle between the object's z axis now and the world's z axis (upright), radians."""
        _, base = p.getBasePositionAndOrientation(self.body_id, physicsClientId=client)
        _, inverse = p.invertTransform((0, 0, 0), self.base_orientation)
        _, frame = p.multiplyTransforms((0, 0, 0), base, (0, 0, 0), inverse)
        up = np.reshape(p.getMatrixFromQuaternion(frame), (3, 3))[2, 2]
        return math.acos(min(1.0, max(-1.0, float(up))))

    def at_rest(self, client: int) -> bool:
        """True if the object moves slower than 1 mm/s and turns slower than 0.02 rad/s."""
        return _at_rest(self.body_id, client)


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
        ValueError: For an unknown name or a bad size/mass/friction.
        ObjectFileError: For a file that is empty, unreadable, broken or degenerate (a
            ``ValueError``); nothing is cached for it.
        ObjectFileNotFoundError: For a missing file, or a missing mesh of a URDF.
    """
    spec = ObjectSpec(spec) if isinstance(spec, str) else spec
    named = OBJECTS.get(spec.name)
    if named is not None and named.mesh is None:
        obj = _create_primitive(spec, named, client)
    elif named is None and Path(spec.name).suffix.lower() == ".urdf":
        obj = _load_urdf(spec, client)
    else:
        obj = _create_mesh_body(spec, client)
    p.changeDynamics(obj.body_id, -1, lateralFriction=spec.lateral_friction,
                     spinningFriction=spec.spinning_friction,
                     rollingFriction=spec.rolling_friction, restitution=0.0,
                     physicsClientId=client)
    x, y, table_top = (float(v) for v in position)
    p.resetBasePositionAndOrientation(obj.body_id, *obj.base_pose(x, y, yaw, table_top),
                                      physicsClientId=client)
    return obj


def _create_primitive(spec: ObjectSpec, named: NamedObject, client: int) -> LoadedObject:
    """Create the PyBullet box, cylinder or sphere that ``named.planner`` names."""
    r = spec.size / 2
    half = np.full(3, r)
    shape = {"box": dict(shapeType=p.GEOM_BOX, halfExtents=half.tolist()),
             "cylinder": dict(shapeType=p.GEOM_CYLINDER, radius=r),
             "sphere": dict(shapeType=p.GEOM_SPHERE, radius=r)}[named.planner]
    # PyBullet names a cylinder's length "height" for collisions, "length" for visuals.
    height = {"height": spec.size} if named.planner == "cylinder" else {}
    collision = p.createCollisionShape(**shape, **height, physicsClientId=client)
    visual = p.createVisualShape(**shape, length=spec.size, rgbaColor=named.rgba,
                                 physicsClientId=client)
    body = p.createMultiBody(spec.mass, collision, visual, physicsClientId=client)
    return LoadedObject(body, spec, half, r, named.planner)


def _create_mesh_body(spec: ObjectSpec, client: int) -> LoadedObject:
    """Create a mesh object (full mesh drawn, hulls collide).

    The inertia is Bullet's, of the hulls' bounding box; the bottom offset includes the
    collision margin by which Bullet inflates the hulls, so the object doesn't drop on load.
    """
    named = OBJECTS.get(spec.name)
    visual_file, collision_file, extents = _mesh_files(spec.name, named)
    scale = [spec.size] * 3
    collision = p.createCollisionShape(p.GEOM_MESH, fileName=str(collision_file),
                                       meshScale=scale, physicsClientId=client)
    visual = p.createVisualShape(p.GEOM_MESH, fileName=str(visual_file), meshScale=scale,
                                 rgbaColor=named.rgba if named else _CUSTOM_RGBA,
                                 physicsClientId=client)
    body = p.createMultiBody(spec.mass, collision, visual, physicsClientId=client)
    p.changeDynamics(body, -1, collisionMargin=_HULL_MARGIN, physicsClientId=client)
    half = extents * spec.size / 2
    return LoadedObject(body, spec, half, float(half[2]) + _HULL_MARGIN,
                        named.planner if named else "box")


def _mesh_files(name: str, named: NamedObject | None) -> tuple[Path, Path, np.ndarray]:
    """Return (visual OBJ, collision OBJ, extents) of a mesh object at canonical unit size.

    Both files live in the disk cache, so only the first call for a mesh runs coacd; an
    object that ships its hulls (``NamedObject.hulls``) collides through them instead.
    """
    mesh = named.mesh() if named is not None and named.mesh is not None else read_mesh(Path(name))
    transform = canonical_transform(mesh)
    mesh.apply_transform(transform)
    visual = cache_dir("meshes") / f"{mesh_hash(mesh)}.obj"
    if not visual.is_file():
        write_obj(visual, [mesh])
    if named is not None and named.hulls is not None:
        hulls = named.hulls()
        for hull in hulls:
            hull.apply_transform(transform)
        collision = cache_dir("meshes") / f"{mesh_hash(mesh)}_vhacd.obj"
        if not collision.is_file():
            write_obj(collision, hulls)
    else:
        collision = convex_decomposition(mesh)
    return visual, collision, np.asarray(mesh.extents, dtype=np.float64)


_Shape = tuple[np.ndarray, str, np.ndarray]
"""A URDF collision element: (4×4 pose in the root link's frame, kind, parameters): a box's
size, a sphere's (radius,), a cylinder's or capsule's (radius, length), a mesh's scaled
vertices (N, 3)."""


class _Urdf(NamedTuple):
    """A URDF file as read by :func:`_read_urdf`."""

    path: Path
    shapes: list[_Shape]
    """Its collision geometry, in its root link's frame at scale 1."""
    bare: list[int]
    """Indices (-1 for the root, then PyBullet's link order) of its links without ``<inertial>``."""


def _load_urdf(spec: ObjectSpec, client: int) -> LoadedObject:
    """Load a user URDF in the pose it rests in, scaled so its largest extent is ``spec.size``.

    The extents are those of the file's collision geometry in the rest pose
    (:func:`_rest_rotation`); the bottom offset is measured against a plane with
    ``p.getClosestPoints``, so it includes the collision margin Bullet gives the shapes. The
    physics is the file's as :func:`_try_load_urdf` sets it.
    """
    urdf = _read_urdf(Path(spec.name).resolve())
    low, high = _shape_bounds(urdf.shapes, np.eye(3))
    rest = _rest_rotation(urdf, spec, spec.size / float(np.max(high - low)))
    low, high = _shape_bounds(urdf.shapes, rest)
    scale = spec.size / float(np.max(high - low))
    body = _try_load_urdf(urdf, spec, scale, client)
    w, x, y, z = trimesh.transformations.quaternion_from_matrix(rest)
    com, orientation = p.multiplyTransforms(
        (0, 0, 0), (x, y, z, w), *p.getDynamicsInfo(body, -1, physicsClientId=client)[3:5])
    p.resetBasePositionAndOrientation(body, com, orientation, physicsClientId=client)
    low, high = scale * low, scale * high
    bottom = com[2] - _lowest_contact(body, client)
    return LoadedObject(body, spec, (high - low) / 2, float(bottom), "box",
                        np.asarray(com) - (low + high) / 2, tuple(orientation))


def _try_load_urdf(urdf: _Urdf, spec: ObjectSpec, scale: float, client: int) -> int:
    """``p.loadURDF`` (root link at the origin), quietly, with a one-line error; set its physics.

    The masses and inertial frames are the file's; a link without ``<inertial>`` (PyBullet
    would give it 1 kg) gets an equal share of ``spec.mass``. Without
    ``URDF_USE_INERTIA_FROM_FILE`` PyBullet computes each link's inertia as that of a box, the
    link's collision AABB padded by its margins; a one-link object gets the same box formula on
    its unpadded geometry, so the padding does not inflate a small object's inertia.

    Args:
        urdf: The file.
        spec: Mass (of the links without ``<inertial>``) and frictions.
        scale: ``globalScaling``.
        client: PyBullet physics client id.
    """
    try:
        with quiet_output():
            body = p.loadURDF(str(urdf.path), globalScaling=scale, physicsClientId=client)
    except p.error as err:
        raise ObjectFileError(f"PyBullet cannot load URDF {urdf.path} ({err})") from None
    for link in urdf.bare:
        mass, _, inertia = p.getDynamicsInfo(body, link, physicsClientId=client)[:3]
        share = spec.mass / len(urdf.bare)
        p.changeDynamics(body, link, mass=share, localInertiaDiagonal=np.multiply(
            inertia, share / mass).tolist(), physicsClientId=client)
    links = range(-1, p.getNumJoints(body, physicsClientId=client))
    if len(links) == 1:
        mass, _, _, _, frame = p.getDynamicsInfo(body, -1, physicsClientId=client)[:5]
        axes = np.reshape(p.getMatrixFromQuaternion(frame), (3, 3))
        lx, ly, lz = scale * np.subtract(*_shape_bounds(urdf.shapes, axes.T)[::-1])
        p.changeDynamics(body, -1, localInertiaDiagonal=[
            mass / 12 * (ly**2 + lz**2), mass / 12 * (lx**2 + lz**2),
            mass / 12 * (lx**2 + ly**2)], physicsClientId=client)
    for link in links:
        p.changeDynamics(body, link, lateralFriction=spec.lateral_friction,
                         spinningFriction=spec.spinning_friction,
                         rollingFriction=spec.rolling_friction, restitution=0.0,
                         physicsClientId=client)
    return body


def _rest_rotation(urdf: _Urdf, spec: ObjectSpec, scale: float) -> np.ndarray:
    """Return the (3, 3) rotation of a URDF's root link once it has come to rest on a plane.

    The object is set down upright from its file's pose onto a plane, in a private PyBullet
    client, and let settle (at rest for 0.1 s, or 5 s at most): an object whose centre of
    mass is not over its footprint in the file's pose (or a model built y-up) tips into a
    pose it keeps. Only the tilt is kept: the final orientation ``q`` is split as
    ``twist(z) · swing`` with the swing's axis horizontal, and the swing returned (a turn about
    the vertical is the placement's yaw). Tilts under 0.1° count as none. PyBullet's geometry
    is checked against the file's on the way (:func:`_check_bounds`).

    Args:
        urdf: The file.
        spec: Its mass and frictions.
        scale: ``globalScaling`` to load it with.
    """
    with quiet_output():
        sim = p.connect(p.DIRECT)
    try:
        p.setGravity(0, 0, -9.81, physicsClientId=sim)
        p.createMultiBody(0, p.createCollisionShape(p.GEOM_PLANE, physicsClientId=sim),
                          physicsClientId=sim)
        body = _try_load_urdf(urdf, spec, scale, sim)
        low, high = _shape_bounds(urdf.shapes, np.eye(3))
        _check_bounds(body, scale * low, scale * high, urdf.path, sim)
        com, orientation = p.getBasePositionAndOrientation(body, physicsClientId=sim)
        lift = (com[0], com[1], com[2] - _lowest_contact(body, sim))
        p.resetBasePositionAndOrientation(body, lift, orientation, physicsClientId=sim)
        calm = 0  # consecutive steps at rest: a rocking object passes through rest too
        for _ in range(5 * 240):
            p.stepSimulation(physicsClientId=sim)
            calm = calm + 1 if _at_rest(body, sim) else 0
            if calm == 24:
                break
        _, inertial = p.getDynamicsInfo(body, -1, physicsClientId=sim)[3:5]
        _, final = p.getBasePositionAndOrientation(body, physicsClientId=sim)
        _, root = p.multiplyTransforms((0, 0, 0), final, *p.invertTransform((0, 0, 0), inertial))
    finally:
        p.disconnect(sim)
    # q = t·s with t = (0, 0, sin a, cos a): s has no z component when tan a = q_z / q_w.
    z, w = root[2], root[3]
    norm = math.hypot(z, w)
    twist = (0.0, 0.0, -z / norm, w / norm) if norm > 1e-9 else (0.0, 0.0, 0.0, 1.0)
    _, swing = p.multiplyTransforms((0, 0, 0), twist, (0, 0, 0), root)
    if 2 * math.acos(min(1.0, abs(swing[3]))) < math.radians(0.1):
        return np.eye(3)
    return np.reshape(p.getMatrixFromQuaternion(swing), (3, 3))


def _check_bounds(body: int, low: np.ndarray, high: np.ndarray, path: Path, client: int) -> None:
    """Check that PyBullet's AABBs of the loaded body enclose the file's geometry, loosely.

    A guard against reading a URDF differently from PyBullet (another mesh file, other units).
    The AABBs pad the geometry by a few millimetres and, for a link whose inertial frame is
    turned, bound its turned bounding box, so they may be up to √3 times larger; never smaller.
    """
    boxes = [p.getAABB(body, link, physicsClientId=client)
             for link in range(-1, p.getNumJoints(body, physicsClientId=client))]
    aabb_low = np.min([b[0] for b in boxes], axis=0)
    aabb_high = np.max([b[1] for b in boxes], axis=0)
    if np.any(low < aabb_low - 1e-4) or np.any(high > aabb_high + 1e-4) or (
            np.max(aabb_high - aabb_low) > 2 * np.max(high - low) + 0.01):
        raise ObjectFileError(f"URDF {path}: PyBullet's geometry (bounds {aabb_low.round(4)} to "
                              f"{aabb_high.round(4)}) differs from the file's ({low.round(4)} to "
                              f"{high.round(4)})")


def _lowest_contact(body: int, client: int) -> float:
    """Height of the lowest point at which ``body`` would touch a horizontal plane, metres.

    The plane shape is not removed: PyBullet's ``removeCollisionShape`` only prints a warning.
    """
    plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
    below = p.getBasePositionAndOrientation(body, physicsClientId=client)[0][2] - 10.0
    points = p.getClosestPoints(body, -1, 20.0, collisionShapeB=plane,
                                collisionShapePositionB=(0.0, 0.0, below), physicsClientId=client)
    return below + min(point[8] for point in points)


def _at_rest(body: int, client: int) -> bool:
    """True if a body's base moves slower than 1 mm/s and turns slower than 0.02 rad/s."""
    linear, angular = p.getBaseVelocity(body, physicsClientId=client)
    return bool(np.linalg.norm(linear) < 1e-3 and np.linalg.norm(angular) < 0.02)


def _shape_bounds(shapes: list[_Shape], rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return the (low, high) corners of URDF collision shapes, the root turned by ``rotation``.

    Boxes, spheres, cylinders and capsules are bounded in closed form, meshes by their vertices.
    """
    lows, highs = [], []
    for pose, kind, params in shapes:
        turn, centre = rotation @ pose[:3, :3], rotation @ pose[:3, 3]
        if kind == "mesh":
            points = params @ turn.T + centre
            lows.append(points.min(axis=0))
            highs.append(points.max(axis=0))
            continue
        if kind == "box":
            half = np.abs(turn) @ (params / 2)
        elif kind == "sphere":
            half = np.full(3, params[0])
        else:  # cylinder or capsule along its z axis
            radius, length = params
            axis = np.abs(turn[:, 2])
            # A disc of radius r with unit normal a spans r·sqrt(1 − a_i²) along axis i.
            cap = radius if kind == "capsule" else radius * np.sqrt(np.clip(1 - axis**2, 0, 1))
            half = axis * length / 2 + cap
        lows.append(centre - half)
        highs.append(centre + half)
    return np.min(lows, axis=0), np.max(highs, axis=0)


def _read_urdf(path: Path) -> _Urdf:
    """Read a URDF's collision geometry, placed by its joint and ``<collision>`` origins.

    Raises:
        ObjectFileError: Empty or invalid XML, no link, a movable joint, a bad number, an
            unknown geometry, no collision geometry, or a bad mesh file.
        ObjectFileNotFoundError: A mesh file the URDF names does not exist.
    """
    if path.stat().st_size == 0:
        raise ObjectFileError(f"URDF file {path} is empty")
    try:
        robot = ElementTree.parse(path).getroot()
    except ElementTree.ParseError as err:
        raise ObjectFileError(f"URDF file {path} is not valid XML: {err}") from None
    if robot.tag != "robot":
        raise ObjectFileError(f"URDF file {path} has no <robot> root element")
    links = {link.get("name"): link for link in robot.findall("link")}
    if not links:
        raise ObjectFileError(f"URDF {path} defines no <link>")
    children: dict[str | None, list[tuple[str | None, np.ndarray]]] = {}
    order: list[str | None] = []  # child links in joint order: PyBullet's link indices
    for joint in robot.findall("joint"):
        kind, parent, child = joint.get("type"), joint.find("parent"), joint.find("child")
        if kind != "fixed":
            raise ObjectFileError(f"URDF {path}: joint {joint.get('name')!r} is {kind!r}; a "
                                  "grasp object must be one rigid body (fixed joints only)")
        if parent is None or child is None or {parent.get("link"), child.get("link")} - set(links):
            raise ObjectFileError(f"URDF {path}: joint {joint.get('name')!r} does not join two "
                                  "of its links")
        children.setdefault(parent.get("link"), []).append((child.get("link"),
                                                            _origin(joint, path)))
        order.append(child.get("link"))
    roots = set(links) - set(order)
    if len(roots) != 1:
        raise ObjectFileError(f"URDF {path} must have one root link, it has {len(roots)}")
    root = roots.pop()
    shapes: list[_Shape] = []
    stack = [(root, np.eye(4))]
    while stack:
        name, frame = stack.pop()
        shapes += [_shape(collision, frame @ _origin(collision, path), path)
                   for collision in links[name].findall("collision")]
        stack += [(child, frame @ joint) for child, joint in children.get(name, [])]
    if not shapes:
        raise ObjectFileError(f"URDF {path} has no collision geometry")
    bare = [i for i, name in enumerate([root, *order], start=-1)
            if links[name].find("inertial") is None]
    return _Urdf(path, shapes, bare)


def _shape(collision: ElementTree.Element, pose: np.ndarray, path: Path) -> _Shape:
    """Read one ``<collision>`` element's geometry (see :data:`_Shape`)."""
    geometry = collision.find("geometry")
    shape = geometry[0] if geometry is not None and len(geometry) else None
    if shape is None:
        raise ObjectFileError(f"URDF {path}: a <collision> element has no <geometry>")
    if shape.tag == "mesh":
        mesh = read_mesh(_mesh_file(shape.get("filename"), path), f"URDF {path}: mesh file")
        scale = _numbers(shape, "scale", 3, path, default="1 1 1")
        return pose, "mesh", np.asarray(mesh.vertices) * scale
    fields = {"box": ("size",), "sphere": ("radius",), "cylinder": ("radius", "length"),
              "capsule": ("radius", "length")}.get(shape.tag)
    if fields is None:
        raise ObjectFileError(f"URDF {path}: unsupported collision geometry <{shape.tag}>")
    count = 3 if shape.tag == "box" else 1
    params = np.concatenate([_numbers(shape, f, count, path, positive=True) for f in fields])
    return pose, shape.tag, params


def _origin(element: ElementTree.Element, path: Path) -> np.ndarray:
    """The 4×4 transform of an element's ``<origin xyz rpy>`` (URDF's fixed-axis x-y-z rpy)."""
    origin = element.find("origin")
    if origin is None:
        return np.eye(4)
    roll, pitch, yaw = _numbers(origin, "rpy", 3, path, default="0 0 0")
    transform = trimesh.transformations.euler_matrix(roll, pitch, yaw, axes="sxyz")
    transform[:3, 3] = _numbers(origin, "xyz", 3, path, default="0 0 0")
    return transform


def _numbers(element: ElementTree.Element, attribute: str, count: int, path: Path,
             default: str | None = None, positive: bool = False) -> np.ndarray:
    """Parse an attribute holding ``count`` finite numbers (``> 0`` if ``positive``)."""
    text = element.get(attribute, default)
    try:
        values = np.array([float(v) for v in (text or "").split()])
    except ValueError:
        values = np.array([])
    if len(values) != count or not np.all(np.isfinite(values)) or (
            positive and not np.all(values > 0)):
        kind = "positive" if positive else "finite"
        raise ObjectFileError(f"URDF {path}: <{element.tag} {attribute}={text!r}> is not "
                              f"{count} {kind} number{'s' if count > 1 else ''}")
    return values


def _mesh_file(filename: str | None, urdf: Path) -> Path:
    """Find a URDF's mesh file where PyBullet's URDF importer looks for it.

    As ``findExistingMeshFile`` in Bullet's ``BulletUrdfImporter.cpp``: ``package://`` dropped,
    then the name as given, then relative to each folder above the URDF, then to the working
    folder and its two parents.
    """
    if not filename:
        raise ObjectFileError(f"URDF {urdf}: a <mesh> has no filename")
    name = filename.removeprefix("package://")
    if Path(name).suffix.lower() not in (".obj", ".stl", ".dae"):
        raise ObjectFileError(f"URDF {urdf}: mesh file {filename!r} is not .obj, .stl or .dae")
    folders = [urdf.parent, *urdf.parent.parents, Path("."), Path(".."), Path("../..")]
    for candidate in (Path(name), *(folder / name for folder in folders)):
        if candidate.is_file():
            return candidate
    raise ObjectFileNotFoundError(f"URDF {urdf}: mesh file not found: {filename}")
