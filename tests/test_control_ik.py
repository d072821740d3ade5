"""IK(f, n): a push's force is what the rod exerts; the (open-loop) approach does not touch the
box. The closed-loop approach and re-contact: tests/test_control_approach.py."""

from __future__ import annotations

import numpy as np
import pytest

from robosuite_push.config import SceneConfig
from robosuite_push.control.ik import Push, face_frame, push_action
from robosuite_push.env.factory import env_info, make_env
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


def test_face_frame_of_a_turned_box(scene):
    yaw = 0.5
    centre, normal, tangent = face_frame(box_at(scene, x=0.0, y=0.0, yaw=yaw), 1, scene.box_size)
    np.testing.assert_allclose(normal, [np.cos(yaw), np.sin(yaw), 0.0], atol=1e-12)
    np.testing.assert_allclose(centre[:2], -0.5 * scene.box_size[0] * normal[:2], atol=1e-12)
    assert abs(normal @ tangent) < 1e-12
