"""The ride-sequence planner (receding-horizon cross-entropy), in real PushBox envs."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robosuite_push.control.ik import face_frame
from robosuite_push.demo.io import read_demo
from robosuite_push.env.cloning import StateCloningWrapper, take_snapshot
from robosuite_push.env.factory import CONTROL_FREQ, make_env
from robosuite_push.imitation import imitate, load_checkpoint
from robosuite_push.policy import ImitationConfig, target_velocities
from robosuite_push.search.evaluate import SerialEvaluator, make_evaluator
from robosuite_push.search.methods import StepContext, make_method
from robosuite_push.control.faces import recontact_offset
from robosuite_push.search.mpc import RideMPC, contact_error
from robosuite_push.control.ride import aim_poses
from robosuite_push.search.planner import PushPlanner, padded, ride_cost
from tests.conftest import ROOT, approach

ARC = ROOT / "demos" / "human" / "rest_arc30_r05.hdf5"


@pytest.fixture(scope="module")
def pushing():
    """A search evaluator and an execution env with the rod behind the box, and the demo."""
    demo = read_demo(ARC)
    env = make_env(demo.env_info)
    geometry, _, _ = approach(env, env.scene, 1)
    evaluator = SerialEvaluator(StateCloningWrapper(make_env(demo.env_info)), geometry, 100.0)
    return demo, env, evaluator, geometry


def context(demo, env, evaluator, geometry, i):
    box = env.box_pose
    centre, normal, tangent = face_frame(box, 1, evaluator.env.scene.box_size)
    return StepContext(i, box, demo.target_poses[i], demo.target_poses[i + 1], 0.0, centre, normal, tangent, 0.08,
                       push_axis=1, box_size=tuple(evaluator.env.scene.box_size), targets=demo.target_poses[i:],
                       velocities=target_velocities(demo.target_poses, 1.0 / CONTROL_FREQ)[i:],
                       rod=np.array(env.sim.data.site_xpos[env.robots[0].eef_site_id["right"]]),
                       lag=np.full(3, 2.0 / np.sqrt(150.0)), site_z=geometry.site_z, control_freq=CONTROL_FREQ)


def test_a_step_keeps_its_plan_inside_the_bounds_and_warm_starts_the_next(pushing):
    demo, env, evaluator, geometry = pushing
    mpc = RideMPC(horizon=6, samples=8)
    snapshot = take_snapshot(env)
    calls = []

    def simulate(pushes, paths, horizon):
        calls.append(paths)
        return evaluator.simulate(snapshot, pushes, paths, horizon)

    ctx = context(demo, env, evaluator, geometry, 40)
    choice = mpc.plan(ctx, np.random.default_rng(0), simulate)
    assert [c.shape for c in calls] == [(4, 6, 3), (4, 6, 3)]  # two rounds of samples / iterations
    plan = mpc._plan
    assert plan.shape == (6, 3) and np.array_equal(plan[-1], plan[-2])  # shifted, its last step repeated
    assert np.all(np.abs(plan[:, 0]) <= ctx.face_half_width - mpc.margin)
    assert np.all((plan[:, 1] >= 0) & (plan[:, 1] <= mpc.depth_max)) and np.all(np.abs(plan[:, 2]) <= mpc.lateral_max)
    assert np.isfinite(choice.cost)
    # what is executed is the first goal of a sequence that was simulated
    assert any(np.array_equal(choice.action[:3], path[0]) for paths in calls for path in paths)
    # the same state and seed: the same choice; a parallel evaluator: the same simulations
    again = RideMPC(horizon=6, samples=8)
    assert np.array_equal(again.plan(ctx, np.random.default_rng(0), simulate).action, choice.action)
    parallel = make_evaluator(lambda: StateCloningWrapper(make_env(demo.env_info)), 2, geometry, 100.0)
    try:
        third = RideMPC(horizon=6, samples=8)
        got = third.plan(ctx, np.random.default_rng(0), lambda p, q, h: parallel.simulate(snapshot, p, q, h))
        assert np.array_equal(got.action, choice.action) and np.array_equal(third._plan, plan)
    finally:
        parallel.close()
    mpc.replan()
    assert mpc._plan is None


def test_a_push_the_rod_leaves_the_face_after_is_planned_with_the_back_off(pushing):
    """With ``leave_step``, each sequence is its first ride step, then the rod backing off the
    face by ``leave_step`` a step, every step scored against the next target; without it, the
    rides go on."""
    demo, env, evaluator, geometry = pushing
    snapshot = take_snapshot(env)
    ctx = dataclasses.replace(context(demo, env, evaluator, geometry, 40), leave_step=0.01)
    for backoff in (True, False):
        calls = []

        def simulate(pushes, paths, horizon):
            calls.append((paths, *evaluator.simulate(snapshot, pushes, paths, horizon)))
            return calls[-1][1:]

        mpc = RideMPC(samples=8, plan_backoff=backoff, w_contact=0.0)  # the contact's cost: its own test
        choice = mpc.plan(ctx, np.random.default_rng(0), simulate)
        paths = np.concatenate([c[0] for c in calls])
        into = (paths[:, :, :2] - ctx.face_centre[:2]) @ ctx.normal[:2]  # metres past the face, per step
        if backoff:
            np.testing.assert_allclose(paths[:, 2] - paths[:, 1], np.tile(-0.01 * ctx.normal, (len(paths), 1)),
                                       atol=1e-12)
            assert np.all(into[:, 1] < -0.005) and np.all(into[:, 0] > into[:, 1])
            targets = padded(ctx.targets, mpc.horizon + 1)
            waits = np.repeat(targets[1:2], mpc.horizon, axis=0)
            aims = np.repeat(aim_poses(ctx.box_pose, targets, mpc.decay)[:1], mpc.horizon, axis=0)
            poses = np.concatenate([c[1] for c in calls])
            costs = ride_cost(poses, ctx.box_pose, waits, None, aims, CONTROL_FREQ, mpc.w_yaw)
            assert choice.cost == pytest.approx(costs.min(), abs=1e-12)
        else:
            assert not np.allclose(paths[:, 2] - paths[:, 1], -0.01 * ctx.normal, atol=1e-3)  # the rides go on


def test_contact_error_is_the_rods_distance_along_the_face_from_the_wanted_offset():
    """Box at yaw 30°, pushed on its +x face (the tangent is the box's +y): a rod 7 mm along it
    and 2 cm behind it is 4 mm from a wanted offset of 3 mm, whatever its distance from the face."""
    yaw = np.radians(30.0)
    pose = np.array([0.1, -0.2, 0.8, np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
    normal, tangent = np.array([np.cos(yaw), np.sin(yaw)]), np.array([-np.sin(yaw), np.cos(yaw)])
    rods = np.array([[*(pose[:2] - 0.02 * normal + 0.007 * tangent), 0.9],
                     [*(pose[:2] - 0.05 * normal - 0.001 * tangent), 0.9]])
    np.testing.assert_allclose(contact_error(rods, np.tile(pose, (2, 1)), 1, 0.003), [0.004, 0.004], atol=1e-12)
    # on the −y face the tangent is the box's +x: the same rods are along it by their x in the box
    np.testing.assert_allclose(contact_error(rods, np.tile(pose, (2, 1)), -2, 0.0), [0.02, 0.05], atol=1e-12)


def test_the_contact_cost_is_added_to_each_sequences_cost(pushing):
    """Each sequence's cost is ``ride_cost`` plus ``w_contact`` times its rod's distance from the
    offset the path's motion wants (:func:`recontact_offset`, quasi-static, the horizon ahead)."""
    demo, env, evaluator, geometry = pushing
    snapshot = take_snapshot(env)
    ctx = context(demo, env, evaluator, geometry, 40)
    costs = {}
    for w in (0.0, 0.3):
        calls = []

        def simulate(pushes, paths, horizon):
            calls.append(evaluator.simulate(snapshot, pushes, paths, horizon))
            return calls[-1]

        mpc = RideMPC(samples=8, w_contact=w)
        choice = mpc.plan(ctx, np.random.default_rng(0), simulate)
        poses, _, ok, rods = (np.concatenate([c[j] for c in calls]) for j in range(4))
        assert ok.all()
        targets = padded(ctx.targets, mpc.horizon + 1)
        wanted = recontact_offset(ctx.box_pose, targets[0], targets[3], 3 / CONTROL_FREQ, 1, ctx.box_size, 1.0,
                                  mpc.margin)
        costs[w] = (ride_cost(poses, ctx.box_pose, targets[1:], None, aim_poses(ctx.box_pose, targets, mpc.decay),
                              CONTROL_FREQ, mpc.w_yaw) + w * contact_error(rods, poses[:, -1], 1, wanted))
        assert choice.cost == pytest.approx(costs[w].min(), abs=1e-12)
    assert abs(wanted) > 1e-3  # the arc turns the box: the wanted contact is off the face's centre


def test_mpc_follows_a_turn_and_counts_its_simulations():
    """The first 3 s of a person's arc (a rest, then the turn begins)."""
    demo = read_demo(ARC)
    mpc = RideMPC(horizon=6, samples=8)
    result = imitate(demo.env_info, demo.target_poses[:60], mpc, ImitationConfig(seed=1), progress=False)
    pushed = ~result.held
    assert pushed.sum() > 20
    m = result.metrics
    assert m["mean_position_error_cm"] < 1.0 and m["mean_yaw_error_deg"] < 1.0, m
    assert m["candidate_evaluations"] == pushed.sum() * mpc.samples * mpc.horizon
    assert np.all(np.isnan(result.forces[pushed]))  # rides command positions, not forces


def test_auto_is_the_sequence_planner_at_its_defaults():
    assert make_method("auto") == make_method("mpc") == RideMPC()
    assert make_method("auto", samples=16) == RideMPC(samples=16)


def test_bad_settings_are_refused():
    with pytest.raises(ValueError):
        RideMPC(samples=4, iterations=2, elites=3)
    with pytest.raises(ValueError):
        RideMPC(horizon=0)


@pytest.mark.parametrize("make", [lambda: RideMPC(horizon=4, samples=6, elites=2), PushPlanner], ids=["mpc", "plan"])
def test_an_interrupted_run_resumes_with_its_plan(tmp_path, make):
    """The warm start (and the ride planner's offset) is part of the checkpoint, and the rod's
    position is read alike live and restored: interrupted and resumed equals uninterrupted."""
    demo = read_demo(ARC)
    targets, config = demo.target_poses[:55], ImitationConfig(seed=2)  # pushes from step 32 on
    full = imitate(demo.env_info, targets, make(), config, progress=False)
    checkpoint = tmp_path / "checkpoint.h5"

    def stop(i):
        if i == 40:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        imitate(demo.env_info, targets, make(), config, progress=False, on_step=stop, checkpoint=checkpoint,
                checkpoint_every_s=600.0)
    assert load_checkpoint(checkpoint).step == 41  # written after the first push, then at the interrupt
    resumed = imitate(demo.env_info, targets, make(), config, progress=False, checkpoint=checkpoint, resume=True)
    assert np.array_equal(resumed.states, full.states) and np.array_equal(resumed.actions, full.actions)


def test_the_scripts_help_gives_the_default_horizon():
    """``--mpc-horizon``'s help (kept in cli, so ``--help`` imports no robosuite) says RideMPC's."""
    from robosuite_push.cli import MPC_HORIZON_HELP

    assert MPC_HORIZON_HELP.endswith(f"({RideMPC.horizon})")


def test_the_scripts_help_says_the_back_off_is_planned():
    from robosuite_push.cli import MPC_BACKOFF_HELP

    assert RideMPC.plan_backoff and MPC_BACKOFF_HELP.endswith("(on)")


def test_the_scripts_help_gives_the_default_contact_weight():
    from robosuite_push.cli import MPC_CONTACT_HELP

    assert f"({RideMPC.w_contact};" in MPC_CONTACT_HELP


def test_the_scripts_help_gives_the_default_decay():
    from robosuite_push.cli import MPC_DECAY_HELP

    assert MPC_DECAY_HELP.endswith(f"({RideMPC.decay})")
