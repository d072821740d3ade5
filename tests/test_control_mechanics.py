"""The quasi-static pushing model: the table's friction wrench, the push that balances it on each
face, and which steps of a path a point pusher can make at all."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robosuite_push.config import SceneConfig
from robosuite_push.control.mechanics import (FEASIBLE, PUSH_AXES, STILL, OUTSIDE_CONE, OFF_FACE,
                                              friction_wrench, path_feasibility, pushes_for_wrench,
                                              support_points, twist_of, wanted_motion_feasible)
from robosuite_push.demo.io import read_demo

ROOT = Path(__file__).resolve().parents[1]
BOX = (0.18, 0.12, 0.10)
DT = 0.05


def pose(x, y, yaw, z=0.85):
    return np.array([x, y, z, np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def path(speed, slip, turn_rate, steps=40):
    """(steps, 7) a box moving at ``speed`` m/s at ``slip`` radians off its own +x axis while
    turning at ``turn_rate`` rad/s, DT apart."""
    yaw = turn_rate * DT * np.arange(steps)
    step = speed * DT * np.stack([np.cos(yaw + slip), np.sin(yaw + slip)], axis=1)
    xy = np.concatenate([[[0.0, 0.0]], np.cumsum(step[:-1], axis=0)])
    return np.array([pose(x, y, a) for (x, y), a in zip(xy, yaw)])


def test_friction_wrench_of_a_slide_and_a_spin():
    points = support_points(BOX)
    assert friction_wrench(np.array([0.1, 0.0, 0.0]), points) == pytest.approx([1.0, 0.0, 0.0])
    assert friction_wrench(np.array([0.0, -0.2, 0.0]), points) == pytest.approx([0.0, -1.0, 0.0])
    spin = friction_wrench(np.array([0.0, 0.0, 1.0]), points)  # every corner slides at right angles to its arm
    assert spin[:2] == pytest.approx([0.0, 0.0], abs=1e-12)
    assert spin[2] == pytest.approx(np.hypot(0.09, 0.06))


def test_a_straight_push_is_the_centre_of_the_face_behind():
    pushes = pushes_for_wrench(np.array([1.0, 0.0, 0.0]), BOX, mu=0.5)
    front = pushes[PUSH_AXES.index(1)]
    assert front.feasible and front.offset == pytest.approx(0.0) and front.angle == pytest.approx(0.0)
    assert [p.feasible for p in pushes] == [True, False, False, False]


@pytest.mark.parametrize("degrees", [10.0, 20.0, 25.0])
def test_a_slanted_slide_is_pushed_through_the_centre_inside_the_cone(degrees):
    a = np.deg2rad(degrees)
    front = pushes_for_wrench(np.array([np.cos(a), np.sin(a), 0.0]), BOX, mu=0.5)[PUSH_AXES.index(1)]
    # the force's line passes through the centre: offset = −depth · tan(angle)
    assert front.angle == pytest.approx(a)
    assert front.offset == pytest.approx(-0.09 * np.tan(a))
    assert front.feasible
    assert not pushes_for_wrench(np.array([np.cos(a), np.sin(a), 0.0]), BOX, mu=0.5 * np.tan(a))[0].in_cone


def test_path_feasibility_names_what_a_rod_cannot_do():
    mu = 0.5  # cone half-angle 26.6°
    straight = path_feasibility(path(0.1, 0.0, 0.0), BOX, mu, DT)
    assert set(straight) == {FEASIBLE} and len(straight) == 38
    assert set(path_feasibility(path(0.1, np.deg2rad(20.0), 0.0), BOX, mu, DT)) == {FEASIBLE}
    assert set(path_feasibility(path(0.1, np.deg2rad(30.0), 0.0), BOX, mu, DT)) == {OUTSIDE_CONE}
    assert set(path_feasibility(path(0.1, np.deg2rad(30.0), 0.0), BOX, 0.8, DT)) == {FEASIBLE}  # a grippier tip
    # at 35° the push through the centre would touch 6.3 cm off the face's centre: beyond its edge
    assert set(path_feasibility(path(0.1, np.deg2rad(35.0), 0.0), BOX, 0.8, DT)) == {OFF_FACE}
    # a gentle turn is made by an off-centre push; turning hard while creeping is not
    assert set(path_feasibility(path(0.1, 0.0, 0.2), BOX, mu, DT, ahead=1)) == {FEASIBLE}
    assert set(path_feasibility(path(0.01, 0.0, 1.5), BOX, mu, DT, ahead=1)) == {OFF_FACE}
    assert set(path_feasibility(path(0.001, 0.0, 0.0), BOX, mu, DT)) == {STILL}


def test_path_feasibility_agrees_with_the_per_face_check():
    targets = path(0.08, np.deg2rad(15.0), 0.6, steps=12)
    found = path_feasibility(targets, BOX, 0.5, DT, ahead=2)
    for i, kind in enumerate(found):
        any_face = any(wanted_motion_feasible(targets[i], targets[i + 2], axis, BOX, 0.5, 2 * DT) for axis in PUSH_AXES)
        assert any_face == (kind in (FEASIBLE, STILL))


def test_twist_is_in_the_box_frame():
    box = pose(0.0, 0.0, np.pi / 2)
    twist = twist_of(box, pose(0.0, 0.01, np.pi / 2 + 0.02), 0.1)  # world +y is the box's +x
    assert twist == pytest.approx([0.1, 0.0, 0.2])


def test_the_shipped_demos_straight_and_sideways():
    """The default (straight) demo is feasible wherever it moves; the scripted push whose box is
    turned 30° to its path asks, on most moving steps, for more sideslip than the cone allows."""
    for name, wanted in (("default.hdf5", FEASIBLE), ("human/face30_fast_arc30_r06.hdf5", OUTSIDE_CONE)):
        demo = read_demo(ROOT / "demos" / name)
        scene = SceneConfig.from_dict(demo.env_info["scene"])
        found = path_feasibility(demo.target_poses, scene.box_size, 0.5, float(np.diff(demo.target_times).mean()))
        moving = [k for k in found if k != STILL]
        assert moving.count(wanted) > 0.8 * len(moving)
