"""The metrics of Table I, on poses whose errors are known."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from robosuite_push.metrics import (
    pose_cost, position_errors, quaternion_differences, recontact_motion, summary, yaw_errors,
)


def poses(xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    q = Rotation.from_euler("z", np.asarray(yaw)[:, None]).as_quat().reshape(-1, 4)
    return np.column_stack([xy, np.full(len(yaw), 0.85), q[:, 3], q[:, :3]])


def test_known_errors():
    t = np.linspace(0, 1, 11)
    target = poses(np.column_stack([t, 0 * t]), 0 * t)
    achieved = poses(np.column_stack([t, 0 * t + 0.02]), np.full(11, np.deg2rad(2.0)))
    np.testing.assert_allclose(position_errors(achieved, target), 0.02)
    np.testing.assert_allclose(np.degrees(yaw_errors(achieved, target)), 2.0)
    np.testing.assert_allclose(quaternion_differences(achieved, target), 1 - np.cos(np.deg2rad(1.0)))
    s = summary(achieved, target)
    assert abs(s["mean_position_error_cm"] - 2.0) < 1e-9 and abs(s["mean_yaw_error_deg"] - 2.0) < 1e-9


def test_quaternion_sign_does_not_count():
    target = poses(np.zeros((1, 2)), np.array([0.3]))
    flipped = target.copy()
    flipped[:, 3:] *= -1
    assert quaternion_differences(flipped, target)[0] < 1e-12
    assert pose_cost(flipped, target[0], w_l=100.0)[0] < 1e-12


def test_yaw_wraps():
    a, b = poses(np.zeros((1, 2)), np.array([np.pi - 0.01])), poses(np.zeros((1, 2)), np.array([-np.pi + 0.01]))
    assert abs(yaw_errors(a, b)[0] + 0.02) < 1e-9


def test_pose_cost_is_eq3():
    target = poses(np.zeros((1, 2)), np.array([0.0]))[0]
    cand = poses(np.array([[0.03, 0.04]]), np.array([np.deg2rad(10.0)]))
    expected = 0.05 + 7.0 * (1 - np.cos(np.deg2rad(5.0)))
    assert abs(pose_cost(cand, target, w_l=7.0)[0] - expected) < 1e-12


def test_track_errors_split_the_offset_along_and_across_the_motion():
    """A track along +y that then rests: an offset to +x is across it (to the right, negative),
    an offset along +y is ahead; resting steps have no heading."""
    from robosuite_push.metrics import track_errors

    y = np.concatenate([np.linspace(0.0, 0.1, 11), np.full(4, 0.1)])
    target = poses(np.column_stack([0 * y, y]), 0 * y)
    right = poses(np.column_stack([0 * y + 0.004, y]), 0 * y)
    ahead = poses(np.column_stack([0 * y, y + 0.003]), 0 * y)

    along, cross = track_errors(right, target)
    moving = ~np.isnan(along)
    # step 11, the first at rest, still has half a step of motion in its central difference
    assert moving[:11].all() and not moving[12:].any()
    np.testing.assert_allclose(cross[:11], -0.004, atol=1e-12)
    np.testing.assert_allclose(along[:11], 0.0, atol=1e-12)
    along, cross = track_errors(ahead, target)
    np.testing.assert_allclose(along[:11], 0.003, atol=1e-12)
    np.testing.assert_allclose(cross[:11], 0.0, atol=1e-12)

    s = summary(right, target)
    assert abs(s["mean_cross_track_error_cm"] - 0.4) < 1e-9 and abs(s["mean_along_track_error_cm"]) < 1e-9
    resting = poses(np.zeros((5, 2)), np.zeros(5))
    s = summary(resting, resting)
    assert s["mean_cross_track_error_cm"] is None and s["mean_along_track_error_cm"] is None


def test_recontact_motion_is_the_planar_travel_in_mm():
    after = np.array([[0.0, 0.0, 0.05, 1, 0, 0, 0], [0.1, 0.2, 0.05, 1, 0, 0, 0]])
    before = after.copy()
    before[0, :3] += [0.003, 0.004, 0.01]  # 5 mm across the table; height does not count
    m = recontact_motion(after, before)
    assert m == {"recontact_motion_mm_mean": pytest.approx(2.5), "recontact_motion_mm_max": pytest.approx(5.0)}
    assert recontact_motion(np.zeros((0, 7)), np.zeros((0, 7))) == {
        "recontact_motion_mm_mean": 0.0, "recontact_motion_mm_max": 0.0}
