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


@pytest.mark.parametrize("new_axis, offset", [(-2, 0.0), (1, 0.0), (-1, 0.0), (1, -0.04), (-1, 0.04)])
def test_recontact_goes_around_without_touching_the_box(scene, new_axis, offset):
    """Pressed on the -y face (push +2), the rod backs off, goes round and ends behind the
    opposite or a side face, at its centre or 4 cm off it, as the policy's re-contact does; the
    box does not move and the rod never touches it."""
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

    path = ApproachPath.to_face(eef(), before, new_axis, geometry, CONTROL_FREQ, leave_normal=normal, offset=offset)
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
