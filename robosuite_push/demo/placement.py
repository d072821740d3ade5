"""Putting a video's box motion on the robot's table: the report's ``T_O^{t_0}`` (eq. 1).

The video gives the box's motion relative to its first frame, ``M_i`` (planar: x, y, yaw in
the table plane). Where that motion happens on the robot's table is ours to choose: the start
pose ``T_O`` turns the net displacement to a chosen world heading and puts the path as close to
a preferred table point as the three rules below allow. ``P_i* = T_O · M_i``.

1. **On the table**: the box stays clear of the table's edges at every pose.
2. **In reach**: the rod, behind the pushed face, stays where the arm tracks it well
   (:data:`REACH` of the robot's base, :data:`MAX_AZIMUTH_DEG` of straight ahead).
3. **A clear start**: before the run the robot stands at its start pose, the rod hanging
   10 cm above the table (lower than the top of most boxes) where robosuite's home pose puts
   it; the approach lifts it straight up from there. The box's start pose keeps
   :attr:`Placement.clearance_m` between its footprint and the rod, so the approach never
   touches it. (A path centred on the preferred point regardless puts a short path's box, or
   a long box's far end, right where the rod hangs, and the rod knocks it before the first push.)

The search over placements is a grid of translations of the path (:func:`place_on_table`);
the one nearest the preferred point that meets the three rules wins. None: an input error.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from robosuite_push.config import SceneConfig
from robosuite_push.control.faces import dominant_push_axis
from robosuite_push.control.ride import face_axes, planar
from robosuite_push.env.pusher import ROD_RADIUS
from robosuite_push.errors import InputError

#: Where the Panda can hold its rod at pushing height (the shipped OSC gains): horizontal
#: distances from the robot's base, metres, and the largest angle from straight ahead (world +x),
#: degrees. Nearer the base the arm folds onto its elbow's joint limit, further to the side onto
#: its wrist's; near these limits it tracks its goal only to centimetres and its nullspace posture
#: drifts for seconds, so placement keeps :attr:`Placement.reach_margin_m` inside them where it can.
REACH = (0.40, 0.72)
MAX_AZIMUTH_DEG = 70.0


@dataclass(frozen=True)
class Placement:
    """Where the demo's path goes on the table.

    Attributes:
        heading_deg: world direction of the path's net displacement, degrees from +x
            (default +y: across the robot, where the Panda's reach is widest at table height).
        centre_xy: (2,) preferred world position of the midpoint between the path's start and end,
            metres; the path is moved from it only as far as the rules of the module need.
        clearance_m: smallest gap between the rod at the robot's start pose and the box at its
            start pose, metres.
        reach_margin_m: how far inside :data:`REACH` the rod should stay, metres: the arm tracks
            worst near the ends of its reach. Among the clear places whose margin is at least
            this (or, if there are none, the largest there is) the one nearest ``centre_xy`` wins.
        grid_m: spacing of the translations searched, metres.
    """

    heading_deg: float = 90.0
    centre_xy: tuple[float, float] = (-0.15, 0.0)
    clearance_m: float = 0.03
    reach_margin_m: float = 0.08
    grid_m: float = 0.01


@dataclass(frozen=True)
class RobotStart:
    """The robot before a run, as the placement needs it (world frame, metres).

    Attributes:
        base_xy: (2,) the robot base's position.
        rod_xy: (2,) the rod's axis at the start (home) pose.
    """

    base_xy: tuple[float, float]
    rod_xy: tuple[float, float]

    @classmethod
    def of_env(cls, env) -> "RobotStart":
        """Read from a freshly reset PushBox env."""
        data, model = env.sim.data, env.sim.model
        base = data.body_xpos[model.body_name2id("robot0_base")][:2]
        rod = data.site_xpos[env.robots[0].eef_site_id["right"]][:2]  # the site is on the rod's axis
        return cls(tuple(map(float, base)), tuple(map(float, rod)))


@functools.lru_cache(maxsize=8)
def robot_start(table_full_size: tuple[float, float, float] = SceneConfig.table_full_size) -> RobotStart:
    """:class:`RobotStart` of PushBox's Panda at a table of ``table_full_size`` (the base stands
    behind the table's edge, so it moves with the table's length). Builds one env per size."""
    from robosuite_push.env.factory import env_info, make_env

    scene = SceneConfig(table_full_size=tuple(table_full_size))
    env = make_env(env_info(scene, np.array([0.0, 0.0, scene.box_rest_z(), 1.0, 0.0, 0.0, 0.0])))
    try:
        return RobotStart.of_env(env)
    finally:
        env.close()


# --------------------------------------------------------------------------- pure geometry


def place_motion(motions: np.ndarray, scene: SceneConfig, heading_deg: float, centre_xy) -> np.ndarray:
    """World poses ``P_i* = T_O · M_i`` of a planar box motion, its net displacement along
    ``heading_deg`` and the midpoint of its start and end at ``centre_xy``.

    Args:
        motions: (T, 4, 4) box motion relative to its first pose (``M_0`` = identity), in the
            box's initial frame, metres; planar (z up).
        scene: gives the box's resting height.
        heading_deg: degrees from world +x.
        centre_xy: (2,) metres, world frame.

    Returns:
        (T, 7) poses ``[x, y, z, qw, qx, qy, qz]``, world frame, the box resting on the table.
    """
    d = motions[-1, :2, 3]
    yaw0 = np.deg2rad(heading_deg) - (np.arctan2(d[1], d[0]) if np.linalg.norm(d) > 1e-6 else 0.0)
    rot0 = Rotation.from_euler("z", yaw0)
    start = np.array([*centre_xy, scene.box_rest_z()]) - 0.5 * rot0.apply([d[0], d[1], 0.0])
    positions = start + rot0.apply(motions[:, :3, 3])
    positions[:, 2] = scene.box_rest_z()
    quats = (rot0 * Rotation.from_matrix(motions[:, :3, :3])).as_quat()  # (x, y, z, w)
    quats = np.roll(quats, 1, axis=1)
    quats *= np.where(quats[:, :1] < 0, -1.0, 1.0)  # w >= 0, one hemisphere
    return np.hstack([positions, quats])


def box_clearance(points_xy: np.ndarray, pose: np.ndarray, box_size) -> np.ndarray:
    """(N,) distance in the table plane from each point (N, 2) to the footprint of a box at
    ``pose`` (7,) of extents ``box_size`` (3,), metres (0 inside it)."""
    yaw = planar(pose)[2]
    c, s = np.cos(yaw), np.sin(yaw)
    rel = np.atleast_2d(points_xy) - pose[:2]
    local = np.column_stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]])
    outside = np.maximum(np.abs(local) - 0.5 * np.asarray(box_size[:2], dtype=float), 0.0)
    return np.linalg.norm(outside, axis=1)


def pusher_points(poses: np.ndarray, push_axis: int, box_size) -> np.ndarray:
    """(T, 2) where the rod's axis is when it touches the centre of face ``push_axis`` (see
    :func:`~robosuite_push.control.ik.face_frame`) of the box at each pose (T, 7), metres."""
    normal, _ = face_axes(planar(poses)[:, 2], push_axis)
    return poses[:, :2] - normal * (0.5 * float(box_size[abs(push_axis) - 1]) + ROD_RADIUS)


def reach_margin(rods: np.ndarray) -> np.ndarray:
    """How far inside the Panda's reach (:data:`REACH`, :data:`MAX_AZIMUTH_DEG`) each rod
    position (..., 2) is, metres (negative: outside), positions relative to the robot's base."""
    dist = np.linalg.norm(rods, axis=-1)
    side = np.deg2rad(MAX_AZIMUTH_DEG) - np.abs(np.arctan2(rods[..., 1], rods[..., 0]))
    return np.minimum(np.minimum(dist - REACH[0], REACH[1] - dist), dist * np.sin(np.minimum(side, np.pi / 2)))


def _feasible(poses: np.ndarray, shifts: np.ndarray, scene: SceneConfig, push_axis: int, robot: RobotStart,
              clearance_m: float, chunk: int = 4096) -> tuple[np.ndarray, np.ndarray]:
    """For each translation (S, 2) of ``poses`` (T, 7): the reach margin (S,), metres — how far
    the rod behind the pushed face stays inside :data:`REACH` over the whole path, ``-inf`` where
    the box would leave the table — and whether the start is clear (S,) bool."""
    half_table = 0.5 * np.asarray(scene.table_full_size[:2]) - 0.5 * float(np.hypot(*scene.box_size[:2]))
    table_xy = np.asarray(scene.table_offset[:2], dtype=float)
    lo, hi = poses[:, :2].min(0) - table_xy, poses[:, :2].max(0) - table_xy
    on_table = np.all((lo + shifts >= -half_table) & (hi + shifts <= half_table), axis=1)
    margin = np.full(len(shifts), -np.inf)
    rods = pusher_points(poses, push_axis, scene.box_size) - np.asarray(robot.base_xy)
    idx = np.flatnonzero(on_table)
    for k in range(0, len(idx), chunk):  # the table already rules out most
        part = idx[k : k + chunk]
        margin[part] = reach_margin(rods[None] + shifts[part, None]).min(1)
    # The rod's start against the translated start box: the rod translated back instead.
    gap = box_clearance(np.asarray(robot.rod_xy) - shifts, poses[0], scene.box_size)
    return margin, gap >= ROD_RADIUS + clearance_m


# --------------------------------------------------------------------------- placing and checking


def place_on_table(motions: np.ndarray, scene: SceneConfig, placement: Placement = Placement(),
                   robot: RobotStart | None = None, source: str = "path") -> np.ndarray:
    """World poses ``P_i* = T_O · M_i`` of a planar box motion, placed by the rules of the module.

    Args:
        motions: (T, 4, 4) box motion relative to its first pose, in the box's initial frame,
            metres; planar (z up).
        scene: the box and the table.
        placement: heading, preferred centre, clearance, grid.
        robot: the robot's base and start pose (default: :func:`robot_start` of the table).
        source: names the demo in error messages.

    Returns:
        (T, 7) poses ``[x, y, z, qw, qx, qy, qz]``, world frame, the box resting on the table.

    Raises:
        InputError: no translation keeps the path on the table and in reach, or none of those
            keeps the box's start clear of the robot's start pose.
    """
    robot = robot or robot_start(tuple(scene.table_full_size))
    poses = place_motion(motions, scene, placement.heading_deg, placement.centre_xy)
    axis = dominant_push_axis(poses)
    n = int(np.ceil(max(scene.table_full_size[:2]) / placement.grid_m))
    g = placement.grid_m * np.arange(-n, n + 1)
    shifts = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    shifts = shifts[np.lexsort((shifts[:, 1], shifts[:, 0], np.round(np.hypot(*shifts.T), 9)))]  # nearest first
    margin, clear = _feasible(poses, shifts, scene, axis, robot, placement.clearance_m)
    ok = margin >= 0.0
    if not ok.any():
        raise InputError(f"{source}: no place on the table where the Panda can follow this path at heading "
                         f"{placement.heading_deg:g} deg (it must stay on the table and the pusher within "
                         f"{REACH[0]:.2f}-{REACH[1]:.2f} m of the robot's base, {MAX_AZIMUTH_DEG:g} deg of "
                         f"straight ahead)")
    if not (ok & clear).any():
        raise InputError(f"{source}: every place on the table where the Panda can follow this path puts the box "
                         f"within {placement.clearance_m * 100:g} cm of the robot's pusher at its start pose")
    # The arm tracks worst near the ends of its reach: of the clear places with at least
    # `reach_margin_m` to spare (or else the most there is), the one nearest the preferred point.
    margin = np.where(clear, margin, -np.inf)
    good = margin >= min(margin.max(), placement.reach_margin_m) - 1e-9
    out = poses.copy()
    out[:, :2] += shifts[int(np.argmax(good))]
    return out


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
    rods = pusher_points(poses, push_axis, scene.box_size) - np.asarray(base_xy)
    bad = reach_margin(rods) < 0.0
    if bad.any():
        i = int(np.argmax(bad))
        dist, azimuth = np.linalg.norm(rods[i]), np.rad2deg(np.arctan2(rods[i, 1], rods[i, 0]))
        raise InputError(
            f"{source}: trajectory the Panda cannot reach: at step {i} the pusher would be {dist:.2f} m from the "
            f"robot's base at {azimuth:.0f} deg (reach {REACH[0]:.2f}-{REACH[1]:.2f} m, within "
            f"{MAX_AZIMUTH_DEG:g} deg of straight ahead)"
        )


def check_clear_start(start_pose: np.ndarray, scene: SceneConfig, robot: RobotStart, source: str,
                      clearance_m: float = 0.01) -> None:
    """Raise :class:`InputError` if the box at ``start_pose`` (7,) lies within ``clearance_m`` of
    the rod at the robot's start pose: the approach would knock it before the first push.

    (Placement keeps :attr:`Placement.clearance_m`; a demo placed by hand only has to keep this
    much, the least the rod's lift-off needs.)"""
    gap = float(box_clearance(np.asarray(robot.rod_xy)[None], start_pose, scene.box_size)[0]) - ROD_RADIUS
    if gap < clearance_m:
        raise InputError(f"{source}: the box starts {max(gap, 0.0) * 100:.1f} cm from the robot's pusher at its "
                         f"start pose (at x={robot.rod_xy[0]:.3f}, y={robot.rod_xy[1]:.3f} m; at least "
                         f"{clearance_m * 100:g} cm needed): the approach would knock it")


def moved_start(demo, dx_mm: float, dy_mm: float, dyaw_deg: float):
    """``demo`` with the box's start pose (``env_info["box_init_pose"]``) moved by ``dx_mm``,
    ``dy_mm`` (world frame, millimetres) and turned by ``dyaw_deg`` about world z, its targets
    unchanged: a start the demo does not dictate."""
    import dataclasses

    pose = np.asarray(demo.env_info["box_init_pose"], dtype=float)
    quat = (Rotation.from_euler("z", dyaw_deg, degrees=True) * Rotation.from_quat(np.roll(pose[3:], -1))).as_quat()
    moved = [pose[0] + 1e-3 * dx_mm, pose[1] + 1e-3 * dy_mm, pose[2], *np.roll(quat, 1)]
    return dataclasses.replace(demo, env_info={**demo.env_info, "box_init_pose": [float(v) for v in moved]})
