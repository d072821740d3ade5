"""The execution env's lean step is robosuite's ``env.step``, bit for bit.

Real robosuite and MuJoCo, no mocks. Two execution envs are built the same way (the same drawn
dynamics); one steps with robosuite's ``env.step``, the other with :class:`LeanStepper`, through
an approach and closed-loop pushes on the box (varied forces, contacts, orientation goals, an
ease-off). After every step their complete MuJoCo integration states and every attribute of
every part controller must be *equal*, not close.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from robosuite_push.config import GapConfig
from robosuite_push.control.approach import ApproachPath
from robosuite_push.control.ik import DOWN_ROTVEC, Push, PushGeometry, face_frame, hold_action, push_action
from robosuite_push.env.cloning import PHYSICS_STATE, take_snapshot
from robosuite_push.env.execution import make_execution_env
from robosuite_push.env.factory import CONTROL_FREQ, env_info, unwrap
from robosuite_push.env.lean_step import LeanStepper
from tests.conftest import box_at, rod_box_contacts


def integration_state(env) -> np.ndarray:
    model, data = env.sim.model._model, env.sim.data._data
    out = np.empty(mujoco.mj_stateSize(model, PHYSICS_STATE))
    mujoco.mj_getState(model, data, out, PHYSICS_STATE)
    return out


def controller_differences(a, b) -> list[str]:
    """Names of part-controller attributes (of a snapshot) that are not identical."""
    differ = []
    for k, (x, y) in enumerate(zip(take_snapshot(a).controllers, take_snapshot(b).controllers)):
        for name in sorted(set(x) | set(y)):
            u, v = x.get(name, "missing"), y.get(name, "missing")
            if isinstance(u, np.ndarray) or isinstance(v, np.ndarray):
                same = isinstance(u, np.ndarray) and isinstance(v, np.ndarray) and u.shape == v.shape \
                    and np.array_equal(u, v)
            else:
                same = u == v
            if not same:
                differ.append(f"controller {k}: {name}")
    return differ


@pytest.fixture(scope="module")
def pair(scene):
    """(robosuite's execution env, the lean one, a nominal one): the same scene, the first two
    with the same dynamics draw."""
    info = env_info(scene, box_at(scene, yaw=0.1))
    return [make_execution_env(info, gap, seed=3)[0] for gap in (GapConfig.named("default"),) * 2 + (None,)]


def test_a_run_is_bit_for_bit_robosuites(pair, scene):
    robo, lean_env, nominal = pair
    a, b = unwrap(robo), unwrap(lean_env)
    # drawn dynamics, as a run's execution env has them, the same in both
    assert a.sim.model.body_mass[a.box_body_id] == b.sim.model.body_mass[b.box_body_id]
    assert not np.isclose(a.sim.model.body_mass[a.box_body_id], unwrap(nominal).sim.model.body_mass[a.box_body_id])
    lean = LeanStepper(lean_env)
    geometry = PushGeometry(scene.box_size, scene.table_top_z)
    site = a.robots[0].eef_site_id["right"]

    def eef():
        mujoco.mj_kinematics(a.sim.model._model, a.sim.data._data)
        return np.array(a.sim.data.site_xpos[site])

    actions = []
    path = ApproachPath.to_face(eef(), a.box_pose, 2, geometry, CONTROL_FREQ)
    while (goal := path.next_goal(eef())) is not None:
        actions.append(hold_action(goal))
    rng = np.random.default_rng(11)
    start_box, contacts, states_equal, first_bad = a.box_pose, 0, 0, None
    steps = len(actions) + 40

    for k in range(steps):
        if k < len(actions):
            action = actions[k]
        else:  # closed loop, aimed at the face where the box is now (read in robosuite's env)
            j = k - len(actions)
            centre, normal, tangent = face_frame(a.box_pose, 2, scene.box_size)
            action = push_action(a, Push(rng.uniform(5.0, 30.0), centre + tangent * rng.uniform(-0.03, 0.03),
                                         normal), geometry)
            if j % 7 == 3:  # a tilted orientation goal: the orientation terms
                action[3:] = DOWN_ROTVEC + rng.uniform(-0.1, 0.1, 3)
            if j == 25:  # a hold behind the face: the rod eases off
                action = hold_action(np.r_[(centre - 0.02 * normal)[:2], geometry.site_z])
        robo.step(action)
        lean.step(action)
        contacts += rod_box_contacts(a) > 0
        if np.array_equal(integration_state(a), integration_state(b)):
            states_equal += 1
        elif first_bad is None:
            first_bad = k
    assert first_bad is None, f"the states part at step {first_bad}"
    assert states_equal == steps
    assert controller_differences(a, b) == []
    assert (a.timestep, a.cur_time, a.done) == (b.timestep, b.cur_time, b.done)
    # not vacuous: the rod pushed the box, which moved and turned
    assert contacts >= 15, contacts
    assert np.linalg.norm(a.box_pose[:2] - start_box[:2]) > 0.01, a.box_pose - start_box


def test_an_ended_episode_is_refused_as_robosuite_refuses_it(pair):
    env = unwrap(pair[1])
    lean = LeanStepper(env)
    env.done = True
    try:
        with pytest.raises(ValueError, match="terminated episode"):
            lean.step(hold_action(np.zeros(3)))
    finally:
        env.done = False


def test_other_control_is_refused(pair):
    controller = unwrap(pair[1]).robots[0].composite_controller.part_controllers["right"]
    controller.input_type = "delta"
    try:
        with pytest.raises(NotImplementedError, match="absolute"):
            LeanStepper(pair[1])
    finally:
        controller.input_type = "absolute"
