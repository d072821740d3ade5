"""The ride planner and the evaluator's simulation of candidates, in real PushBox envs."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from robosuite_push.control.ik import Push, face_frame
from robosuite_push.control.ride import aim_poses, ride_goals
from robosuite_push.demo.io import read_demo
from robosuite_push.env.cloning import StateCloningWrapper, take_snapshot
from robosuite_push.env.factory import CONTROL_FREQ, make_env
from robosuite_push.imitation import imitate
from robosuite_push.policy import ImitationConfig
from robosuite_push.search.evaluate import SerialEvaluator, make_evaluator
from robosuite_push.search.planner import PushPlanner
from tests.conftest import ROOT, approach


@pytest.fixture(scope="module")
def pushing():
    """A search evaluator and an execution env with the rod behind the box, and the demo."""
    demo = read_demo(ROOT / "demos" / "human" / "rest_arc30_r05.hdf5")
    env = make_env(demo.env_info)
    geometry, _, _ = approach(env, env.scene, 1)
    evaluator = SerialEvaluator(StateCloningWrapper(make_env(demo.env_info)), geometry, 100.0)
    return demo, env, evaluator, geometry


def test_simulate_pushes_as_evaluate_does(pushing):
    demo, env, evaluator, geometry = pushing
    snapshot = take_snapshot(env)
    centre, normal, tangent = face_frame(env.box_pose, 1, evaluator.env.scene.box_size)
    pushes = [Push(f, centre + d * tangent, normal) for f in (2.0, 6.0) for d in (-0.01, 0.01)]
    targets = np.tile(env.box_pose, (2, 1))
    _, actions, outcomes = evaluator.evaluate(snapshot, pushes, targets[:1])
    poses, sim_actions, ok, rods = evaluator.simulate(snapshot, pushes, None, 1)
    assert ok.all() and np.array_equal(sim_actions, actions) and np.array_equal(poses[:, 0], outcomes)
    assert rods.shape == (4, 3) and np.isnan(rods).all()  # where a force push leaves the rod is not kept


def test_simulate_paths_steps_the_goals_and_parallel_equals_serial(pushing):
    demo, env, evaluator, geometry = pushing
    snapshot = take_snapshot(env)
    eef = np.array(env.sim.data.site_xpos[env.robots[0].eef_site_id["right"]])
    aims = aim_poses(env.box_pose, demo.target_poses[:4], 0.7)
    paths = ride_goals(aims, 1, evaluator.env.scene.box_size, np.array([0.0, 0.02]), np.array([0.002, 0.008]), eef,
                       np.full(3, 0.16), geometry.site_z, CONTROL_FREQ)
    poses, actions, ok, rods = evaluator.simulate(snapshot, [], paths, 3)
    assert ok.all() and poses.shape == (2, 3, 7) and rods.shape == (2, 3)
    assert np.array_equal(actions[:, :3], paths[:, 0])
    # the same by stepping each goal in turn; the rod where the site is after the last step
    site = evaluator.env.robots[0].eef_site_id["right"]
    for k in range(2):
        evaluator.restore(snapshot)
        for h in range(3):
            assert np.array_equal(evaluator.step(np.concatenate([paths[k, h], actions[k, 3:]])), poses[k, h])
        data = evaluator.env.sim.data
        mujoco.mj_kinematics(evaluator.env.sim.model._model, data._data)
        assert np.array_equal(rods[k], data.site_xpos[site])
    tangent = face_frame(env.box_pose, 1, evaluator.env.scene.box_size)[2]
    assert (rods[1] - rods[0]) @ tangent > 0.01  # the second ride's rod 2 cm along the face
    parallel = make_evaluator(lambda: StateCloningWrapper(make_env(demo.env_info)), 2, geometry, 100.0)
    try:
        for a, b in zip(parallel.simulate(snapshot, [], paths, 3), (poses, actions, ok, rods)):
            assert np.array_equal(a, b)
    finally:
        parallel.close()


def test_planner_follows_the_start_of_a_turn():
    """The first 3 s of a person's arc (a rest, then the turn begins): within a centimetre and
    a degree, every pushed step simulating every candidate over the horizon."""
    demo = read_demo(ROOT / "demos" / "human" / "rest_arc30_r05.hdf5")
    planner = PushPlanner()
    result = imitate(demo.env_info, demo.target_poses[:60], planner, ImitationConfig(seed=1), progress=False)
    pushed = ~result.held
    assert pushed.sum() > 20
    m = result.metrics
    assert m["mean_position_error_cm"] < 1.0 and m["mean_yaw_error_deg"] < 1.0, m
    assert m["candidate_evaluations"] == pushed.sum() * planner.samples * planner.horizon
    assert np.all(np.isnan(result.forces[pushed]))  # rides command positions, not forces


def test_planner_offset_moves_one_step_at_most(pushing):
    """Two decisions in a row from real states: the contact offset moves by at most half the
    spread of the offsets tried."""
    demo, env, evaluator, geometry = pushing
    planner = PushPlanner()
    from robosuite_push.search.methods import StepContext
    from robosuite_push.policy import target_velocities

    velocities = target_velocities(demo.target_poses, 1.0 / CONTROL_FREQ)
    lag = np.full(3, 2.0 / np.sqrt(150.0))
    chosen = []
    for i in (40, 41):
        box = env.box_pose
        centre, normal, tangent = face_frame(box, 1, evaluator.env.scene.box_size)
        ctx = StepContext(i, box, demo.target_poses[i], demo.target_poses[i + 1], 0.0, centre, normal, tangent,
                          0.08, push_axis=1, box_size=tuple(evaluator.env.scene.box_size),
                          targets=demo.target_poses[i:], velocities=velocities[i:],
                          rod=np.array(env.sim.data.site_xpos[env.robots[0].eef_site_id["right"]]), lag=lag,
                          site_z=geometry.site_z, control_freq=CONTROL_FREQ)
        snapshot = take_snapshot(env)
        choice = planner.plan(ctx, np.random.default_rng(0), lambda p, q, h: evaluator.simulate(snapshot, p, q, h))
        chosen.append(choice.x[0])
        env.step(choice.action)
    assert abs(chosen[1] - chosen[0]) <= 0.5 * (planner.offsets - 1) * planner.offset_step + 1e-12
