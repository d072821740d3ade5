"""Rides: the aims (targets with the box's error decayed) and where the rod goes on their faces."""

from __future__ import annotations

import numpy as np
import pytest

from robosuite_push.control.ride import aim_poses, face_axes, planar, ride_goals, wrap
from robosuite_push.env.pusher import ROD_RADIUS


def pose(x, y, yaw, z=0.85):
    return np.array([x, y, z, np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def test_planar_and_wrap():
    assert planar(pose(0.1, -0.2, 0.3)) == pytest.approx([0.1, -0.2, 0.3])
    assert wrap(np.array([np.pi + 0.1, -np.pi - 0.1])) == pytest.approx([-np.pi + 0.1, np.pi - 0.1])


def test_aims_decay_the_error_and_unwrap_the_targets():
    targets = np.array([pose(0.0, 0.01 * k, np.pi - 0.01 + 0.01 * k) for k in range(4)])  # crosses ±π
    box = pose(0.003, -0.002, np.pi - 0.01 - 0.02)
    aims = aim_poses(box, targets, 0.5)
    error = np.array([0.003, -0.002, -0.02])
    for h in range(3):
        want = np.array([0.0, 0.01 * (h + 1), np.pi - 0.01 + 0.01 * (h + 1)]) + error * 0.5 ** (h + 1)
        assert aims[h] == pytest.approx(want, abs=1e-12)
    assert aim_poses(box, targets, 0.0)[:, :2] == pytest.approx(planar(targets[1:])[:, :2])


@pytest.mark.parametrize("axis", [1, -1, 2, -2])
def test_ride_puts_the_rod_on_the_aims_face(axis):
    size = (0.25, 0.16, 0.14)
    aims = np.array([[0.1, 0.2, 0.4], [0.11, 0.2, 0.45]])
    offsets, depths = np.array([0.0, 0.03]), np.array([0.0, 0.004])
    goals = ride_goals(aims, axis, size, offsets, depths, rod_now=np.array([0.0, 0.0, 0.9]), lag=np.zeros(3),
                       site_z=0.838, control_freq=20.0)
    assert goals.shape == (2, 2, 3) and np.all(goals[..., 2] == 0.838)
    half = 0.5 * size[abs(axis) - 1]
    for k in range(2):
        for h in range(2):
            normal, tangent = face_axes(aims[h, 2], axis)
            rel = goals[k, h, :2] - aims[h, :2]
            assert rel @ normal == pytest.approx(-(half + ROD_RADIUS - depths[k]))
            assert rel @ tangent == pytest.approx(offsets[k])


def test_ride_leads_the_goal_by_the_controllers_lag():
    aims = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]])
    size = (0.2, 0.1, 0.1)
    still = ride_goals(aims, 1, size, np.zeros(1), np.zeros(1), np.array([-0.112, 0.0, 0.8]), np.zeros(3), 0.8, 20.0)
    lead = ride_goals(aims, 1, size, np.zeros(1), np.zeros(1), np.array([-0.112, 0.0, 0.8]), np.full(3, 0.1), 0.8, 20.0)
    # the second step's rod moves 1 cm in 1/20 s: 0.2 m/s, led by 0.1 s of it
    assert lead[0, 1, 0] - still[0, 1, 0] == pytest.approx(0.02)
    assert lead[0, 0, :2] == pytest.approx(still[0, 0, :2])  # the first step starts where the rod is
