"""PushBox: registration, model, observables, reward, ghost."""

from __future__ import annotations

import numpy as np
import pytest
import robosuite

from robosuite_push.config import SceneConfig, TagPlacement
from robosuite_push.control.ik import Push, face_frame, push_action
from robosuite_push.env.factory import controller_config, env_info, make_env
from tests.conftest import approach, box_at, rod_box_force


def test_registered_with_robosuite_and_steps():
    assert "PushBox" in robosuite.ALL_ENVIRONMENTS
    env = robosuite.make("PushBox", robots="Panda", controller_configs=controller_config(),
                         has_renderer=False, has_offscreen_renderer=False, use_camera_obs=False)
    obs = env.reset()
    assert env.action_dim == 6
    low, high = env.action_spec
    obs2, reward, done, info = env.step(np.zeros(6) + 0.5 * (low + high))
    assert obs2["robot0_eef_pos"].shape == (3,) and np.isfinite(reward)
    assert {"box_pos", "box_quat", "target_pos", "target_quat", "box_to_target_pos"} <= set(obs)


def test_box_mass_size_friction_from_scene():
    scene = SceneConfig(box_size=(0.2, 0.1, 0.08), box_mass=0.73, box_friction=(0.41, 0.005, 0.0001),
                        table_friction=(0.6, 0.005, 0.0001))
    env = make_env(env_info(scene, box_at(scene)))
    model = env.sim.model
    assert abs(model.body_mass[env.box_body_id] - 0.73) < 1e-6  # visual geoms add < 1e-7 kg
    np.testing.assert_allclose(model.geom_size[env.box_geom_id], [0.1, 0.05, 0.04])
    np.testing.assert_allclose(model.geom_friction[env.box_geom_id], [0.41, 0.005, 0.0001])
    np.testing.assert_allclose(model.geom_friction[env.table_geom_id], [0.6, 0.005, 0.0001])


@pytest.mark.parametrize("pusher_friction, mu", [(None, 0.5), (0.1, 0.1), (0.3, 0.3)])
def test_pusher_friction_is_what_the_rod_slides_with(pusher_friction, mu):
    """The rod pressed on a fixed box and slid along its face: the friction force reaches
    ``mu`` times the normal force, no more. ``None``: MuJoCo's max rule, the box's 0.5 over the
    rod geom's 0.3; a value replaces it, also one below the box's (the rod's contact priority)."""
    scene = SceneConfig(box_mass=500.0)  # held by 2450 N of table friction
    info = env_info(scene, box_at(scene, y=-0.05, yaw=0.2))
    if pusher_friction is not None:
        info["pusher_friction"] = pusher_friction
    env = make_env(info)
    geometry, centre, normal = approach(env, scene, push_axis=2)
    tangent = np.array([-normal[1], normal[0], 0.0])
    ratios = []
    for k in range(45):  # 15 steps pressing, then sliding 1 mm per step
        env.step(push_action(env, Push(10.0, centre + 0.001 * max(k - 15, 0) * tangent, normal), geometry))
        force = rod_box_force(env)
        if k >= 20 and force @ normal > 1.0:
            ratios.append(abs(force @ tangent) / (force @ normal))
    assert len(ratios) > 10 and 0.95 * mu < max(ratios) < 1.01 * mu
    assert env.sim.model.geom_friction[env.box_geom_id][0] == 0.5  # the box itself is unchanged


def test_box_starts_at_init_pose_and_rests(env, scene):
    np.testing.assert_allclose(env.box_pose, box_at(scene), atol=1e-9)
    for _ in range(10):
        env.step(np.r_[env.sim.data.site_xpos[env.robots[0].eef_site_id["right"]], 0, 0, 0])
    assert np.linalg.norm(env.box_pose[:3] - box_at(scene)[:3]) < 1e-3


def test_ghost_is_visual_only_and_follows_set_target(env, scene):
    model = env.sim.model
    ghost = model.body_name2id("ghost")
    geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == ghost]
    assert geoms and all(model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0 for g in geoms)
    assert model.body_mocapid[ghost] >= 0  # a mocap body: not simulated, no mass in the dynamics
    target = box_at(scene, x=-0.1, y=0.05, yaw=0.3)
    env.set_target(target)
    np.testing.assert_allclose(env.target_pose, target)
    # Putting the ghost inside the box does not push the box.
    env.set_target(env.box_pose)
    before = env.box_pose
    env.step(np.r_[env.sim.data.site_xpos[env.robots[0].eef_site_id["right"]], 0, 0, 0])
    assert np.linalg.norm(env.box_pose[:2] - before[:2]) < 1e-5  # (z settles 0.2 mm into the soft contact)


def test_reward_and_success_depend_on_target_distance(env, scene):
    env.set_target(env.box_pose)
    assert env._check_success() and env.reward() > 0.99
    env.set_target(box_at(scene, x=-0.15, y=0.0))  # 10 cm away
    assert not env._check_success()
    assert abs(env.reward() - (1 - np.tanh(1.0))) < 1e-3


def test_tag_plate_on_each_configured_face():
    tags = (TagPlacement(0, "+z"), TagPlacement(2, "-y", size=0.05), TagPlacement(4, "+x", size=0.05))
    scene = SceneConfig(box_size=(0.2, 0.14, 0.12), tags=tags)
    env = make_env(env_info(scene, box_at(scene)))
    model, data = env.sim.model, env.sim.data
    box_pos = env.box_pose[:3]
    for tag, axis, sign in ((0, 2, 1), (2, 1, -1), (4, 0, 1)):
        g = model.geom_name2id(f"box_tag{tag}_vis")
        assert model.geom_contype[g] == 0
        offset = data.geom_xpos[g] - box_pos
        assert abs(offset[axis] - sign * 0.5 * scene.box_size[axis]) < 1e-3


def test_push_contacts_only_collides_the_rod_box_and_table_and_steps_as_the_full_world(scene):
    """A search env's world: only the rod, the box and the table collide; through an approach
    and pushes, where nothing else touches anything, it steps bit for bit as the full world."""
    import mujoco

    from robosuite_push.env.cloning import PHYSICS_STATE

    info = env_info(scene, box_at(scene, yaw=0.1))
    full, lean = make_env(info), make_env(info, push_contacts_only=True)
    model = lean.sim.model._model
    colliding = {model.geom(g).name for g in range(model.ngeom) if model.geom_contype[g] or model.geom_conaffinity[g]}
    assert colliding == {"gripper0_right_rod_collision", "table_collision", model.geom(lean.box_geom_id).name}
    full_model = full.sim.model._model
    assert sum(bool(full_model.geom_contype[g]) for g in range(full_model.ngeom)) > 10  # links, mount, floor
    full.reset(), lean.reset()  # (robosuite recompiles on a hard reset: _initialize_sim filters again)
    assert not lean.sim.model.geom_contype[lean.sim.model.geom("robot0_link7_collision").id]

    def state(env):
        out = np.empty(mujoco.mj_stateSize(env.sim.model._model, PHYSICS_STATE))
        mujoco.mj_getState(env.sim.model._model, env.sim.data._data, out, PHYSICS_STATE)
        return out

    geometry, centre, normal = approach(full, scene, push_axis=2)
    approach(lean, scene, push_axis=2)
    assert np.array_equal(state(full), state(lean))
    start = full.box_pose
    for k in range(30):
        centre, normal, _ = face_frame(full.box_pose, 2, scene.box_size)
        action = push_action(full, Push(12.0 + k % 5, centre, normal), geometry)
        full.step(action)
        lean.step(action)
        assert np.array_equal(state(full), state(lean)), k
    assert np.linalg.norm(full.box_pose[:2] - start[:2]) > 0.01  # the rod did push the box
