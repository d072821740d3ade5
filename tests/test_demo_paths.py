"""The project's own test paths: what they turn, and that the shipped demos are theirs."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from robosuite_push.demo.io import read_demo
from robosuite_push.demo.paths import arc, l_turn, minimum_jerk, s_curve
from tests.conftest import ROOT


def yaw(poses: np.ndarray) -> np.ndarray:
    return np.unwrap(Rotation.from_quat(poses[:, [4, 5, 6, 3]]).as_euler("xyz")[:, 2])


def test_minimum_jerk_rests_at_both_ends():
    s = minimum_jerk(101)
    assert s[0] == 0.0 and s[-1] == pytest.approx(1.0)
    assert np.all(np.diff(s) >= 0.0)
    assert np.diff(s)[0] < 1e-4 and np.diff(s)[-1] < 1e-4


def test_s_curve_turns_at_least_45_degrees_in_all(scene):
    _, poses = s_curve(scene)
    total = np.rad2deg(np.abs(np.diff(yaw(poses))).sum())
    assert total >= 45.0 and total == pytest.approx(108.0, abs=3.0)


def test_arc_turns_90_degrees(scene):
    _, poses = arc(scene)
    assert np.rad2deg(yaw(poses)[0] - yaw(poses)[-1]) == pytest.approx(90.0, abs=0.5)


def test_l_turn_moves_sideways_without_turning(scene):
    times, poses = l_turn(scene)
    np.testing.assert_allclose(yaw(poses), np.pi / 2, atol=1e-12)
    corner = poses[0, :2] + [0.0, 0.15]
    at_corner = np.nonzero(np.linalg.norm(poses[:, :2] - corner, axis=1) < 1e-12)[0]
    assert len(at_corner) >= 20  # the 1 s rest at 20 Hz
    np.testing.assert_allclose(poses[-1, :2], corner + [0.15, 0.0], atol=1e-12)
    np.testing.assert_allclose(np.diff(times), 0.05)


@pytest.mark.parametrize("name, path", [("s_curve", s_curve), ("arc90", arc), ("l_turn", l_turn)])
def test_shipped_demo_is_the_generated_path(scene, name, path):
    demo = read_demo(ROOT / "demos" / f"{name}.hdf5")
    times, poses = path(scene)
    np.testing.assert_allclose(demo.target_poses, poses, atol=1e-12)
    np.testing.assert_allclose(demo.target_times, times, atol=1e-12)
