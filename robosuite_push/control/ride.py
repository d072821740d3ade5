"""Pushing by position: the rod rides on an aim pose.

The force pushes of :mod:`robosuite_push.control.ik` say how hard to press; how the box then
moves is left to its unknown mass and friction. A *ride* says where the rod goes instead: at
each control step the rod's axis is placed on the pushed face of an **aim pose** — the target
pose, with the box's current error to it decayed step by step — at an offset along the face and
pressed a few millimetres into it. The operational-space controller then carries the rod along
the aim's face as the targets move and turn: a box that lags is pushed harder, one ahead is
left alone. Which offset (it sets how the box turns) and how deep (how hard) are the search's.

Pure functions. Frames and units: world frame, metres, radians; poses
``[x, y, z, qw, qx, qy, qz]``; faces named by the signed box axis a push on them drives the box
along (:func:`~robosuite_push.control.ik.face_frame`).
"""

from __future__ import annotations

import numpy as np

from robosuite_push.env.pusher import ROD_RADIUS


def planar(poses: np.ndarray) -> np.ndarray:
    """(..., 3) ``[x, y, yaw]`` of poses (..., 7), yaw in radians."""
    poses = np.asarray(poses, dtype=float)
    w, x, y, z = poses[..., 3], poses[..., 4], poses[..., 5], poses[..., 6]
    return np.stack([poses[..., 0], poses[..., 1], np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))], axis=-1)


def wrap(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped to [−π, π), radians."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def aim_poses(box_pose: np.ndarray, targets: np.ndarray, decay: float) -> np.ndarray:
    """(H, 3) ``[x, y, yaw]`` aims of the next H steps: target ``h`` plus the box's error to the
    target now times ``decay ** h`` (``decay`` in [0, 1): how much of an error is left a step on).

    Args:
        box_pose: (7,) the box now.
        targets: (H + 1, 7) the target now, then the next H.
        decay: per control step.
    """
    now, ahead = planar(box_pose), planar(targets)
    ahead[:, 2] = np.unwrap(ahead[:, 2])
    error = now - ahead[0]
    error[2] = wrap(error[2])
    return ahead[1:] + error[None] * (decay ** np.arange(1, len(ahead)))[:, None]


#: Direction of each face's inward normal from the box's +x axis, radians (faces named by the
#: signed box axis a push on them drives the box along).
FACE_ANGLE = {1: 0.0, -1: np.pi, 2: 0.5 * np.pi, -2: -0.5 * np.pi}


def face_axes(yaw: np.ndarray, push_axis: int) -> tuple[np.ndarray, np.ndarray]:
    """The pushed face's inward normal and tangent (normal turned +90° about z), (..., 2) each,
    for boxes of yaw (...,) radians."""
    angle = np.asarray(yaw, dtype=float) + FACE_ANGLE[push_axis]
    normal = np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    return normal, np.stack([-normal[..., 1], normal[..., 0]], axis=-1)


def ride_goals(aims: np.ndarray, push_axis: int, box_size, offset: np.ndarray, depth: np.ndarray,
               rod_now: np.ndarray, lag: np.ndarray, site_z: float, control_freq: float) -> np.ndarray:
    """(N, H, 3) end-effector goals of N rides over the H aims.

    The rod's axis touches the aim's face at ``offset`` along it, ``depth`` into it; the goal
    leads it by the controller's lag at that speed (an OSC ``kp (g − x) − kd v`` trails a goal
    moving at ``v`` by ``(kd / kp) v``).

    Args:
        aims: (H, 3) ``[x, y, yaw]`` (:func:`aim_poses`).
        push_axis: the face.
        box_size: (3,) box extents, metres.
        offset: (N,) contact offsets along the face's tangent from its centre, metres; or (N, H),
            one per step (a ride whose contact moves).
        depth: (N,) or (N, H) how far the rod presses into the face, metres.
        rod_now: (3,) the end-effector's position now (the first step's speed is from it).
        lag: (3,) the controller's ``kd / kp`` per axis, seconds.
        site_z: world height of the end-effector site while pushing, metres.
        control_freq: control steps per second.
    """
    normal, tangent = face_axes(aims[:, 2], push_axis)  # (H, 2)
    half = 0.5 * float(box_size[abs(push_axis) - 1])
    offset, depth = (np.asarray(a, dtype=float) for a in (offset, depth))
    offset, depth = (a[:, None, None] if a.ndim == 1 else a[..., None] for a in (offset, depth))
    rods = aims[None, :, :2] - normal[None] * (half + ROD_RADIUS - depth) + tangent[None] * offset  # (N, H, 2)
    previous = np.concatenate([np.broadcast_to(np.asarray(rod_now[:2], dtype=float), (len(rods), 1, 2)), rods[:, :-1]],
                              axis=1)
    speed = (rods - previous) * control_freq  # m/s
    goals = rods + np.asarray(lag[:2]) * speed
    return np.concatenate([goals, np.full(goals.shape[:2] + (1,), site_z)], axis=2)
