"""The fast search path is robosuite's control step: same MuJoCo state to 1e-8, with contact.

Real robosuite and MuJoCo, no mocks. A snapshot of an env whose rod is pushing the box is
restored into two envs built the same way; one steps with robosuite's ``env.step``, the other
with :class:`FastStepper`, and their complete MuJoCo integration states (time, qpos, qvel, act,
qacc_warmstart, ctrl, applied forces, mocap) are compared.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from robosuite_push.control.ik import (
    DOWN_ROTVEC, Push, PushGeometry, face_frame, hold_action, press_offset, push_action,
)
from robosuite_push.env.cloning import PHYSICS_STATE, restore_snapshot
from robosuite_push.env.factory import env_info, make_env
from robosuite_push.search.fast_step import FastStepper, measure, pushing_state
from tests.conftest import box_at, rod_box_contacts

TOL = 1e-8


def full_state(env_or_stepper) -> np.ndarray:
    """The complete MuJoCo integration state (mj_getState, mjSTATE_INTEGRATION)."""
    if isinstance(env_or_stepper, FastStepper):
        model, data = env_or_stepper.model, env_or_stepper.data
    else:
        model, data = env_or_stepper.sim.model._model, env_or_stepper.sim.data._data
    out = np.empty(mujoco.mj_stateSize(model, PHYSICS_STATE))
    mujoco.mj_getState(model, data, out, PHYSICS_STATE)
    return out


@pytest.fixture(scope="module")
def info(scene):
    return env_info(scene, box_at(scene))


@pytest.fixture(scope="module")
def pushing(info):
    """(env, snapshot, actions): the rod on the box after an approach and 5 pushes, and 20
    varied actions from there."""
    env, snapshot, geometry = pushing_state(info, pushes=5)
    assert rod_box_contacts(env) > 0, "the fixture state must have the rod touching the box"
    # Closed loop, in this env: each push aimed at the box's face where it is now.
    rng = np.random.default_rng(7)
    actions = []
    for k in range(20):
        centre, normal, tangent = face_frame(env.box_pose, 2, env.scene.box_size)
        contact = centre + tangent * rng.uniform(-0.01, 0.01)
        action = push_action(env, Push(rng.uniform(5.0, 30.0), contact, normal), geometry)
        if k % 5 == 3:  # a tilted orientation goal: exercises the orientation terms
            action[3:] = DOWN_ROTVEC + rng.uniform(-0.1, 0.1, 3)
        if k == 12:  # a hold behind the face: the rod eases off
            action = hold_action(np.r_[(contact - 0.02 * normal)[:2], geometry.site_z])
        env.step(action)
        actions.append(action)
    restore_snapshot(env, snapshot)
    return env, snapshot, np.array(actions)


@pytest.fixture(scope="module")
def envs(info):
    """Two more envs built the same way: one for robosuite's step, one for the fast one."""
    return make_env(info), make_env(info)


@pytest.fixture(scope="module")
def reference(pushing, envs):
    """robosuite's states after each of the 20 actions, and its rod-box contact counts."""
    _, snapshot, actions = pushing
    robo = envs[0]
    restore_snapshot(robo, snapshot)
    states, contacts, boxes = [], [], []
    for a in actions:
        robo.step(a)
        states.append(full_state(robo))
        contacts.append(rod_box_contacts(robo))
        boxes.append(robo.box_pose)
    return np.array(states), np.array(contacts), np.array(boxes)


def test_models_are_the_same(pushing, envs):
    for env in envs:
        assert np.array_equal(env.sim.model.body_mass, pushing[0].sim.model.body_mass)
        assert full_state(env).shape == pushing[1].physics.shape


@pytest.mark.parametrize("loop", ["numba", "python"])
def test_one_step_matches_robosuite(pushing, envs, reference, loop):
    _, snapshot, actions = pushing
    fast = FastStepper.from_env(envs[1], loop=loop)
    fast.restore(snapshot)
    box = fast.step(actions[0])
    deviation = np.abs(full_state(fast) - reference[0][0]).max()
    assert deviation < TOL, deviation
    np.testing.assert_allclose(box, reference[2][0], atol=TOL, rtol=0)
    assert reference[1][0] > 0  # robosuite's step pressed the rod on the box


@pytest.mark.parametrize("loop", ["numba", "python"])
def test_twenty_steps_match_robosuite(pushing, envs, reference, loop):
    """Varying pushes, orientation goals and an easing-off hold, in and out of contact."""
    _, snapshot, actions = pushing
    states, contacts, boxes = reference
    fast = FastStepper.from_env(envs[1], loop=loop)
    fast.restore(snapshot)
    deviations = []
    for k, a in enumerate(actions):
        fast.step(a)
        deviations.append(np.abs(full_state(fast) - states[k]).max())
    assert max(deviations) < TOL, deviations
    # the comparison is not vacuous: the rod pressed the box most of the time, the box moved
    assert (contacts > 0).sum() >= 8
    assert np.linalg.norm(boxes[-1, :2] - pushing[0].box_pose[:2]) > 5e-3


def test_rollout_is_consecutive_steps(pushing, envs, reference):
    _, snapshot, actions = pushing
    fast = FastStepper.from_env(envs[1])
    fast.restore(snapshot)
    boxes = fast.rollout(actions)
    after_rollout = full_state(fast)
    fast.restore(snapshot)
    stepped = np.array([fast.step(a) for a in actions])
    np.testing.assert_array_equal(boxes, stepped)
    np.testing.assert_array_equal(after_rollout, full_state(fast))
    np.testing.assert_allclose(boxes, reference[2], atol=TOL, rtol=0)
    np.testing.assert_array_equal(fast.box_pose(), boxes[-1])


def test_both_loops_give_the_same_numbers(pushing, envs):
    _, snapshot, actions = pushing
    results = []
    for loop in ("numba", "python"):
        fast = FastStepper.from_env(envs[1], loop=loop)
        fast.restore(snapshot)
        fast.rollout(actions[:5])
        results.append(full_state(fast))
    np.testing.assert_array_equal(results[0], results[1])


def test_lapack_fallback_matches_robosuite_too(pushing, envs, reference):
    """pivot_fallback=inf sends every inversion to LAPACK's inv / pinv (robosuite's own calls)."""
    _, snapshot, actions = pushing
    fast = FastStepper.from_env(envs[1], pivot_fallback=np.inf)
    fast.restore(snapshot)
    fast.rollout(actions)
    assert np.abs(full_state(fast) - reference[0][-1]).max() < TOL


def test_lean_restore_is_the_full_restore_for_the_fast_path(pushing, envs):
    env, snapshot, actions = pushing
    fast = FastStepper.from_env(envs[1])
    restore_snapshot(envs[1], snapshot)
    fast.rollout(actions[:3])
    full = full_state(fast)
    envs[1].step(actions[0])  # disturb everything, then restore leanly
    fast.restore(snapshot)
    fast.rollout(actions[:3])
    np.testing.assert_array_equal(full_state(fast), full)


@pytest.mark.parametrize("change", ["kp", "nullspace_target"])
def test_a_different_controller_is_detected(pushing, envs, reference, change):
    """The comparison can fail: 2 % more stiffness, or a stale nullspace target, show up."""
    _, snapshot, actions = pushing
    fast = FastStepper.from_env(envs[1])
    fast.restore(snapshot)
    if change == "kp":
        fast.kp *= 1.02
    else:
        fast.initial_joint += 0.01
    fast.rollout(actions[:1])
    assert np.abs(full_state(fast) - reference[0][0]).max() > 1e3 * TOL


def test_sync_controller_matches_robosuite_controller(pushing, envs):
    """After sync, the arm controller holds what robosuite's would (press_offset reads it)."""
    _, snapshot, actions = pushing
    robo, other = envs
    restore_snapshot(robo, snapshot)
    robo.step(actions[0])
    restore_snapshot(other, snapshot)
    fast = FastStepper.from_env(other)
    fast.step(actions[0], sync=True)
    c_robo = robo.robots[0].composite_controller.part_controllers["right"]
    c_fast = other.robots[0].composite_controller.part_controllers["right"]
    for name in ("goal_pos", "goal_ori", "ref_pos", "ref_ori_mat", "ref_pos_vel", "ref_ori_vel", "J_pos", "J_ori",
                 "J_full", "joint_pos", "joint_vel", "mass_matrix", "torques"):
        np.testing.assert_allclose(getattr(c_fast, name), getattr(c_robo, name), atol=TOL, rtol=0, err_msg=name)
    assert c_fast.new_update and c_robo.new_update
    force = np.array([10.0, -3.0, 0.0])
    np.testing.assert_allclose(press_offset(other, force), press_offset(robo, force), atol=TOL, rtol=0)
    # and robosuite's own step continues from there as from its own
    robo.step(actions[1])
    other.step(actions[1])
    assert np.abs(full_state(other) - full_state(robo)).max() < TOL


def test_unsupported_controller_is_refused(envs):
    controller = envs[1].robots[0].composite_controller.part_controllers["right"]
    controller.input_type = "delta"
    try:
        with pytest.raises(NotImplementedError, match="absolute"):
            FastStepper.from_env(envs[1])
    finally:
        controller.input_type = "absolute"


def test_bad_actions_are_refused(envs):
    fast = FastStepper.from_env(envs[1])
    with pytest.raises(ValueError):
        fast.rollout(np.zeros((3, 7)))


def test_measure_reports_all_paths():
    result = measure(repeats=1, evaluations=3, candidates=2)
    assert set(result["evals_per_s"]) == {"limit", "robosuite", "fast", "fast_full_restore", "fast_python_loop", "lean",
                                          "limit_search", "fast_search"}
    assert result["n_substeps"] == 25
    # robosuite's path is ≈ 6× slower than the fast one on any machine
    assert result["evals_per_s"]["fast"] > 2 * result["evals_per_s"]["robosuite"]


def test_closed_loop_horizon_matches_robosuite(pushing, envs):
    """The evaluator's pattern: IK from the controller's state before every step."""
    env, snapshot, actions = pushing
    robo, other = envs
    fast = FastStepper.from_env(other)
    geometry = PushGeometry(env.scene.box_size, env.scene.table_top_z)
    other.robots[0].composite_controller.part_controllers["right"].mass_matrix[:] = 0.0  # stale
    restore_snapshot(robo, snapshot)
    fast.restore(snapshot, controller=True)
    for k in range(5):
        pushes = []
        for e in (robo, other):
            centre, normal, _ = face_frame(e.box_pose, 2, e.scene.box_size)
            pushes.append(push_action(e, Push(15.0, centre, normal), geometry))
        np.testing.assert_allclose(pushes[1], pushes[0], atol=TOL, rtol=0)
        robo.step(pushes[0])
        fast.step(pushes[1], sync=True)
        assert np.abs(full_state(fast) - full_state(robo)).max() < TOL
