"""The closed-loop way to a face (robosuite_push.control.approach.ApproachPath): a re-contact
from the face being pushed to another one backs off, goes round and never touches the box."""

from __future__ import annotations

import numpy as np
import pytest

from robosuite_push.control.approach import ApproachPath, backoff_step
from robosuite_push.control.ik import Push, PushGeometry, face_frame, hold_action, pre_contact, push_action
from robosuite_push.env.factory import CONTROL_FREQ, env_info, make_env
from robosuite_push.env.pusher import ROD_RADIUS
from tests.conftest import approach, box_at, rod_box_force


@pytest.mark.parametrize("far", [False, True])
@pytest.mark.parametrize("new_axis, offset", [(-2, 0.0), (1, 0.0), (-1, 0.0), (1, -0.04), (-1, 0.04)])
def test_recontact_goes_around_without_touching_the_box(scene, new_axis, offset, far):
    """Pressed on the -y face (push +2), the rod backs off, goes round and ends behind the
    opposite or a side face, at its centre or 4 cm off it, as the policy's re-contact does; the
    box does not move and the rod never touches it. Over the box, or (``far``: the robot's base
    given as 2 m away, beyond ``far_reach``) round it at pushing height."""
    start = box_at(scene, y=-0.1, yaw=0.3)
    env = make_env(env_info(scene, start))
    geometry, centre, normal = approach(env, scene, push_axis=2)
    for _ in range(10):  # touching the face, pressing lightly (the box does not slide at 1 N)
        env.step(push_action(env, Push(1.0, centre, normal), geometry))
    assert np.linalg.norm(rod_box_force(env)) > 0.0
    before = env.box_pose
    new_centre, new_normal, _ = face_frame(before, new_axis, scene.box_size)

    def eef():
        return np.array(env.sim.data.site_xpos[env.robots[0].eef_site_id["right"]])

    base = before[:2] + [-2.0, 0.0] if far else None
    path = ApproachPath.to_face(eef(), before, new_axis, geometry, CONTROL_FREQ, leave_normal=normal, offset=offset,
                                base_xy=base)
    heights = np.concatenate([goals for goals, _ in path.legs])[:, 2]
    assert (heights.max() - heights.min() < 1e-3) == far  # round: every goal at the rod's pushing height
    np.testing.assert_allclose(path.end, pre_contact(before, new_axis, geometry, offset))
    np.testing.assert_allclose(path.end - pre_contact(before, new_axis, geometry),
                               offset * face_frame(before, new_axis, scene.box_size)[2], atol=1e-12)
    goal = path.next_goal(eef())
    assert (goal - eef()) @ normal < 0.0  # the first move is straight back from the face
    touched, k = [], 0
    while goal is not None:
        env.step(hold_action(goal))
        if k > 3:  # the first steps still leave the face
            touched.append(np.linalg.norm(rod_box_force(env)))
        goal, k = path.next_goal(eef()), k + 1
    assert max(touched) == 0.0
    assert np.linalg.norm(env.box_pose[:3] - before[:3]) < 5e-4
    gap = (new_centre - eef()) @ new_normal - ROD_RADIUS
    assert 0.0 < gap < 2 * geometry.standoff


@pytest.mark.parametrize("backoff, speed", [(0.03, 0.2), (0.025, 0.2), (0.03, 0.25), (0.004, 0.2)])
def test_backoff_step_is_the_spacing_of_the_back_off_leg(backoff, speed):
    """``backoff_step`` (what the policy tells the planner, ``StepContext.leave_step``) is how far
    the goal of the path's back-off leg moves a step — also where ``backoff`` does not divide
    into whole steps at the approach's speed (2.5 cm at 1 cm a step: 3 steps of 8.3 mm)."""
    geometry = PushGeometry((0.1, 0.1, 0.05), 0.8, approach_speed=speed, backoff=backoff)
    eef, normal = np.array([0.1, -0.2, 0.9]), np.array([0.6, 0.8, 0.0])
    path = ApproachPath.to_face(eef, np.array([0.2, 0.0, 0.825, 1.0, 0.0, 0.0, 0.0]), 1, geometry, CONTROL_FREQ,
                                leave_normal=normal)
    leg = np.concatenate([eef[None], path.legs[0][0]])
    spacing = np.linalg.norm(np.diff(leg, axis=0), axis=1)
    np.testing.assert_allclose(spacing, backoff_step(geometry, CONTROL_FREQ), rtol=1e-12)
    assert backoff_step(geometry, CONTROL_FREQ) <= speed / CONTROL_FREQ + 1e-15
    np.testing.assert_allclose(spacing.sum(), backoff)


def test_the_scripts_help_gives_the_way_round():
    from robosuite_push.cli import SWITCH_ROUND_HELP
    from robosuite_push.control.approach import ApproachSettings
    from robosuite_push.control.faces import FaceSwitching

    assert FaceSwitching().go_round and SWITCH_ROUND_HELP.endswith("(on)")
    assert f"more than {ApproachSettings().far_reach:g} m from the robot's base" in SWITCH_ROUND_HELP


def _walk(path: ApproachPath, rod_at) -> list[np.ndarray]:
    """The goals ``path`` gives a rod that is wherever ``rod_at(goal)`` puts it after each step."""
    goals, rod = [], rod_at(None)
    while (goal := path.next_goal(rod)) is not None:
        goals.append(goal)
        rod = rod_at(goal)
    return goals


BOX = np.array([0.2, 0.0, 0.825, 1.0, 0.0, 0.0, 0.0])  # a 10 cm box at (0.2, 0), square to the world
GEOMETRY = PushGeometry((0.1, 0.1, 0.05), 0.8)


def test_a_path_followed_to_the_goal_never_stalls():
    """A rod that gets to every goal: the legs are the ones planned, and none stalls."""
    path = ApproachPath.to_face(np.array([0.1, -0.2, 0.9]), BOX, 2, GEOMETRY, CONTROL_FREQ)
    planned = np.concatenate([goals for goals, _ in path.legs])
    goals = _walk(path, lambda goal: np.array([0.1, -0.2, 0.9]) if goal is None else goal)
    np.testing.assert_array_equal(np.array(goals), planned)
    assert path.stalls == []


@pytest.mark.parametrize("short_by, moves_in", [(0.03, True), (0.09, False)])
def test_a_stalled_way_down_moves_in_from_where_the_rod_is(short_by, moves_in):
    """A rod that cannot get within ``short_by`` (along the face, x) of the end of the way
    across, as an arm locked straight cannot: the way across and the way down stall, and the
    move in goes from where the rod is straight along the face's normal (+y) to its place at
    the rod's own offset, 3 cm off the centre. 9 cm off is beside the 10 cm face: the rod stays
    where it is. No goal comes nearer the face than its place."""
    start = np.array([0.1, -0.2, 0.9])
    path = ApproachPath.to_face(start, BOX, 2, GEOMETRY, CONTROL_FREQ)
    cap = path.legs[1][0][-1][0] - short_by
    goals = _walk(path, lambda goal: start if goal is None else np.array([min(goal[0], cap), goal[1], goal[2]]))
    assert path.stalls == [1, 2]  # the way across and the way down; the move in gets where it goes
    staging = path.legs[2][0][-1]
    rod = np.array([cap, staging[1], staging[2]])
    last = path.legs[-1][0]
    centre, normal, tangent = face_frame(BOX, 2, GEOMETRY.box_size)
    if moves_in:
        assert tangent[0] == pytest.approx(-1.0)  # the face's tangent is −x: short of it is +short_by along it
        np.testing.assert_allclose(last[-1], pre_contact(BOX, 2, GEOMETRY, short_by), atol=1e-12)
        np.testing.assert_allclose((last - rod) @ tangent, 0.0, atol=1e-12)  # straight in: nothing along the face
        assert np.all(np.diff(last @ normal) > 0) and (last[0] - rod) @ normal > 0
    else:
        np.testing.assert_array_equal(last, rod[None])
    assert max(np.array(goals) @ normal) <= pre_contact(BOX, 2, GEOMETRY) @ normal + 1e-12


@pytest.mark.parametrize("yaw", [0.0, 0.5, -2.0])
@pytest.mark.parametrize("old, new", [(2, -2), (2, 1), (2, -1), (1, -1), (-1, 2)])
def test_the_way_round_keeps_the_staging_distance_from_the_box(scene, yaw, old, new):
    """Every goal of the way round stays at least the staging's distance from the box's
    footprint (the rod's axis: its radius, the standoff and the gap): one corner to a
    neighbouring face, two to the opposite one, on the side nearer the robot's base."""
    from robosuite_push.demo.placement import box_clearance

    box = box_at(scene, x=0.0, y=0.2, yaw=yaw)
    geometry = PushGeometry(scene.box_size, scene.table_top_z)
    _, leave, _ = face_frame(box, old, scene.box_size)
    rod = pre_contact(box, old, geometry) - geometry.backoff * leave
    base = np.array([-0.66, 0.0])  # PushBox's robot base, and one 2 m further, beyond far_reach of the box
    path = ApproachPath.to_face(rod, box, new, geometry, CONTROL_FREQ, leave_normal=leave, base_xy=base + [-2.0, 0.0])
    way = np.concatenate([goals for goals, _ in path.legs[1:-1]])  # after the back-off, before the move in
    staging = path.legs[-2][0][-1]
    need = box_clearance(staging[None, :2], box, scene.box_size)[0]
    assert need == pytest.approx(ROD_RADIUS + geometry.standoff + 0.04, abs=1e-9)
    assert box_clearance(way[:, :2], box, scene.box_size).min() >= need - 1e-9
    if old == -new:  # back off, out, two corners, along the new face, in
        assert len(path.legs) == 6
        corners = np.array([goals[-1] for goals, _ in path.legs[2:4]])[:, :2]
        rot = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])  # box → world
        local = (corners - box[:2]) @ rot
        across = 1 - (abs(old) - 1)  # the box axis along the old and new faces
        assert np.sign(local[0, across]) == np.sign(local[1, across])  # both on one side
        other = box[:2] + (local * np.where(np.arange(2) == across, -1.0, 1.0)) @ rot.T  # the other side's
        far = base + [-2.0, 0.0]
        assert np.linalg.norm(corners - far, axis=1).max() < np.linalg.norm(other - far, axis=1).max()
    else:
        assert len(path.legs) == 5  # back off, out, the corner, along the new face, in
