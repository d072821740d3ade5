"""Candidate evaluation: the compiled batch path against robosuite's own step, faults, workers."""

from __future__ import annotations

import numpy as np
import pytest

from robosuite_push.control.ik import Push, face_frame
from robosuite_push.env.cloning import StateCloningWrapper
from robosuite_push.env.factory import env_info, make_env
from robosuite_push.search.evaluate import ParallelEvaluator, SerialEvaluator
from robosuite_push.search.fast_step import pushing_state
from robosuite_push.search.methods import PushParameterization, StepContext


@pytest.fixture(scope="module")
def pushing():
    """A rod pushing the box; 12 random pushes of the parameterisation; three targets ahead."""
    env, snapshot, geometry = pushing_state(None)
    info = env_info(env.scene, env.box_init_pose)
    centre, normal, tangent = face_frame(env.box_pose, 2, env.scene.box_size)
    ctx = StepContext(0, env.box_pose, env.box_pose, env.box_pose, 0.0, centre, normal, tangent,
                      0.5 * env.scene.box_size[0])
    rng = np.random.default_rng(0)
    pushes = [PushParameterization().to_push(rng.uniform(-1, 1, 3), ctx) for _ in range(12)]
    targets = np.tile(env.box_pose, (3, 1))
    targets[:, 1] += [0.004, 0.008, 0.012]
    return info, snapshot, geometry, pushes, targets


def evaluator(info, geometry, horizon, fast=True, w_v=0.0):
    return SerialEvaluator(StateCloningWrapper(make_env(info)), geometry, 20.0, horizon, fast=fast, w_v=w_v)


@pytest.mark.parametrize("horizon, w_v", [(1, 0.0), (3, 0.0), (3, 0.05)])
def test_compiled_batch_is_robosuite_step_with_push_action(pushing, horizon, w_v):
    """One compiled call per batch gives what restore + push_action + env.step give."""
    info, snapshot, geometry, pushes, targets = pushing
    velocities = np.tile([0.0, 0.08, 0.0], (3, 1))
    fast, slow = evaluator(info, geometry, horizon, w_v=w_v), evaluator(info, geometry, horizon, False, w_v)
    for got, want in zip(fast.evaluate(snapshot, pushes, targets, velocities),
                         slow.evaluate(snapshot, pushes, targets, velocities)):
        np.testing.assert_allclose(got, want, atol=1e-8, rtol=0)
    assert fast.evaluations == slow.evaluations == len(pushes) * horizon


def test_velocity_term_adds_the_velocity_error(pushing):
    """w_v ‖v − v*‖ on top of eq. 3: the costs differ by w_v times the box's speed error."""
    info, snapshot, geometry, pushes, targets = pushing
    plain, weighted = evaluator(info, geometry, 1), evaluator(info, geometry, 1, w_v=0.1)
    velocities = np.array([[0.0, 0.05, 0.0]])
    extra = weighted.evaluate(snapshot, pushes, targets, velocities)[0] - plain.evaluate(snapshot, pushes, targets)[0]
    env = weighted.env
    for k in (0, 5):
        action = weighted.evaluate(snapshot, pushes[k : k + 1], targets)[1][0]
        weighted.restore(snapshot)
        weighted.step(action)
        speed_error = np.linalg.norm(env.sim.data.qvel[env.box_qvel_adr : env.box_qvel_adr + 3] - velocities[0])
        assert extra[k] == pytest.approx(0.1 * speed_error, abs=1e-9)
    assert np.all(extra > 0)


def test_a_faulting_push_is_rejected_on_both_paths(pushing):
    """A 1 g box under a 300 N push makes MuJoCo unstable: infinite cost, the same reason counted
    on both paths, the other candidate unaffected."""
    info, snapshot, geometry, pushes, targets = pushing
    wild = Push(300.0, pushes[0].contact, pushes[0].normal)
    fast, slow = evaluator(info, geometry, 3), evaluator(info, geometry, 3, fast=False)
    for e in (fast, slow):
        e.set_dynamics(0.001, 0.01)
    costs_fast = fast.evaluate(snapshot, [wild, pushes[1]], targets)[0]
    costs_slow = slow.evaluate(snapshot, [wild, pushes[1]], targets)[0]
    assert np.isinf(costs_fast[0]) and np.isinf(costs_slow[0])
    assert np.isfinite(costs_fast[1])
    assert fast.rejected == slow.rejected and sum(fast.rejected.values()) == 1
    assert fast.evaluations == slow.evaluations


def test_empty_batch(pushing):
    info, snapshot, geometry, _, targets = pushing
    costs, actions, outcomes = evaluator(info, geometry, 1).evaluate(snapshot, [], targets)
    assert costs.shape == (0,) and actions.shape == (0, 6) and outcomes.shape == (0, 7)


def test_two_workers_give_the_serial_results_bit_for_bit(pushing):
    info, snapshot, geometry, pushes, targets = pushing
    serial = evaluator(info, geometry, 2)
    parallel = ParallelEvaluator(lambda: StateCloningWrapper(make_env(info)), 2, geometry, 20.0, 2)
    try:
        for got, want in zip(parallel.evaluate(snapshot, pushes, targets), serial.evaluate(snapshot, pushes, targets)):
            np.testing.assert_array_equal(got, want)
        assert parallel.evaluations == serial.evaluations
    finally:
        parallel.close()
