"""IK(f, n): a push — force magnitude and contact on the box — as an OSC action.

The search reasons about pushes; robosuite's operational-space controller (OSC, configured in
``controllers/osc_push.json`` with absolute world-frame pose goals) takes end-effector goals.
This module turns one into the other.

Frames and units: world frame, metres, newtons. The pusher is the rod of
:mod:`robosuite_push.env.pusher`, held vertical; the end-effector site is on its axis.

Force: the OSC commands a task-space force ``F = Λ (kp · e − kd · v)``, with ``e`` the goal's
offset from the end-effector, ``v`` its velocity, ``Λ = (J M⁻¹ Jᵀ)⁻¹`` the end-effector's
operational-space inertia and ``kp``, ``kd`` the gains. So a push of magnitude ``f`` along
``n`` places the goal ``e = (Λ⁻¹ f n + kd v) / kp`` beyond the contact point: pressed against
something fixed, or sliding the box along, the rod pushes with ``f``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from robosuite_push.env.pusher import ROD_RADIUS, TIP_TO_SITE

#: Orientation goal of the end-effector: the rod pointing straight down (site z = world −z),
#: its other axes as at robosuite's Panda home pose. As an axis-angle vector (OSC's input).
DOWN_ROTVEC = Rotation.from_matrix(np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])).as_rotvec()


@dataclass(frozen=True)
class PushGeometry:
    """Where the rod touches a box.

    Attributes:
        box_size: (3,) box extents, metres.
        table_z: world height of the table top, metres.
        tip_clearance: height of the rod's tip above the table while pushing, metres.
        standoff: gap between the rod and the face at the end of the approach, metres.
        safe_height: clearance above the box's top for moving around it, metres.
        approach_speed: end-effector speed of the approach, m/s.
        backoff: how far the rod moves straight back from a face before leaving it, metres.
    """

    box_size: tuple[float, float, float]
    table_z: float
    tip_clearance: float = 0.006
    standoff: float = 0.004
    safe_height: float = 0.06
    approach_speed: float = 0.2
    backoff: float = 0.03

    @property
    def site_z(self) -> float:
        """World height of the end-effector site while pushing, metres."""
        return self.table_z + self.tip_clearance + TIP_TO_SITE


@dataclass(frozen=True)
class Push:
    """One push, the search's unit of action.

    Attributes:
        f: force magnitude, newtons (≥ 0).
        contact: (3,) world point where the rod's surface meets the box face, metres
            (its z is ignored: the rod's height is fixed by :class:`PushGeometry`).
        normal: (3,) the face's inward unit normal, world frame, horizontal.
        direction: (3,) unit direction of the force, world frame, horizontal (default: ``normal``;
            turned from it by less than the friction angle, the rod does not slip).
        x: the search parameters this push came from, if any (for warm starts).
        penalty: added to the push's cost (metres) when candidates are ranked; a search's
            regulariser keeps indifferent parameters near their defaults.
    """

    f: float
    contact: np.ndarray
    normal: np.ndarray
    direction: np.ndarray | None = None
    x: np.ndarray | None = None
    penalty: float = 0.0

    @property
    def force(self) -> np.ndarray:
        """(3,) force vector, newtons, world frame."""
        return self.f * (self.normal if self.direction is None else self.direction)

    def moved_with(self, old_pose: np.ndarray, new_pose: np.ndarray) -> "Push":
        """The same push relative to a box that moved from ``old_pose`` to ``new_pose`` (7,)."""
        old = Rotation.from_quat(np.roll(old_pose[3:7], -1))
        turn = Rotation.from_quat(np.roll(new_pose[3:7], -1)) * old.inv()
        contact = new_pose[:3] + turn.apply(self.contact - old_pose[:3])
        direction = None if self.direction is None else turn.apply(self.direction)
        return Push(self.f, contact, turn.apply(self.normal), direction, self.x, self.penalty)


def push_direction(box_pose: np.ndarray, push_axis: int) -> np.ndarray:
    """(3,) horizontal unit vector, world frame, along which a push on face ``push_axis`` (see
    :func:`face_frame`) drives a box at ``box_pose`` (7,): the face's inward normal."""
    rot = Rotation.from_quat(np.roll(box_pose[3:7], -1)).as_matrix()
    normal = np.sign(push_axis) * rot[:, abs(push_axis) - 1]
    normal = np.array([normal[0], normal[1], 0.0])
    return normal / np.linalg.norm(normal)


def face_frame(box_pose: np.ndarray, push_axis: int, box_size) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pushed face of a box: centre, inward normal and tangent, world frame.

    Args:
        box_pose: (7,) ``[x, y, z, qw, qx, qy, qz]``.
        push_axis: signed box axis the push drives the box along: ``+1`` = +x, ``-1`` = −x,
            ``+2`` = +y, ``-2`` = −y (the face pushed is the opposite one).
        box_size: (3,) extents, metres.

    Returns:
        centre: (3,) face centre, metres; normal: (3,) horizontal unit inward normal;
        tangent: (3,) horizontal unit vector along the face (normal rotated +90° about z).
    """
    normal = push_direction(box_pose, push_axis)
    centre = box_pose[:3] - normal * 0.5 * float(box_size[abs(push_axis) - 1])
    tangent = np.array([-normal[1], normal[0], 0.0])
    return centre, normal, tangent


def pre_contact(box_pose: np.ndarray, push_axis: int, geometry: PushGeometry, offset: float = 0.0) -> np.ndarray:
    """(3,) end-effector position, metres, world frame, from which the rod pushes face
    ``push_axis`` (see :func:`face_frame`) of a box at ``box_pose`` (7,): behind the face by
    ``geometry.standoff``, ``offset`` metres along its tangent from its centre, at the pushing
    height."""
    centre, normal, tangent = face_frame(box_pose, push_axis, geometry.box_size)
    position = centre - normal * (ROD_RADIUS + geometry.standoff) + tangent * offset
    position[2] = geometry.site_z
    return position


def press_offset(env, force: np.ndarray) -> np.ndarray:
    """Goal offset (3,) metres that makes the OSC push with ``force`` ((3,) newtons, world frame).

    ``e = (Λ⁻¹ F + kd · v) / kp``: the controller's task force ``Λ (kp e − kd v)`` then equals
    ``F`` at the arm's current configuration and end-effector velocity ``v`` — the damping the
    controller would spend on the motion is added back, so a moving rod pushes with ``F`` too.
    """
    controller = env.robots[0].composite_controller.part_controllers["right"]
    if controller.mass_matrix is None:
        controller.update(force=True)
    lambda_pos_inv, velocity = press_terms(controller.J_pos, controller.mass_matrix, controller.ref_pos_vel)
    kp, kd = np.asarray(controller.kp[:3]), np.asarray(controller.kd[:3])
    return (lambda_pos_inv @ force + kd * velocity) / kp


def press_terms(j_pos: np.ndarray, mass_matrix: np.ndarray, velocity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The arm-state part of :func:`press_offset`: ``Λ⁻¹ = J_p M⁻¹ J_pᵀ`` (3, 3), m/(N s²)·s²,
    and the end-effector velocity (3,) m/s, from the controller's ``J_pos`` (3, n),
    ``mass_matrix`` (n, n) and ``ref_pos_vel`` (3,)."""
    j_pos = np.asarray(j_pos, dtype=float)
    return j_pos @ np.linalg.solve(mass_matrix, j_pos.T), np.array(velocity, dtype=float)


def push_action(env, push: Push, geometry: PushGeometry) -> np.ndarray:
    """IK(f, n): the OSC action (6,) ``[goal_pos (m, world), goal_rotvec (rad)]`` of a push.

    The rod's axis goes to ``ROD_RADIUS`` behind the contact point along ``normal`` (so its
    surface touches the face there), at the pushing height, and on by the press offset of the
    push's force vector.
    """
    site = push.contact - ROD_RADIUS * push.normal
    site = np.array([site[0], site[1], geometry.site_z])
    goal = site + press_offset(env, push.force)
    return np.concatenate([goal, DOWN_ROTVEC])


def hold_action(position: np.ndarray) -> np.ndarray:
    """OSC action (6,) holding the end-effector at ``position`` (3,) metres, rod down."""
    return np.concatenate([position, DOWN_ROTVEC])
