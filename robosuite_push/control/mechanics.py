"""The mechanics of pushing a box on a table: which push makes a wanted motion.

A pushed box slides quasi-statically: its friction on the table stops it within millimetres of
the push's end (μg ≈ 5 m/s²), so its motion at any moment is the twist whose friction balances
the push (Lynch & Mason, "Stable pushing", 1996). With Coulomb friction the friction's *direction*
depends only on the twist's direction — not on the speed, the mass or the coefficient — so the
push that makes a wanted twist is known up to its size from the box's geometry alone:

1. :func:`friction_wrench`: the wrench the table's friction puts on the box for a twist, from
   the box's support points (MuJoCo holds a box on a table by its four bottom corners);
2. :func:`pushes_for_wrench`: where a point pusher on each face must touch, and in which
   direction it must push, to apply that wrench; whether that lies inside the face and the
   friction cone (the *motion cone*: the wanted motion is one the pusher can make from there).

The size of the push — how hard — is left to the search, which sees the real box's speed.

Frames and units: the box frame (x along ``box_size[0]``, y along ``box_size[1]``, origin at
its centre), metres, radians; twists ``(vx, vy, ω)`` of the box's centre, wrenches
``(fx, fy, m)`` with the moment about the centre. Faces are named by the signed axis a push on
them drives the box along, as in :func:`~robosuite_push.control.ik.face_frame`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robosuite_push.control.ride import planar, wrap

#: The four pushable faces (see :func:`~robosuite_push.control.ik.face_frame`).
PUSH_AXES = (1, -1, 2, -2)


def support_points(box_size) -> np.ndarray:
    """(4, 2) where the box rests on the table, box frame, metres: its bottom corners."""
    hx, hy = 0.5 * float(box_size[0]), 0.5 * float(box_size[1])
    return np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])


def friction_wrench(twist: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(..., 3) the wrench ``(fx, fy, m)`` a push must apply to keep a box sliding with
    ``twist`` (..., 3) ``(vx, vy, ω)``: minus the table's Coulomb friction, per unit of the
    friction force ``μ N`` (the load shared equally by the support ``points`` (P, 2))."""
    twist = np.asarray(twist, dtype=float)
    v = twist[..., None, :2] + twist[..., None, 2:3] * np.stack([-points[:, 1], points[:, 0]], axis=-1)
    speed = np.linalg.norm(v, axis=-1, keepdims=True)
    u = np.divide(v, speed, out=np.zeros_like(v), where=speed > 1e-12)  # each point's sliding direction
    f = u.mean(axis=-2)
    m = (points[:, 0] * u[..., 1] - points[:, 1] * u[..., 0]).mean(axis=-1)
    return np.concatenate([f, m[..., None]], axis=-1)


@dataclass(frozen=True)
class FaceGeometry:
    """Face ``axis`` of a box: inward normal and tangent (box frame), the distance from the
    centre to the face and the face's half-width, metres."""

    axis: int
    normal: np.ndarray
    tangent: np.ndarray
    depth: float
    half_width: float


def faces(box_size) -> list[FaceGeometry]:
    """The four pushable faces of a box of ``box_size`` (3,), in :data:`PUSH_AXES` order."""
    out = []
    for axis in PUSH_AXES:
        k = abs(axis) - 1
        normal = np.zeros(2)
        normal[k] = float(np.sign(axis))
        tangent = np.array([-normal[1], normal[0]])
        out.append(FaceGeometry(axis, normal, tangent, 0.5 * float(box_size[k]), 0.5 * float(box_size[1 - k])))
    return out


@dataclass(frozen=True)
class FacePush:
    """How a point pusher on one face applies a wrench.

    Attributes:
        axis: the face.
        offset: contact point along the face's tangent from its centre, metres.
        angle: of the force from the face's inward normal, towards the tangent, radians.
        inside: the contact lies on the face (within its half-width less the margin).
        in_cone: the force lies inside the friction cone (``|angle| ≤ atan μ``).
        push_side: the force points into the box (a pusher cannot pull).
    """

    axis: int
    offset: float
    angle: float
    inside: bool
    in_cone: bool
    push_side: bool

    @property
    def feasible(self) -> bool:
        return self.inside and self.in_cone and self.push_side


def pushes_for_wrench(wrench: np.ndarray, box_size, mu: float, margin: float = 0.0) -> list[FacePush]:
    """For each face (:data:`PUSH_AXES` order): the contact point and the force direction with
    which a point push applies ``wrench`` (3,) ``(fx, fy, m)``, box frame, and whether it can.

    The force's line of action must give the moment: on a face at depth ``a`` with inward normal
    ``n`` and tangent ``t``, a force with components ``f_n``, ``f_t`` at offset ``s`` has moment
    ``m = −a f_t − s f_n``, so ``s = −(m + a f_t) / f_n``.
    """
    f, m = np.asarray(wrench[:2], dtype=float), float(wrench[2])
    out = []
    for face in faces(box_size):
        fn, ft = float(f @ face.normal), float(f @ face.tangent)
        if fn <= 1e-12:
            out.append(FacePush(face.axis, 0.0, float(np.sign(ft)) * np.pi / 2, False, False, False))
            continue
        s = -(m + face.depth * ft) / fn
        angle = float(np.arctan2(ft, fn))
        out.append(FacePush(face.axis, float(s), angle, abs(s) <= face.half_width - margin,
                            abs(angle) <= np.arctan(mu), True))
    return out


def twist_of(box_pose: np.ndarray, goal: np.ndarray, dt: float) -> np.ndarray:
    """(3,) the box-frame twist ``(vx, vy, ω)`` that takes a box from ``box_pose`` (7,) to
    ``goal`` (7,) (world frame) in ``dt`` seconds, planar."""
    yaw = planar(box_pose)[2]
    c, s = np.cos(yaw), np.sin(yaw)
    d = (np.asarray(goal[:2]) - box_pose[:2]) / dt
    turn = wrap(planar(goal)[2] - yaw)
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], turn / dt])


def wanted_motion_feasible(box_pose: np.ndarray, goal_pose: np.ndarray, push_axis: int, box_size, mu: float,
                           dt: float, margin: float = 0.0, still: float = 0.005) -> bool:
    """Whether a point pusher on face ``push_axis`` can make the box go from ``box_pose`` to
    ``goal_pose`` (7,) in ``dt`` seconds, by the quasi-static model of this module: the twist's
    push lies on the face (less ``margin``) and inside the friction cone ``atan mu``. A wanted
    motion slower than ``still`` m/s is feasible (nothing to push)."""
    twist = twist_of(box_pose, goal_pose, dt)
    if np.hypot(twist[0], twist[1]) < still:
        return True
    wrench = friction_wrench(twist, support_points(box_size))
    return pushes_for_wrench(wrench, box_size, mu, margin)[PUSH_AXES.index(push_axis)].feasible


#: What :func:`path_feasibility` finds of a step of a path.
STILL, FEASIBLE, OUTSIDE_CONE, OFF_FACE = "still", "feasible", "outside the cone", "off the face"


def path_feasibility(target_poses: np.ndarray, box_size, mu: float, dt: float, ahead: int = 2,
                     margin: float = 0.0, still: float = 0.005) -> list[str]:
    """Which steps of a path a point pusher can make at all, from any contact on any face, by the
    quasi-static model of this module: the motion of step ``i`` is the twist from
    ``target_poses[i]`` to ``target_poses[i + ahead]``.

    Args:
        target_poses: (T, 7) the path, world frame.
        box_size: (3,) box extents, metres.
        mu: the pusher–box friction coefficient (the cone's half-angle is ``atan mu``).
        dt: seconds between two poses of the path.
        ahead: steps the motion of a step is taken over (smooths a tremor).
        margin: metres kept from the faces' edges.
        still: m/s; slower motions need no push.

    Returns:
        (T − ahead,) one of :data:`STILL`, :data:`FEASIBLE` (some face can make it),
        :data:`OUTSIDE_CONE` (every face that could push it would have to push outside its friction
        cone: the path slides the box more sideways than the rod can drag it) and
        :data:`OFF_FACE` (a push inside a cone would have to touch beyond a face's edge: the path
        turns faster, for its speed, than an off-centre push turns the box, or slides it so far
        sideways that the push's line through the centre leaves the face).
    """
    target_poses = np.asarray(target_poses, dtype=float)
    points = support_points(box_size)
    out = []
    for i in range(len(target_poses) - ahead):
        twist = twist_of(target_poses[i], target_poses[i + ahead], ahead * dt)
        if np.hypot(twist[0], twist[1]) < still:
            out.append(STILL)
            continue
        pushes = pushes_for_wrench(friction_wrench(twist, points), box_size, mu, margin)
        if any(p.feasible for p in pushes):
            out.append(FEASIBLE)
        elif any(p.push_side and p.in_cone for p in pushes):
            out.append(OFF_FACE)
        else:
            out.append(OUTSIDE_CONE)
    return out
