"""Trajectory-tracking metrics, exactly as Table I of the report compares them, and the split of
the position error along and across the track.

All functions take (T, 7) pose arrays ``[x, y, z, qw, qx, qy, qz]`` in metres, achieved and
target at the same control steps, and are pure.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def position_errors(achieved: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(T,) ``‖p_i − p_i*‖₂``, metres."""
    return np.linalg.norm(achieved[:, :3] - target[:, :3], axis=1)


def quaternion_differences(achieved: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(T,) ``1 − |q_i · q_i*|`` (0 for equal orientations, sign of the quaternion ignored)."""
    return 1.0 - np.abs(np.sum(achieved[:, 3:7] * target[:, 3:7], axis=1))


def yaw_errors(achieved: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(T,) signed yaw (about world z) of achieved relative to target, radians in (−π, π]."""
    yaw_a = Rotation.from_quat(achieved[:, [4, 5, 6, 3]]).as_euler("ZYX")[:, 0]
    yaw_t = Rotation.from_quat(target[:, [4, 5, 6, 3]]).as_euler("ZYX")[:, 0]
    return (yaw_a - yaw_t + np.pi) % (2 * np.pi) - np.pi


def track_errors(achieved: np.ndarray, target: np.ndarray,
                 min_step_m: float = 5e-5) -> tuple[np.ndarray, np.ndarray]:
    """(T,) along-track and (T,) cross-track position errors in the table plane, metres.

    The track's heading at step i is the direction of the targets' central difference there
    (one-sided at the ends). Along-track is positive with the box ahead of its target,
    cross-track positive with the box to the left of the track (counter-clockwise of the
    heading). Where the target moves less than ``min_step_m`` a step (at 20 Hz, 1 mm/s by
    default) the track has no heading, and both are NaN.
    """
    xy = np.asarray(target, dtype=float)[:, :2]
    step = np.gradient(xy, axis=0) if len(xy) > 1 else np.zeros_like(xy)  # one pose has no heading
    length = np.linalg.norm(step, axis=1)
    moving = length >= min_step_m
    heading = np.divide(step, length[:, None], out=np.zeros_like(step), where=moving[:, None])
    d = achieved[:, :2] - target[:, :2]
    along = np.where(moving, np.sum(d * heading, axis=1), np.nan)
    cross = np.where(moving, heading[:, 0] * d[:, 1] - heading[:, 1] * d[:, 0], np.nan)
    return along, cross


def summary(achieved: np.ndarray, target: np.ndarray) -> dict[str, float | None]:
    """The figures a run reports, for people (cm and degrees) as the report gives them, and
    the position error split along and across the track (:func:`track_errors`: means of the
    absolute values over the steps whose target moves; ``None`` if none does)."""
    pos = position_errors(achieved, target)
    yaw = np.abs(yaw_errors(achieved, target))
    along, cross = track_errors(achieved, target)
    moving = ~np.isnan(along)
    return {
        "mean_position_error_cm": float(100 * pos.mean()),
        "mean_quaternion_difference": float(quaternion_differences(achieved, target).mean()),
        "mean_yaw_error_deg": float(np.degrees(yaw.mean())),
        "max_yaw_error_deg": float(np.degrees(yaw.max())),
        "final_position_error_cm": float(100 * pos[-1]),
        "max_position_error_cm": float(100 * pos.max()),
        "mean_along_track_error_cm": float(100 * np.abs(along[moving]).mean()) if moving.any() else None,
        "mean_cross_track_error_cm": float(100 * np.abs(cross[moving]).mean()) if moving.any() else None,
    }


def pre_push_motion(before: np.ndarray, start: np.ndarray) -> dict[str, float]:
    """How far the box moved in the table plane before the first push: from its start pose
    ``start`` (7,) (``env_info["box_init_pose"]``) to its pose ``before`` (7,) the first push. Millimetres (x, y) and
    degrees (yaw), for people; a clean start leaves both at zero."""
    before, start = np.asarray(before, dtype=float)[None], np.asarray(start, dtype=float)[None]
    return {
        "pre_push_displacement_mm": float(1000 * np.linalg.norm(before[0, :2] - start[0, :2])),
        "pre_push_rotation_deg": float(abs(np.degrees(yaw_errors(before, start)[0]))),
    }


def recontact_motion(after_push: np.ndarray, before_push: np.ndarray) -> dict[str, float]:
    """How far the box moved in the table plane while the rod changed face: from its pose after
    the last push on the old face, ``after_push`` (K, 7), to its pose at the first push on the
    new one, ``before_push`` (K, 7), one row per re-contact. The rod is off the box then, so
    what moves it is what the last push left it: its slide, and the rod's own run-on in the
    back-off's first control step. No push plans for it. Millimetres, for people: the mean and
    the largest over the K re-contacts (a run's ``face_switches``), zeros if there was none."""
    moved = 1000 * np.linalg.norm(np.asarray(before_push, dtype=float)[:, :2] - np.asarray(after_push, dtype=float)[:, :2],
                                  axis=1)
    return {"recontact_motion_mm_mean": float(moved.mean()) if len(moved) else 0.0,
            "recontact_motion_mm_max": float(moved.max()) if len(moved) else 0.0}


def pose_cost(achieved: np.ndarray, target: np.ndarray, w_l: float) -> np.ndarray:
    """The report's objective (eq. 3), ``‖p − p*‖₂ + w_l (1 − |q · q*|)``, for (N, 7) poses.

    Args:
        achieved: (N, 7) or (7,) poses.
        target: (7,) target pose.
        w_l: weight of the orientation term (metres per unit of quaternion difference).
    """
    achieved = np.atleast_2d(achieved)
    return np.linalg.norm(achieved[:, :3] - target[:3], axis=1) + w_l * (
        1.0 - np.abs(achieved[:, 3:7] @ target[3:7])
    )
