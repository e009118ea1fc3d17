"""The grasp task's state and observation layout: the one place it is written.

The state ``x = [q (7), q̇ (7), eef − grasp posture (9), eef velocity (9)]`` is the privileged
state of the local controllers and the cost (``eef``: the gripper's 3 points, metres). A
policy's non-image observation is that state with ``eef`` relative to the posture it
observes, followed by that posture's 3 points (:data:`POSTURE`); without a posture input,
the state with ``eef`` absolute. Nothing here imports the simulator: the network's and the
cost's slices are filled from it (``pipelines.visuomotor.config``).
"""

from __future__ import annotations

__all__ = ["POSTURE", "POSTURE_DIM", "STATE_DIM", "STATE_SLICES", "observed_state_dim"]

STATE_SLICES = {"q": slice(0, 7), "qdot": slice(7, 14), "eef": slice(14, 23),
                "eef_vel": slice(23, 32)}
"""Entries of the state ``x``."""
STATE_DIM = 32
"""Length of the state ``x`` (``GraspWorld.dX``)."""
POSTURE_DIM = 9
"""The grasp posture's 3 points."""
POSTURE = slice(STATE_DIM, STATE_DIM + POSTURE_DIM)
"""The observed posture in a policy's non-image observation."""


def observed_state_dim(observe_posture: bool) -> int:
    """Length of a policy's non-image observation: the state, and the posture if observed."""
    return STATE_DIM + (POSTURE_DIM if observe_posture else 0)
