"""The grasping world as a GPS agent (``gps.agent.Agent``): rollouts stacked into samples.

Observations are flat float32 vectors, the layout ``models.CNNPolicy.forward_flat`` reads:
``[image pixels (3·H·W, CHW order, in [0, 1]) | robot state (32) | grasp posture (9)]``;
without images (the trajectory-only stage, which never looks at the camera) only the last
parts. The sample's state ``X`` is the world's privileged state (relative to the true grasp
posture), which the local controllers and the cost use; the observation is what the global
policy would get on a robot (Levine, Finn, Darrell, Abbeel 2016, §4): the state relative to
the posture the planner computed from its erroneous object pose, and that posture. With
``observe_posture=False`` the policy gets no posture at all: the robot state with the
gripper's 3 points in the base frame, and the image.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import numpy as np

from envs.config import PlacementConfig
from envs.layout import STATE_SLICES, observed_state_dim
from envs.world import GraspWorld
from gps.agent import Policy
from gps.sample import Sample

__all__ = ["ABLATIONS", "GraspAgent"]

ABLATIONS = ("image", "posture")
"""What :class:`GraspAgent` can withhold from the policy: the object in the image (the frame
of the empty scene), or the posture (replaced by the one of the nominal object pose)."""

_EEF = STATE_SLICES["eef"]


class GraspAgent:
    """Rolls out policies in a :class:`~envs.world.GraspWorld`.

    Args:
        world: The world, holding the conditions.
        images: Render the camera into the observations at every step.
        placement: How every noisy rollout places the object and errs in the posture (drawn
            before the rollout from its generator); None keeps the conditions as they are.
            Noise-free rollouts (evaluations) leave the placement as :meth:`place` last set
            it.
        observe_posture: Give the policy the planner's posture (Beltran-Hernandez et al.); False
            gives it only the image and the robot state.
        ablate: Withhold ``image`` or ``posture`` (see :data:`ABLATIONS`) from the policy, or
            None.
    """

    def __init__(self, world: GraspWorld, images: bool = False,
                 placement: PlacementConfig | None = None, observe_posture: bool = True,
                 ablate: str | None = None):
        if ablate is not None and ablate not in ABLATIONS:
            raise ValueError(f"unknown ablation {ablate!r}; expected one of {ABLATIONS}")
        self.world = world
        self.images = images
        self.placement = placement
        self.observe_posture = observe_posture
        self.ablate = ablate
        self.nominal_conditions = [c.config for c in world.conditions]
        """The world's conditions when this agent was made; :meth:`place` offsets from these."""
        cam = world.config.camera
        self.image_shape = (3, cam.height, cam.width)
        self.dX = GraspWorld.dX
        self.dU = GraspWorld.dU
        self.state_dim = observed_state_dim(observe_posture)
        """Non-image numbers of an observation."""
        self.dO = (int(np.prod(self.image_shape)) if images else 0) + self.state_dim
        self.state_columns = self.dO - self.state_dim + np.arange(self.dX)
        """The observation's state entries: ``x`` with the gripper points shifted by the
        planner's error (see :meth:`observation`)."""
        self.T = world.config.episode_steps
        self.conditions = len(world.conditions)
        self.render_seconds = 0.0
        """Wall time spent rendering camera frames so far (for the phase timings)."""
        self._observed_posture = world.planned_points

    def posture_shift_directions(self) -> np.ndarray | None:
        """Observation directions (2, dO) of a planner error along x and along y, per metre.

        An error ``(dx, dy)`` moves the 3 posture points by it and the state's gripper points,
        which are relative to the posture, by minus it; None without a posture input.
        """
        if not self.observe_posture:
            return None
        start = self.dO - self.state_dim
        directions = np.zeros((2, self.dO))
        for axis in (0, 1):
            for point in range(3):
                directions[axis, start + _EEF.start + 3 * point + axis] = -1.0
                directions[axis, start + self.dX + 3 * point + axis] = 1.0
        return directions

    def observation(self, x: np.ndarray) -> np.ndarray:
        """The observation (dO,) float32 in the current world state with privileged state ``x``."""
        x_obs = np.array(x, dtype=np.float64)
        truth = self.world.target_points
        if self.observe_posture:
            x_obs[_EEF] += truth - self._observed_posture
            parts = [x_obs.astype(np.float32), self._observed_posture.astype(np.float32)]
        else:
            x_obs[_EEF] += truth
            parts = [x_obs.astype(np.float32)]
        if self.images:
            start = time.perf_counter()
            frame = self.world.render(hide_object=self.ablate == "image")
            pixels = frame.transpose(2, 0, 1).reshape(-1)
            self.render_seconds += time.perf_counter() - start
            parts.insert(0, pixels.astype(np.float32) / 255.0)
        return np.concatenate(parts)

    def sample(self, policy: Policy, condition: int, rng: np.random.Generator,
               noisy: bool = True, observer: Callable[[], None] | None = None) -> Sample:
        """Roll out ``policy`` for ``T`` steps from ``condition``, then close and retract.

        Actions are clipped to the effort limits (both sides) before they are applied, and
        the clipped actions are what the sample records. ``observer`` is called after every
        control step, the closing and the retraction included (e.g. to record a video).
        """
        world = self.world
        if noisy and self.placement is not None and self.placement.varies:
            self.place(condition, *self.placement.draw(rng))
        effort = world.robot.effort
        X = np.empty((self.T, self.dX))
        U = np.empty((self.T, self.dU))
        obs_all = np.empty((self.T, self.dO), dtype=np.float32)
        x = world.reset(condition)
        self._observed_posture = self._posture(condition)
        for t in range(self.T):
            obs = self.observation(x)
            noise = rng.standard_normal(self.dU) if noisy else np.zeros(self.dU)
            u = np.clip(policy.act(x, obs, t, noise), -effort, effort)
            X[t], U[t], obs_all[t] = x, u, obs
            x = world.step(u)
            if observer is not None:
                observer()
        extras = {"final_state": x, "target_points": world.target_points.copy()}
        return Sample(X, U, obs_all, success=world.finish(observer), extras=extras)

    def evaluate(self, trials: list[tuple[Policy, int, tuple[float, float],
                                          tuple[float, float, float]]]) -> list[Sample]:
        """Noise-free rollouts, each after placing its condition's object.

        Each trial is ``(policy, condition, offset, posture_error)`` (see :meth:`place`).
        The conditions tried are put back at their nominal placement afterwards.
        """
        samples = []
        for policy, m, offset, error in trials:
            self.place(m, offset, error)
            samples.append(self.sample(policy, m, np.random.default_rng(0), noisy=False))
        for m in sorted({trial[1] for trial in trials}):
            self.place(m)
        return samples

    def _posture(self, condition: int) -> np.ndarray:
        """The posture the policy observes in this episode (the planner's, or the nominal)."""
        if self.ablate != "posture":
            return self.world.planned_points
        nominal = self.nominal_conditions[condition]
        return self.world.posture_at(nominal.position, nominal.yaw)

    def place(self, condition: int, offset: np.ndarray | tuple[float, float] = (0.0, 0.0),
              posture_error: tuple[float, float, float] | None = None) -> None:
        """Put condition ``condition``'s object at its nominal (x, y) plus ``offset`` (metres).

        Args:
            condition: Condition index.
            offset: Placement offset (x, y) from the nominal position, metres.
            posture_error: Error (dx, dy m, dyaw rad) of the pose the planner is given; None
                keeps the nominal condition's.
        """
        nominal = self.nominal_conditions[condition]
        position = (nominal.position[0] + float(offset[0]), nominal.position[1] + float(offset[1]))
        error = nominal.posture_error if posture_error is None else (
            float(posture_error[0]), float(posture_error[1]), float(posture_error[2]))
        current = self.world.conditions[condition].config
        if current.position != position or current.posture_error != error:
            self.world.set_condition(condition, dataclasses.replace(
                nominal, position=position, posture_error=error))
