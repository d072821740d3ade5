"""IK(f, n): a push's force is what the rod exerts; the approach and a re-contact on another
face do not touch the box."""

from __future__ import annotations

import numpy as np
import pytest

from robosuite_push.config import SceneConfig
from robosuite_push.control.approach import recontact_waypoints
from robosuite_push.control.ik import Push, face_frame, hold_action, pre_contact, push_action
from robosuite_push.env.factory import CONTROL_FREQ, env_info, make_env
from robosuite_push.env.pusher import ROD_RADIUS
from tests.conftest import approach, box_at, rod_box_force


@pytest.fixture(scope="module")
def pressed():
    """A box too heavy to move (a fixed obstacle), the rod in front of its -y face."""
    scene = SceneConfig(box_mass=500.0, box_friction=(2.0, 0.005, 0.0001))
    env = make_env(env_info(scene, box_at(scene, y=-0.05, yaw=0.2)))
    geometry, centre, normal = approach(env, scene, push_axis=2)
    return env, geometry, centre, normal


@pytest.mark.parametrize("f", [3.0, 8.0, 15.0, 25.0])
def test_press_force_matches_f(pressed, f):
    env, geometry, centre, normal = pressed
    forces = []
    for k in range(30):
        env.step(push_action(env, Push(f, centre, normal), geometry))
        if k >= 20:
            forces.append(rod_box_force(env))
    force = np.mean(forces, axis=0)
    # The push is the force along the face normal; the rest is friction on the face, holding
    # the rod against the controller's small vertical error.
    assert abs(force @ normal - f) < 0.2 * f
    assert force @ normal > 0.75 * np.linalg.norm(force)


def test_approach_does_not_knock_the_box(scene):
    start = box_at(scene, y=-0.1, yaw=-0.4)
    env = make_env(env_info(scene, start))
    geometry, centre, normal = approach(env, scene, push_axis=2)
    moved = np.linalg.norm(env.box_pose[:3] - start[:3])
    assert moved < 5e-4
    rod = env.sim.data.site_xpos[env.robots[0].eef_site_id["right"]]
    gap = (centre - rod) @ normal - ROD_RADIUS  # the rod ends just behind the face
    assert 0.0 < gap < 2 * geometry.standoff
    assert np.linalg.norm(rod_box_force(env)) == 0.0


@pytest.mark.parametrize("new_axis", [-2, 1, -1])
def test_recontact_goes_around_without_touching_the_box(scene, new_axis):
    """Pressed on the -y face (push +2), the rod backs off, goes round and ends behind the
    opposite or a side face; the box does not move and the rod never touches it."""
    start = box_at(scene, y=-0.1, yaw=0.3)
    env = make_env(env_info(scene, start))
    geometry, centre, normal = approach(env, scene, push_axis=2)
    for _ in range(10):  # touching the face, pressing lightly (the box does not slide at 1 N)
        env.step(push_action(env, Push(1.0, centre, normal), geometry))
    assert np.linalg.norm(rod_box_force(env)) > 0.0
    before = env.box_pose
    new_centre, new_normal, _ = face_frame(before, new_axis, scene.box_size)
    pre = pre_contact(before, new_axis, geometry)
    eef = np.array(env.sim.data.site_xpos[env.robots[0].eef_site_id["right"]])
    goals = recontact_waypoints(eef, normal, pre, geometry, CONTROL_FREQ)
    assert (goals[0] - eef) @ normal < 0.0  # the first move is straight back from the face
    touched = []
    for k, goal in enumerate(goals):
        env.step(hold_action(goal))
        if k > 3:
            touched.append(np.linalg.norm(rod_box_force(env)))
    rod = env.sim.data.site_xpos[env.robots[0].eef_site_id["right"]]
    for _ in range(40):  # some faces are reached in a slower arm pose: the loop waits, as here
        if np.linalg.norm(rod - pre) < 1e-3:
            break
        env.step(hold_action(pre))
        touched.append(np.linalg.norm(rod_box_force(env)))
    assert max(touched) == 0.0
    assert np.linalg.norm(env.box_pose[:3] - before[:3]) < 5e-4
    gap = (new_centre - rod) @ new_normal - ROD_RADIUS
    assert 0.0 < gap < 2 * geometry.standoff


def test_face_frame_of_a_turned_box(scene):
    yaw = 0.5
    centre, normal, tangent = face_frame(box_at(scene, x=0.0, y=0.0, yaw=yaw), 1, scene.box_size)
    np.testing.assert_allclose(normal, [np.cos(yaw), np.sin(yaw), 0.0], atol=1e-12)
    np.testing.assert_allclose(centre[:2], -0.5 * scene.box_size[0] * normal[:2], atol=1e-12)
    assert abs(normal @ tangent) < 1e-12
