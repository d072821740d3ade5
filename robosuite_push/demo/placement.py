"""Putting a video's box motion on the robot's table: the report's ``T_O^{t_0}`` (eq. 1).

The video gives the box's motion relative to its first frame, ``M_i`` (planar: x, y, yaw in
the table plane). Where that motion happens on the robot's table is ours to choose: the start
pose ``T_O`` is picked so that the net displacement points along a chosen world heading and
the path is centred on a chosen table point, where the Panda can keep its rod behind the box
for the whole push. ``P_i* = T_O · M_i``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from robosuite_push.config import SceneConfig
from robosuite_push.control.ik import face_frame
from robosuite_push.env.pusher import ROD_RADIUS
from robosuite_push.errors import InputError

#: Horizontal distances from the robot's base within which the Panda holds its rod at pushing
#: height with millimetre tracking (measured with the shipped OSC gains), metres.
REACH = (0.30, 0.70)


@dataclass(frozen=True)
class Placement:
    """Where the demo's path goes on the table.

    Attributes:
        heading_deg: world direction of the path's net displacement, degrees from +x
            (default +y: across the robot, where the Panda's reach is widest at table height).
        centre_xy: (2,) world position of the midpoint between the path's start and end, metres.
    """

    heading_deg: float = 90.0
    centre_xy: tuple[float, float] = (-0.15, 0.0)


def place_on_table(motions: np.ndarray, scene: SceneConfig, placement: Placement = Placement()) -> np.ndarray:
    """World poses ``P_i* = T_O · M_i`` of a planar box motion.

    Args:
        motions: (T, 4, 4) box motion relative to its first pose (``M_0`` = identity), in the
            box's initial frame, metres; planar (z up).
        scene: gives the box's resting height.
        placement: heading and centre of the path.

    Returns:
        (T, 7) poses ``[x, y, z, qw, qx, qy, qz]``, world frame, the box resting on the table.
    """
    d = motions[-1, :2, 3]
    yaw0 = np.deg2rad(placement.heading_deg) - (np.arctan2(d[1], d[0]) if np.linalg.norm(d) > 1e-6 else 0.0)
    rot0 = Rotation.from_euler("z", yaw0)
    start = np.array([*placement.centre_xy, scene.box_rest_z()]) - 0.5 * rot0.apply([d[0], d[1], 0.0])
    positions = start + rot0.apply(motions[:, :3, 3])
    positions[:, 2] = scene.box_rest_z()
    quats = (rot0 * Rotation.from_matrix(motions[:, :3, :3])).as_quat()  # (x, y, z, w)
    quats = np.roll(quats, 1, axis=1)
    quats *= np.where(quats[:, :1] < 0, -1.0, 1.0)  # w >= 0, one hemisphere
    return np.hstack([positions, quats])


def check_reachable(
    poses: np.ndarray, scene: SceneConfig, push_axis: int, base_xy: np.ndarray, source: str
) -> None:
    """Raise :class:`InputError` unless the box stays on the table and the rod, behind the pushed
    face, stays within :data:`REACH` of the robot's base for every pose.

    Args:
        poses: (T, 7) world-frame target poses.
        push_axis: signed box axis pushed along (see :func:`~robosuite_push.control.ik.face_frame`).
        base_xy: (2,) world position of the robot's base, metres.
        source: names the demo in the message.
    """
    half_table = 0.5 * np.asarray(scene.table_full_size[:2])
    margin = 0.5 * float(np.hypot(*scene.box_size[:2]))
    off_table = np.any(np.abs(poses[:, :2] - np.asarray(scene.table_offset[:2])) > half_table - margin, axis=1)
    if off_table.any():
        i = int(np.argmax(off_table))
        raise InputError(f"{source}: the box leaves the table at step {i} (x={poses[i, 0]:.3f}, y={poses[i, 1]:.3f} m)")
    rods = np.array([face_frame(p, push_axis, scene.box_size)[0][:2] - face_frame(p, push_axis, scene.box_size)[1][:2]
                     * ROD_RADIUS for p in poses])
    dist = np.linalg.norm(rods - base_xy, axis=1)
    bad = (dist < REACH[0]) | (dist > REACH[1])
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(
            f"{source}: trajectory the Panda cannot reach: at step {i} the pusher would be {dist[i]:.2f} m "
            f"from the robot's base (reach {REACH[0]:.2f}-{REACH[1]:.2f} m)"
        )
