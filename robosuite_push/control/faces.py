"""Which face of the box to push, and when to change it.

A rod on one face can move the box only within a cone about that face's inward normal (the
push direction's ±``max_angle`` and an off-centre contact that turns the box). When the path
asks for a motion outside it — the box to go sideways, or back after an overshoot — the pusher
has to back off, move around the box without touching it and re-contact another face
(:class:`robosuite_push.control.approach.ApproachPath` gives the motion). Where on that face it
lands is :func:`recontact_offset`'s: where the quasi-static model's push for the path's motion
touches it, so that a path that slides the box at an angle to its faces (more than the rod can
drag it) is pushed from off-centre rather than turned by a push at the centre.

Faces are named by the signed box axis a push on them drives the box along, as in
:func:`robosuite_push.control.ik.face_frame`: ``+1`` = +x … ``-2`` = −y.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robosuite_push.control.ik import face_frame, push_direction
from robosuite_push.control.mechanics import friction_wrench, pushes_for_wrench, support_points, twist_of

#: The four pushable faces of a box standing on the table.
PUSH_AXES = (1, -1, 2, -2)

#: The distance gate of :class:`FaceSwitching` per step looked ahead, metres: 4 cm/s at 20 Hz.
MIN_STEP = 0.002

#: Distance a re-contact's place keeps from the face's edges, metres (the ride planners' margin).
EDGE_MARGIN = 0.008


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
        place_ahead: control steps of the path whose motion sets where on the new face the rod
            lands (:func:`recontact_offset`): 5, a quarter of a second.
        place_gain: the fraction of the quasi-static model's contact offset the rod lands at
            (0: the face's centre, as until stop 37; README, "the rod re-contacts where the path
            wants the push").
        go_round: a re-contact that would pass over the box out beyond
            :attr:`~robosuite_push.control.approach.ApproachSettings.far_reach` of the robot's
            base goes round it at pushing height instead (off until stop 41: up there the arm's
            elbow locks straight, README "The re-contact goes round the box far out").
        at_end: once the path has come to its end, the face may change to any face, as on the
            way. Off: there it changes only to a face whose staging point is within
            :attr:`~robosuite_push.control.approach.ApproachSettings.far_reach` of the robot's
            base, else it is kept: a re-contact at the end only chases the box's last
            millimetres, and far out the arm cannot make it safely (on until stop 42; README
            "No far re-contact after the path's end").
        end_radius: metres. The path's end starts where every target left lies within this of
            the last one (:func:`~robosuite_push.control.rest.final_approach`), or at its final
            rest if that comes first: a path slowing to its stop asks for millimetres of
            correction there too (0: at the final rest, as until stop 43; README, "No far
            re-contact in the path's last centimetre").
    """

    lookahead: int = 1
    min_distance: float = MIN_STEP
    keep_angle: float = np.deg2rad(47.0)
    place_ahead: int = 5
    place_gain: float = 0.7
    go_round: bool = True
    at_end: bool = False
    end_radius: float = 0.01

    @classmethod
    def looking(cls, steps: int) -> FaceSwitching:
        """The rule looking ``steps`` control steps ahead, its distance gate at the same speed
        (``MIN_STEP`` per step); ``looking(1)`` is the default, ``looking(3)`` the rule before it."""
        return cls(lookahead=steps, min_distance=MIN_STEP * steps)

    def __post_init__(self) -> None:
        if self.lookahead < 1 or not self.min_distance >= 0.0 or not np.pi / 4 < self.keep_angle < np.pi:
            raise ValueError(f"FaceSwitching: lookahead ≥ 1, min_distance ≥ 0 and 45° < keep_angle < 180°, "
                             f"got {self.lookahead}, {self.min_distance}, {np.rad2deg(self.keep_angle):.1f}°")
        if self.place_ahead < 1 or not 0.0 <= self.place_gain <= 1.0:
            raise ValueError(f"FaceSwitching: place_ahead ≥ 1 and 0 ≤ place_gain ≤ 1, got {self.place_ahead}, "
                             f"{self.place_gain}")
        if not self.end_radius >= 0.0:
            raise ValueError(f"FaceSwitching: end_radius ≥ 0, got {self.end_radius}")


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


def recontact_offset(box_pose: np.ndarray, path_from: np.ndarray, path_to: np.ndarray, dt: float, push_axis: int,
                     box_size, gain: float, margin: float = EDGE_MARGIN) -> float:
    """Where along face ``push_axis`` the rod re-contacts the box, metres from the face's centre
    along its tangent (:func:`~robosuite_push.control.ik.face_frame`).

    The path's motion from ``path_from`` to ``path_to`` (7,) in ``dt`` seconds is a twist; by the
    quasi-static model (:mod:`~robosuite_push.control.mechanics`) the push that makes it acts on
    a line, and the line crosses the face at one offset — whether or not the push lies inside the
    friction cone, which the offset does not depend on. A path that slides the box at 30° to the
    face's normal wants the push's line through the centre, 0.58 half-depths off it. The rod
    lands at ``gain`` times that offset, kept ``margin`` inside the face's edges. It lands at the
    centre (0) when the path's motion is more than 45° off the face's normal (the face is a side
    correction's, not the path's) or nil.

    Args:
        box_pose: (7,) the box now, world frame.
        path_from, path_to: (7,) the target poses now and ``dt`` seconds on, world frame.
        dt: seconds.
        push_axis: the face (a value of :data:`PUSH_AXES`).
        box_size: (3,) box extents, metres.
        gain: in [0, 1]; 0 gives the centre.
        margin: metres kept from the face's edges.
    """
    _, normal, tangent = face_frame(box_pose, push_axis, box_size)
    motion = np.asarray(path_to[:2], dtype=float) - np.asarray(path_from[:2], dtype=float)
    if not gain or motion @ normal[:2] < abs(motion @ tangent[:2]):
        return 0.0
    wrench = friction_wrench(twist_of(path_from, path_to, dt), support_points(box_size))
    push = pushes_for_wrench(wrench, box_size, mu=1.0)[PUSH_AXES.index(push_axis)]  # μ: the cone, not the line
    half_width = max(0.5 * float(box_size[2 - abs(push_axis)]) - margin, 0.0)
    return float(np.clip(gain * push.offset, -half_width, half_width)) if push.push_side else 0.0


def dominant_push_axis(target_poses: np.ndarray) -> int:
    """The face to start on: the signed box axis (``±1`` = ±x, ``±2`` = ±y) closest to the net
    displacement of the target trajectory (T, 7), expressed in the box's initial frame."""
    from scipy.spatial.transform import Rotation

    rot0 = Rotation.from_quat(np.roll(target_poses[0, 3:], -1))
    d = rot0.inv().apply(target_poses[-1, :3] - target_poses[0, :3])
    axis = int(np.argmax(np.abs(d[:2])))
    return int(np.sign(d[axis]) or 1) * (axis + 1)
