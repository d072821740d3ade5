"""Which face of the box to push, and when to change it.

A rod on one face can move the box only within a cone about that face's inward normal (the
push direction's ±``max_angle`` and an off-centre contact that turns the box). When the path
asks for a motion outside it — the box to go sideways, or back after an overshoot — the pusher
has to back off, move around the box without touching it and re-contact another face
(:class:`robosuite_push.control.approach.ApproachPath` gives the motion).

Faces are named by the signed box axis a push on them drives the box along, as in
:func:`robosuite_push.control.ik.face_frame`: ``+1`` = +x … ``-2`` = −y.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robosuite_push.control.ik import push_direction

#: The four pushable faces of a box standing on the table.
PUSH_AXES = (1, -1, 2, -2)

#: The distance gate of :class:`FaceSwitching` per step looked ahead, metres: 4 cm/s at 20 Hz.
MIN_STEP = 0.002


@dataclass(frozen=True)
class FaceSwitching:
    """When the pusher changes face.

    Attributes:
        lookahead: control steps ahead the path is looked at: the wanted motion is from the
            box to the target that many steps on. A box drifting off the path tips the wanted
            motion out of the cone once the drift passes the path's length ahead times
            ``tan(keep_angle)``, so the drift that makes a switch is proportional to the
            look-ahead (2.7 mm at 1 step for a box at 5 cm/s, 8 mm at 3). A run takes 1 with
            the ride-sequence planner and 3 with the other methods
            (:data:`robosuite_push.run.SWITCH_LOOKAHEAD`; README, "Why the switch looks 1 step
            ahead"); the dataclass's default is the planner's.
        min_distance: metres. Shorter wanted motions never cause a switch (the box is on
            its target, or the path is at rest or slower than ``min_distance / lookahead``
            per step: 2 mm in 1 step, 4 cm/s at 20 Hz, as 6 mm in 3 steps and 1 cm in 5 were;
            1 cm in 3 switched later on the L-turn's corner, which sets off from rest).
        keep_angle: radians. The current face is kept while the wanted motion is within this
            angle of its push axis. Above 45° (the most a box's best face can be off), so a
            switch never leads straight back: the hysteresis is ``keep_angle − 45°``. 47° by
            default (55° until stop 32: a switch that comes sooner leaves the box nearer its
            path; README, "The face switch comes sooner").
    """

    lookahead: int = 1
    min_distance: float = MIN_STEP
    keep_angle: float = np.deg2rad(47.0)

    @classmethod
    def looking(cls, steps: int) -> FaceSwitching:
        """The rule looking ``steps`` control steps ahead, its distance gate at the same speed
        (``MIN_STEP`` per step); ``looking(1)`` is the default, ``looking(3)`` the rule before it."""
        return cls(lookahead=steps, min_distance=MIN_STEP * steps)

    def __post_init__(self) -> None:
        if self.lookahead < 1 or not self.min_distance >= 0.0 or not np.pi / 4 < self.keep_angle < np.pi:
            raise ValueError(f"FaceSwitching: lookahead ≥ 1, min_distance ≥ 0 and 45° < keep_angle < 180°, "
                             f"got {self.lookahead}, {self.min_distance}, {np.rad2deg(self.keep_angle):.1f}°")


def push_axis_directions(box_pose: np.ndarray) -> np.ndarray:
    """(4, 2) horizontal unit directions (world frame) a push on each face of :data:`PUSH_AXES`
    drives the box along, for a box at ``box_pose`` (7,) ``[x, y, z, qw, qx, qy, qz]``."""
    return np.array([push_direction(box_pose, axis)[:2] for axis in PUSH_AXES])


def choose_face(box_pose: np.ndarray, goal_xy: np.ndarray, current: int, config: FaceSwitching) -> int:
    """The face to push from now: ``current`` unless the wanted motion leaves its cone.

    Args:
        box_pose: (7,) the box now, world frame.
        goal_xy: (2,) where the box should get to (the target ``config.lookahead`` steps on),
            world frame, metres.
        current: the face pushed now (a value of :data:`PUSH_AXES`).
        config: the switching rule.

    Returns:
        the face (a value of :data:`PUSH_AXES`) whose push axis is closest to the wanted motion
        if the current face's is more than ``keep_angle`` off it, else ``current``.
    """
    wanted = np.asarray(goal_xy, dtype=float) - box_pose[:2]
    distance = float(np.linalg.norm(wanted))
    if distance < config.min_distance:
        return current
    cosines = push_axis_directions(box_pose) @ (wanted / distance)
    if cosines[PUSH_AXES.index(current)] >= np.cos(config.keep_angle):
        return current
    return PUSH_AXES[int(np.argmax(cosines))]


def dominant_push_axis(target_poses: np.ndarray) -> int:
    """The face to start on: the signed box axis (``±1`` = ±x, ``±2`` = ±y) closest to the net
    displacement of the target trajectory (T, 7), expressed in the box's initial frame."""
    from scipy.spatial.transform import Rotation

    rot0 = Rotation.from_quat(np.roll(target_poses[0, 3:], -1))
    d = rot0.inv().apply(target_poses[-1, :3] - target_poses[0, :3])
    axis = int(np.argmax(np.abs(d[:2])))
    return int(np.sign(d[axis]) or 1) * (axis + 1)
