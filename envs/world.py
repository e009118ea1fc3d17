"""The grasping world of Beltran-Hernandez et al.: torque-controlled Baxter, table, objects, camera.

One :class:`GraspWorld` holds one PyBullet client with every object its conditions need.
Objects not in play rest on the floor far from the table, so switching conditions is a
``restoreState`` of a state saved once per condition (~0.01 ms) rather than a reload.

An episode does not depend on the episodes the world ran before it: every condition's state
is saved from the same start (every body as loaded, no contact left over, the idle joints at
their loaded angles), and every episode starts from that start too before its condition's
state is restored. Rollouts can therefore be split over worker replicas in any way and give
the samples of one world.

An episode (Beltran-Hernandez et al. §III-C): ``episode_steps`` control steps of policy torques
at ``control_hz`` (``physics_hz / control_hz`` physics substeps each), then :meth:`finish`
closes the gripper, retracts the arm to its start pose and reports success: the object is
still held.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pybullet as p

from envs.camera import Camera
from envs.config import ConditionConfig, WorldConfig
from envs.grasp_posture import grasp_posture, top_grasp_pose
from envs.layout import STATE_DIM, STATE_SLICES
from envs.objects import LoadedObject, ObjectFileError, ObjectSpec, load_object
from envs.quiet import quiet_output
from envs.robot import ARM_JOINTS, BaxterArm

__all__ = ["GraspWorld", "STATE_SLICES"]

_FLOOR = -0.93  # floor height under Baxter's pedestal, metres
_TABLE_CENTER = (0.75, -0.40)
_TABLE_HALF = (0.35, 0.50, 0.02)
_MAX_TILT = 1.0  # degrees an object may tip as it settles on the table before it is refused


@dataclass
class _Condition:
    config: ConditionConfig
    obj: LoadedObject
    initial_joints: np.ndarray
    target: np.ndarray  # grasp posture of the true object pose, 3 points (9,)
    planned: np.ndarray  # grasp posture the planner computes from its (erroneous) pose (9,)
    rest_z: float
    state_id: int = -1


class GraspWorld:
    """Baxter grasping world with fixed conditions.

    Args:
        config: World parameters.
        conditions: The conditions an episode can start from (object, pose, start joints).

    Raises:
        ValueError: No condition, an unknown object name, or bad values (named in the message).
    """

    dX = STATE_DIM
    dU = 7

    def __init__(self, config: WorldConfig, conditions: Sequence[ConditionConfig]):
        if not conditions:
            raise ValueError("GraspWorld needs at least one condition")
        self.config = config
        with quiet_output():
            self.client = p.connect(p.DIRECT)
        c = self.client
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        p.setTimeStep(1.0 / config.physics_hz, physicsClientId=c)
        p.setPhysicsEngineParameter(deterministicOverlappingPairs=1, physicsClientId=c)
        self._build_scene()
        with quiet_output():
            self.robot = BaxterArm(c, visual=config.robot_visual,
                                   finger_friction=config.finger_friction)
        self.camera = Camera(config.camera, c)
        self._objects: dict[ObjectSpec, LoadedObject] = {}
        self._base_state = -1
        """Every body at rest where it was loaded: where each condition's state starts from,
        so that a condition saved after some episodes is the one saved before them."""
        self.conditions = [self._add_condition(cc) for cc in conditions]
        for cond in self.conditions:
            self._save_condition_state(cond)
        self._stale_states = False
        """A body was added after the states were saved (see :meth:`pose_scene`)."""
        self._active = 0
        self.t = 0
        self._ready = False

    # --- scene -----------------------------------------------------------------------------
    def _build_scene(self) -> None:
        c = self.client
        floor = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c)
        p.createMultiBody(0, floor, basePosition=(0, 0, _FLOOR), physicsClientId=c)
        half = _TABLE_HALF
        top = self.config.table_top
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=(0.55, 0.42, 0.3, 1),
                                  physicsClientId=c)
        self.table = p.createMultiBody(0, col, vis, physicsClientId=c,
                                       basePosition=(*_TABLE_CENTER, top - half[2]))

    def _object(self, name: str, size: float | None = None) -> LoadedObject:
        cfg = self.config
        spec = ObjectSpec(name, size=size or cfg.object_size, mass=cfg.object_mass,
                          lateral_friction=cfg.object_friction)
        if spec not in self._objects:
            park = (5.0 + 0.5 * len(self._objects), 5.0, _FLOOR)
            if self._base_state >= 0:  # the new body joins the bodies as they were saved
                p.restoreState(self._base_state, physicsClientId=self.client)
                p.removeState(self._base_state, physicsClientId=self.client)
            self._objects[spec] = load_object(spec, self.client, position=park)
            self._base_state = p.saveState(physicsClientId=self.client)
        return self._objects[spec]

    def _add_condition(self, cc: ConditionConfig) -> _Condition:
        obj = self._object(cc.object, cc.size)
        q0 = np.array(cc.initial_joints if cc.initial_joints is not None
                      else self.config.default_joints)
        if np.any(q0 < self.robot.lower) or np.any(q0 > self.robot.upper):
            raise ValueError(f"initial_joints {q0.tolist()} of the condition for {cc.object!r} "
                             "lie outside the URDF joint limits")
        dx, dy, dyaw = cc.posture_error
        height = 2.0 * float(obj.half_extents[2])
        top = self.config.table_top
        target = grasp_posture(np.array(cc.position), cc.yaw, height, obj.primitive, top)
        planned = grasp_posture(np.array([cc.position[0] + dx, cc.position[1] + dy]),
                                cc.yaw + dyaw, height, obj.primitive, top)
        rest_z = self.config.table_top + obj.bottom_offset
        return _Condition(cc, obj, q0, target, planned, rest_z)

    def _place_objects(self, cond: _Condition) -> None:
        """The condition's object at rest on the table, every other one parked on the floor."""
        c = self.client
        for k, obj in enumerate(self._objects.values()):
            if obj is cond.obj:
                x, y = cond.config.position
                pos, quat = obj.base_pose(x, y, cond.config.yaw, self.config.table_top)
            else:
                pos, quat = obj.base_pose(5.0 + 0.5 * k, 5.0, 0.0, _FLOOR)
            p.resetBasePositionAndOrientation(obj.body_id, pos, quat, physicsClientId=c)
            p.resetBaseVelocity(obj.body_id, (0, 0, 0), (0, 0, 0), physicsClientId=c)

    def _clean_slate(self) -> None:
        """Every body back where it was loaded, and no contact left over from an episode.

        ``restoreState`` sets the bodies, but the contact manifolds of the episode before
        (their points and impulses) stay and join the next contacts of the same pair of
        bodies: a collision pass with every object apart, in the air, drops them.
        """
        c = self.client
        p.restoreState(self._base_state, physicsClientId=c)
        for k, obj in enumerate(self._objects.values()):
            p.resetBasePositionAndOrientation(obj.body_id, (100.0 + 2.0 * k, 100.0, 50.0),
                                              (0.0, 0.0, 0.0, 1.0), physicsClientId=c)
        p.performCollisionDetection(physicsClientId=c)

    def _save_condition_state(self, cond: _Condition) -> None:
        """Place the condition's objects and arm, let contacts settle, and save the state."""
        c = self.client
        self._clean_slate()
        self._place_objects(cond)
        self.robot.reset_joints(cond.initial_joints)
        calm = 0  # steps the object has been at rest: 4 control steps of it, or 1 s at most
        for _ in range(max(self.config.substeps * 4, round(self.config.physics_hz))):
            self.robot.apply_torque(np.zeros(7))
            p.stepSimulation(physicsClientId=c)
            calm = calm + 1 if cond.obj.at_rest(c) else 0
            if calm == self.config.substeps * 4:
                break
        tilt = math.degrees(cond.obj.tilt(c))
        if tilt > _MAX_TILT:
            raise ObjectFileError(f"object {cond.config.object} does not stand upright on the "
                                  f"table: it tips {tilt:.1f} degrees (its file must have +z up "
                                  "and its centre of mass over its footprint)")
        self.robot.reset_joints(cond.initial_joints)
        cond.state_id = p.saveState(physicsClientId=c)

    def set_condition(self, index: int, config: ConditionConfig) -> None:
        """Replace condition ``index`` (e.g. a new object placement for an evaluation trial).

        Cheap when the object is already loaded; a new object invalidates every saved state
        (they do not know its body), so all conditions are saved again. An object that does
        not stand upright is refused here.
        """
        if not 0 <= index < len(self.conditions):
            raise ValueError(f"condition {index} out of range: this world has "
                             f"{len(self.conditions)} conditions")
        n_objects = len(self._objects)
        cond = self._add_condition(config)
        old = self.conditions[index]
        self.conditions[index] = cond
        p.removeState(old.state_id, physicsClientId=self.client)
        self._stale_states |= len(self._objects) != n_objects
        self._save_states(self.conditions if self._stale_states else [cond])
        self._ready = False

    def _save_states(self, conditions: list[_Condition]) -> None:
        """Save ``conditions``' states anew (all of them once a new body made every one stale)."""
        for cond in conditions:
            if cond.state_id >= 0:
                p.removeState(cond.state_id, physicsClientId=self.client)
            self._save_condition_state(cond)
        if len(conditions) == len(self.conditions):
            self._stale_states = False

    def pose_scene(self, config: ConditionConfig,
                   color: tuple[float, float, float, float] | None = None) -> np.ndarray:
        """Arrange the scene of ``config`` for a picture: no physics step, no saved state.

        The object (loaded on first use) is put at its resting pose on the table, every other
        object on the floor out of view, as an episode of that condition starts but without
        letting contacts settle (a few tenths of a millimetre for the shapes here). The arm is
        not moved. Episodes need :meth:`reset` afterwards, which restores a saved condition.

        Args:
            config: Object, position, yaw and size (its start joints and posture error are
                ignored).
            color: Draw the object in this RGBA colour, or None to leave it as it is.

        Returns:
            The object's grasp posture, 3 points (9,), metres.
        """
        n_objects = len(self._objects)
        cond = self._add_condition(config)
        # a new body: the saved states do not know it; the next reset saves them again
        self._stale_states |= len(self._objects) != n_objects
        self._place_objects(cond)
        if color is not None:
            for shape in p.getVisualShapeData(cond.obj.body_id, physicsClientId=self.client):
                p.changeVisualShape(cond.obj.body_id, shape[1], rgbaColor=color,
                                    physicsClientId=self.client)
        self._ready = False
        return cond.target

    # --- episode ---------------------------------------------------------------------------
    @property
    def condition(self) -> int:
        """Index of the condition of the current episode."""
        return self._active

    @property
    def target_points(self) -> np.ndarray:
        """The grasp posture of the object's true pose, 3 points (9,), metres.

        The state (what the local controllers and the cost see) is relative to it.
        """
        return self.conditions[self._active].target

    @property
    def planned_points(self) -> np.ndarray:
        """The grasp posture the planner computes from the pose it is given, 3 points (9,).

        It differs from :attr:`target_points` by the condition's ``posture_error``; the global
        policy observes it (see :class:`envs.agent.GraspAgent`).
        """
        return self.conditions[self._active].planned

    @property
    def object_id(self) -> int:
        """PyBullet body id of the object in play."""
        return self.conditions[self._active].obj.body_id

    def reset(self, condition: int = 0) -> np.ndarray:
        """Start an episode from ``condition``; returns the state x (32,)."""
        if not 0 <= condition < len(self.conditions):
            raise ValueError(f"condition {condition} out of range: this world has "
                             f"{len(self.conditions)} conditions")
        self._active = condition
        if self._stale_states:
            self._save_states(self.conditions)
        self._clean_slate()
        p.restoreState(self.conditions[condition].state_id, physicsClientId=self.client)
        self.robot.release_position()
        self.robot.set_gripper(closed=False)
        self.t = 0
        self._ready = True
        return self.state()

    def state(self) -> np.ndarray:
        """``x = [q, q̇, eef − grasp posture, eef velocity]`` (32,); see :data:`STATE_SLICES`.

        The posture is the true one (:attr:`target_points`): this is the privileged state of
        the local controllers and the cost, not what a policy on a robot would observe.
        """
        q, qd = self.robot.joint_state()
        points, velocity = self.robot.eef_points_and_velocity()
        return np.concatenate([q, qd, points - self.target_points, velocity])

    def eef_points(self) -> np.ndarray:
        """Current 3 end-effector points (9,), metres (cost ingredient)."""
        return self.robot.eef_points_and_velocity()[0]

    def check_action(self, u: np.ndarray) -> np.ndarray:
        """Validate a torque command; returns it as float64 (7,).

        Raises:
            ValueError: Wrong shape, a non-finite value, or a torque beyond a joint's effort
                limit (the message names the joint).
        """
        u = np.asarray(u, dtype=np.float64)
        if u.shape != (7,):
            raise ValueError(f"action must have shape (7,) (right-arm torques), got {u.shape}")
        if not np.all(np.isfinite(u)):
            raise ValueError(f"action has a non-finite torque: {u.tolist()}")
        over = np.abs(u) > self.robot.effort * (1 + 1e-6)
        if np.any(over):
            j = int(np.argmax(over))
            raise ValueError(f"torque {u[j]:.3g} Nm on {ARM_JOINTS[j]} exceeds its effort "
                             f"limit ±{self.robot.effort[j]:g} Nm")
        return u

    def step(self, u: np.ndarray) -> np.ndarray:
        """Apply torques ``u`` (7,) for one control step; returns the new state (32,)."""
        if not self._ready:
            raise RuntimeError("call reset() before step()")
        if self.t >= self.config.episode_steps:
            raise RuntimeError(f"episode is over after {self.config.episode_steps} steps: "
                               "call finish() or reset()")
        u = self.check_action(u)
        for _ in range(self.config.substeps):
            self.robot.apply_torque(u)
            p.stepSimulation(physicsClientId=self.client)
        self.t += 1
        return self.state()

    def render(self, hide_object: bool = False) -> np.ndarray:
        """The camera frame, (H, W, 3) uint8; ``hide_object`` draws the scene without the object.

        Hiding sets the object's visual alpha to 0 for this frame only (the tiny renderer
        then draws exactly the frame of the empty scene); physics is untouched.
        """
        if not hide_object:
            return self.camera.render()
        body, c = self.object_id, self.client
        shapes = p.getVisualShapeData(body, physicsClientId=c)
        for shape in shapes:
            p.changeVisualShape(body, shape[1], rgbaColor=(*shape[7][:3], 0.0),
                                physicsClientId=c)
        try:
            return self.camera.render()
        finally:
            for shape in shapes:
                p.changeVisualShape(body, shape[1], rgbaColor=shape[7], physicsClientId=c)

    def unreachable(self, position: tuple[float, float]) -> str | None:
        """Why a top grasp of an object at ``position`` (x, y) is impossible, or None.

        The object must lie on the table, and the arm's inverse kinematics from its start
        joints must bring the gripper to the grasp pose within 5 mm. The robot's joints are
        restored afterwards.
        """
        x, y = position
        (cx, cy), (hx, hy) = _TABLE_CENTER, _TABLE_HALF[:2]
        margin = 0.5 * self.config.object_size
        if not (abs(x - cx) <= hx - margin and abs(y - cy) <= hy - margin):
            return (f"({x:.3f}, {y:.3f}) is off the table (x in [{cx - hx + margin:.2f}, "
                    f"{cx + hx - margin:.2f}], y in [{cy - hy + margin:.2f}, "
                    f"{cy + hy - margin:.2f}])")
        pose = top_grasp_pose(np.array(position), 0.0, self.config.object_size, "box",
                              self.config.table_top)
        robot = self.robot
        saved = robot.joint_state()[0]
        start = np.array(self.config.default_joints)
        robot.reset_joints(start)
        q = robot.inverse_kinematics(pose.position, pose.rotation, rest=start)
        robot.reset_joints(q)
        reached = self.eef_points()[:3]
        robot.reset_joints(saved)
        miss = float(np.linalg.norm(reached - pose.position))
        if miss > 0.005:
            return (f"({x:.3f}, {y:.3f}) is out of the arm's reach (its best top grasp misses "
                    f"by {100 * miss:.1f} cm)")
        return None

    def posture_at(self, position: tuple[float, float], yaw: float) -> np.ndarray:
        """The planner's grasp posture (9,) for the current object at ``position``, ``yaw``."""
        cond = self.conditions[self._active]
        return grasp_posture(np.array(position), yaw, 2.0 * float(cond.obj.half_extents[2]),
                             cond.obj.primitive, self.config.table_top)

    def finish(self, observer: Callable[[], None] | None = None) -> bool:
        """Close the gripper, retract the arm to its start pose; True if the object is held.

        ``observer`` is called once per control period of these phases (e.g. to record video
        frames of the grasp and the lift).
        """
        if not self._ready:
            raise RuntimeError("call reset() before finish()")
        cfg, c = self.config, self.client
        cond = self.conditions[self._active]
        q_hold, _ = self.robot.joint_state()
        self.robot.hold_position(q_hold)
        self.robot.set_gripper(closed=True, force=cfg.grip_force)
        n_close = int(cfg.close_seconds * cfg.physics_hz)
        n = int(cfg.retract_seconds * cfg.physics_hz)
        for i in range(n_close + n):
            if i >= n_close:
                s = min(1.0, 1.25 * (i - n_close + 1) / n)  # reach the start pose, then hold
                s = 0.5 - 0.5 * math.cos(math.pi * s)
                self.robot.hold_position((1 - s) * q_hold + s * cond.initial_joints)
            p.stepSimulation(physicsClientId=c)
            if observer is not None and (i + 1) % cfg.substeps == 0:
                observer()
        self._ready = False
        return self.object_held()

    def object_held(self) -> bool:
        """True if the object touches a finger, not the table, and is lifted ``hold_height``."""
        c, body = self.client, self.object_id
        z = p.getBasePositionAndOrientation(body, physicsClientId=c)[0][2]
        lifted = z > self.conditions[self._active].rest_z + self.config.hold_height
        on_table = bool(p.getContactPoints(body, self.table, physicsClientId=c))
        touching = any(p.getContactPoints(body, self.robot.body, linkIndexB=link,
                                          physicsClientId=c)
                       for link in self.robot.finger_links)
        return bool(lifted and touching and not on_table)

    def close(self) -> None:
        """Disconnect the PyBullet client."""
        if self.client >= 0:
            p.disconnect(self.client)
            self.client = -1
