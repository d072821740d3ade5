"""Shared fixtures: real robosuite envs (no mocks), the shared test data's location."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import robosuite_push  # noqa: E402,F401  (registers PushBox)
from robosuite_push.config import SceneConfig  # noqa: E402
from robosuite_push.control.approach import approach_waypoints  # noqa: E402
from robosuite_push.control.ik import PushGeometry, face_frame, hold_action, pre_contact  # noqa: E402
from robosuite_push.env.factory import CONTROL_FREQ, env_info, make_env  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
REAL = SHARED / "data" / "real_straight"
DEFAULT_DEMO = ROOT / "demos" / "default.hdf5"


def box_at(scene: SceneConfig, x: float = -0.15, y: float = -0.1, yaw: float = 0.0) -> np.ndarray:
    """(7,) pose of the box resting on the table at (x, y) with the given yaw (radians)."""
    return np.array([x, y, scene.box_rest_z(), np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


@pytest.fixture(scope="session")
def scene() -> SceneConfig:
    return SceneConfig()


@pytest.fixture
def env(scene):
    """A fresh PushBox env, box at (-0.15, -0.1)."""
    return make_env(env_info(scene, box_at(scene)))


def rod_box_contacts(env) -> int:
    """How many contacts MuJoCo has between the rod and the box now."""
    model, data = env.sim.model._model, env.sim.data._data
    rod = model.geom("gripper0_right_rod_collision").id
    return sum({data.contact[i].geom1, data.contact[i].geom2} == {rod, env.box_geom_id} for i in range(data.ncon))


def rod_box_force(env) -> np.ndarray:
    """(3,) total contact force between the rod and the box, world frame, newtons."""
    model, data = env.sim.model._model, env.sim.data._data
    rod = model.geom("gripper0_right_rod_collision").id
    total, wrench = np.zeros(3), np.zeros(6)
    for i in range(data.ncon):
        contact = data.contact[i]
        if {contact.geom1, contact.geom2} == {rod, env.box_geom_id}:
            mujoco.mj_contactForce(model, data, i, wrench)
            force = contact.frame.reshape(3, 3).T @ wrench[:3]
            total += force if contact.geom1 == rod else -force
    return total


def approach(env, scene, push_axis):
    """Bring the rod behind face ``push_axis`` as the imitation's approach does; returns the
    push geometry and the face's centre and inward normal (world frame)."""
    geometry = PushGeometry(scene.box_size, scene.table_top_z)
    centre, normal, _ = face_frame(env.box_pose, push_axis, scene.box_size)
    pre = pre_contact(env.box_pose, push_axis, geometry)
    eef = np.array(env.sim.data.site_xpos[env.robots[0].eef_site_id["right"]])
    for goal in approach_waypoints(eef, pre, geometry, CONTROL_FREQ):
        env.step(hold_action(goal))
    return geometry, centre, normal
