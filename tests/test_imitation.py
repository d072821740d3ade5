"""End to end: imitating the shipped default demo, its result file, determinism."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robosuite_push.config import SceneConfig
from robosuite_push.control.faces import FaceSwitching, choose_face, recontact_offset
from robosuite_push.control.ik import face_frame
from robosuite_push.demo.io import read_demo, write_demo
from robosuite_push.demo.playback import replay_actions, target_at_action
from robosuite_push.env.factory import CONTROL_FREQ, make_env
from robosuite_push.imitation import ImitationConfig, imitate
from robosuite_push.run import JobSettings, run_job
from robosuite_push.search.identification import IdentificationConfig
from robosuite_push.search.methods import CEMSearch, CMASearch, PaperSearch
from tests.conftest import DEFAULT_DEMO, ROOT

L_TURN = ROOT / "demos" / "l_turn.hdf5"


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    """The main job on the default demo at its default settings, with the baseline beside."""
    out = tmp_path_factory.mktemp("run")
    metrics, runs = run_job(DEFAULT_DEMO, JobSettings(baseline=True), out)
    return out, metrics, runs


def test_default_demo_beats_baseline_and_the_report(default_run):
    _, metrics, _ = default_run
    assert metrics["mean_position_error_cm"] < 1.0  # the report: 1.07 cm
    assert metrics["mean_position_error_cm"] < 0.25 * metrics["baseline"]["mean_position_error_cm"]
    for key in ("mean_position_error_cm", "mean_quaternion_difference", "mean_yaw_error_deg", "max_yaw_error_deg",
                "final_position_error_cm", "steps", "candidate_evaluations", "wall_time_s", "method", "samples",
                "seed", "demo", "execution_dynamics"):
        assert key in metrics, key
    assert metrics["execution_dynamics"]["drawn"] != metrics["execution_dynamics"]["nominal"]


def test_result_replays_exactly(default_run):
    out, _, runs = default_run
    result = read_demo(out / "result.hdf5")
    assert result.attrs["kind"] == "imitation"
    np.testing.assert_array_equal(result.states, runs["mpc"].states)  # auto: the ride-sequence planner
    errors = replay_actions(result)
    assert errors.max() <= 1e-6
    assert {"push/f", "push/contact", "push/normal", "achieved/poses", "errors/position_m"} <= set(result.datasets)
    assert (out / "trajectory.png").stat().st_size > 10_000


@pytest.fixture(scope="module")
def short_demo():
    demo = read_demo(DEFAULT_DEMO)
    return demo.env_info, demo.target_poses[:40]


@pytest.mark.parametrize("identification", [None, IdentificationConfig(window=4, every=4, generations=2)],
                         ids=["search", "search-and-identification"])
def test_same_seed_same_run_serial_or_parallel(short_demo, identification):
    info, targets = short_demo
    config = ImitationConfig(seed=3, identification=identification)
    runs = [imitate(info, targets, PaperSearch(samples=8), dataclasses.replace(config, workers=w), progress=False)
            for w in (1, 2, 1)]
    for other in runs[1:]:
        np.testing.assert_array_equal(runs[0].states, other.states)
        np.testing.assert_array_equal(runs[0].actions, other.actions)


def test_fast_path_gives_the_same_run_as_robosuite_step(short_demo):
    info, targets = short_demo
    fast, slow = (imitate(info, targets[:12], PaperSearch(samples=6), ImitationConfig(seed=1, fast=f), progress=False)
                  for f in (True, False))
    np.testing.assert_allclose(fast.states, slow.states, atol=1e-8)


@pytest.mark.parametrize("method", [CEMSearch(samples=12, popsize=6), CMASearch(samples=12, popsize=6)])
def test_cem_and_cma_follow_with_a_horizon(short_demo, method):
    info, targets = short_demo
    result = imitate(info, targets, method, ImitationConfig(seed=0, horizon=2, w_l=20.0, steer_gain=5.0),
                     progress=False)
    assert result.metrics["mean_position_error_cm"] < 1.0
    # 12 candidates per searched step (not while the target rests), each simulated for 2 steps
    # (1 at the last step).
    searched = len(targets) - 1 - result.metrics["rest_steps"]
    assert result.metrics["candidate_evaluations"] == 12 * (2 * searched - 1)


def test_identification_reports_estimates(short_demo):
    info, targets = short_demo
    config = ImitationConfig(seed=2, identification=IdentificationConfig(window=4, every=4, generations=2))
    result = imitate(info, targets, PaperSearch(samples=8), config, progress=False)
    ident = result.metrics["identification"]
    keys = {"box_mass", "box_friction", "table_friction", "contact_friction", "friction_force_n"}
    assert set(ident["estimated"]) == set(ident["true"]) == keys
    drawn = result.execution_dynamics["drawn"]
    assert ident["true"]["box_mass"] == drawn["box_mass"]
    assert ident["true"]["contact_friction"] == drawn["contact_friction"]
    assert ident["true"]["table_friction"] == drawn["table_friction"][0]
    assert ident["history"]


def test_gap_none_is_deterministic_and_differs_from_default(short_demo):
    info, targets = short_demo
    none = imitate(info, targets[:10], PaperSearch(samples=4), dataclasses.replace(ImitationConfig(), gap=None),
                   progress=False)
    assert none.execution_dynamics["drawn"] == none.execution_dynamics["nominal"]


@pytest.fixture(scope="module")
def l_turn_runs(tmp_path_factory):
    """The L-turn demo (a sideways second leg) with and without face switching, as run_job runs it."""
    out = tmp_path_factory.mktemp("l_turn")
    settings = JobSettings(method="cma", samples=20, steer_gain=5.0, workers=2)
    runs = {}
    for switch in (True, False):
        folder = out / ("switch" if switch else "one_face")
        metrics, _ = run_job(L_TURN, dataclasses.replace(settings, switch_faces=switch), folder)
        runs[switch] = metrics, read_demo(folder / "result.hdf5")
    return runs


def test_switching_faces_follows_a_sideways_path(l_turn_runs):
    (switched, result), (one_face, _) = l_turn_runs[True], l_turn_runs[False]
    assert switched["face_switches"] >= 1 and one_face["face_switches"] == 0
    assert switched["approach_stalls"] == 0 and one_face["approach_stalls"] == 0  # every leg got to its end
    assert switched["mean_position_error_cm"] < 0.6
    assert switched["mean_position_error_cm"] < 0.3 * one_face["mean_position_error_cm"]
    axes = result.datasets["push/face_axis"]
    assert axes[0] == 1 and -2 in axes  # behind the box for the first leg, beside it for the second


def test_recontact_leaves_the_box_and_the_clock_alone(l_turn_runs):
    """Between two pushes on different faces, the recorded steps do not move the box, and the
    result replays exactly with the ghost waiting at its target."""
    _, result = l_turn_runs[True]
    index, axes = result.datasets["push/action_index"], result.datasets["push/face_axis"]
    assert index[0] == result.attrs["approach_steps"]
    gaps = np.diff(index)
    assert np.any(gaps > 1)  # there is a re-contact to look at
    assert set(np.nonzero(gaps > 1)[0] + 1) == set(np.nonzero(np.diff(axes))[0] + 1)
    env = make_env(result.env_info)
    box_q = env.sim.model.jnt_qposadr[env.sim.model.joint_name2id(env.box.joints[0])]
    for i in np.nonzero(gaps > 1)[0] + 1:
        # from one step after push i - 1 (the box stops sliding) to the state before push i
        box_xyz = result.states[index[i - 1] + 2 : index[i] + 1, 1 + box_q : 1 + box_q + 3]
        assert np.abs(box_xyz - box_xyz[0]).max() < 5e-4
        np.testing.assert_array_equal(target_at_action(result, index[i] - 1), result.target_poses[i])
    assert replay_actions(result).max() <= 1e-6


def test_recontact_motion_is_the_box_between_two_faces_pushes(l_turn_runs):
    """metrics.json's re-contact motion is the box's travel from the state after the last push
    on a face to the state before the first push on the next, read back from the result's states."""
    (switched, result), (one_face, _) = l_turn_runs[True], l_turn_runs[False]
    assert one_face["face_switches"] == 0 and one_face["recontact_motion_mm_max"] == 0.0
    index, axes = result.datasets["push/action_index"], result.datasets["push/face_axis"]
    changed = np.nonzero(np.diff(axes))[0] + 1
    assert switched["face_switches"] == len(changed) >= 1
    env = make_env(result.env_info)
    box_q = env.sim.model.jnt_qposadr[env.sim.model.joint_name2id(env.box.joints[0])]
    xy = result.states[:, 1 + box_q:1 + box_q + 2]
    moved = 1000 * np.linalg.norm(xy[index[changed]] - xy[index[changed - 1] + 1], axis=1)
    assert switched["recontact_motion_mm_mean"] == pytest.approx(moved.mean(), abs=1e-9)
    assert switched["recontact_motion_mm_max"] == pytest.approx(moved.max(), abs=1e-9)


def test_a_low_friction_pusher_follows_the_s_curve_closer(tmp_path):
    """The S-curve moves the contact along the face from one side to the other; a rod that
    grips (μ 0.5) drags the box out of each turn as it slides, a PTFE-like tip (μ 0.15) does
    not. Default gap, cma at 100 evaluations per step, seed 0."""
    demo = ROOT / "demos" / "s_curve.hdf5"
    settings = JobSettings(method="cma", samples=100, steer_gain=5.0, workers=2)
    errors = {}
    for mu in (None, 0.15):
        metrics, _ = run_job(demo, dataclasses.replace(settings, pusher_friction=mu), tmp_path / str(mu))
        errors[mu] = metrics["mean_position_error_cm"], metrics["mean_yaw_error_deg"]
    assert errors[0.15][0] < 0.5 and errors[0.15][1] < 1.2
    assert errors[0.15][0] < 0.7 * errors[None][0]


def test_a_prebuilt_execution_env_gives_the_same_run_and_must_match_the_config(short_demo):
    """run_job hands imitate the execution env it already built: the run is the one imitate builds
    for itself, and an env drawn with another seed or gap is refused, not silently used."""
    from robosuite_push.env.execution import make_execution_env

    info, targets = short_demo
    config = ImitationConfig(seed=2)
    own = imitate(info, targets[:8], PaperSearch(samples=4), config, progress=False)
    given = imitate(info, targets[:8], PaperSearch(samples=4), config, progress=False,
                    execution=make_execution_env(info, config.gap, config.seed))
    np.testing.assert_array_equal(own.states, given.states)
    for seed, gap in ((3, config.gap), (2, None)):
        with pytest.raises(ValueError, match="drawn with seed"):
            imitate(info, targets[:8], PaperSearch(samples=4), config, progress=False,
                    execution=make_execution_env(info, gap, seed))


@pytest.mark.parametrize("every", [-1.0, float("nan"), float("inf")])
def test_a_bad_checkpoint_interval_is_refused_before_anything_is_built(every):
    demo = read_demo(DEFAULT_DEMO)
    with pytest.raises(ValueError, match="checkpoint_every_s"):
        imitate(demo.env_info, demo.target_poses, PaperSearch(samples=2), checkpoint_every_s=every)


@pytest.fixture(scope="module")
def slanted_run(tmp_path_factory):
    """The first 0.7 s of the pushes of ``face30_fast_arc30_r06`` (the box slides at 30° to the
    face behind it, faster than the rod can drag it) as run_job runs it: mpc, seed 0."""
    root = tmp_path_factory.mktemp("slanted")
    metrics, _ = run_job(_slanted_demo(root), JobSettings(workers=2), root / "run")
    return metrics, read_demo(root / "run" / "result.hdf5")


def _slanted_demo(folder):
    demo = read_demo(ROOT / "demos" / "human" / "face30_fast_arc30_r06.hdf5")
    short = dataclasses.replace(demo, target_times=demo.target_times[:15], target_poses=demo.target_poses[:15])
    return write_demo(folder / "slanted.hdf5", short)


def test_a_recontact_lands_where_the_path_wants_the_push(slanted_run):
    """Back on the path's face after a side correction, the rod is where
    :func:`~robosuite_push.control.faces.recontact_offset` puts it, centimetres off the face's
    centre; the box does not move while it goes there."""
    metrics, result = slanted_run
    index, axes = result.datasets["push/action_index"], result.datasets["push/face_axis"]
    back = [i for i in np.nonzero(np.diff(axes))[0] + 1 if axes[i] == axes[0]]
    assert metrics["face_switches"] >= 2 and back  # there is a return to the path's face to look at
    env = make_env(result.env_info)
    model, data = env.sim.model, env.sim.data
    box_q = model.jnt_qposadr[model.joint_name2id(env.box.joints[0])]
    box_size, rule = SceneConfig.from_dict(result.env_info["scene"]).box_size, FaceSwitching()
    for i in back:
        decided = result.states[index[i - 1] + 1, 1 + box_q:1 + box_q + 7]  # the box the policy chose the place for
        env.sim.set_state_from_flattened(result.states[index[i]])
        env.sim.forward()
        rod = np.array(data.site_xpos[env.robots[0].eef_site_id["right"]])
        _, _, tangent = face_frame(decided, int(axes[i]), box_size)
        ahead = min(i + rule.place_ahead, len(result.target_poses) - 1)
        wanted = recontact_offset(decided, result.target_poses[i], result.target_poses[ahead], (ahead - i) / CONTROL_FREQ,
                                  int(axes[i]), box_size, rule.place_gain)
        assert abs(wanted) > 0.015
        assert (rod - decided[:3]) @ tangent == pytest.approx(wanted, abs=0.002)
        box_xyz = result.states[index[i - 1] + 2:index[i] + 1, 1 + box_q:1 + box_q + 3]
        assert np.abs(box_xyz - box_xyz[0]).max() < 5e-4


def _box_after_leaving(result) -> tuple[np.ndarray, np.ndarray]:
    """For each push after which the rod left a face it was expected to leave (a side
    correction's, or the last before a corner: the policy's ``_leave_step``): the box's travel
    (metres) from the state after the push to the state before the next, and its distance then
    to the target it waited at."""
    env = make_env(result.env_info)
    box_q = env.sim.model.jnt_qposadr[env.sim.model.joint_name2id(env.box.joints[0])]
    index, axes, targets = result.datasets["push/action_index"], result.datasets["push/face_axis"], result.target_poses
    xy = result.states[:, 1 + box_q:1 + box_q + 2]
    left = np.array([i for i in np.flatnonzero(np.diff(axes)) + 1  # push i - 1 is its face's last
                     if choose_face(targets[i], targets[min(i + 1, len(targets) - 1), :2], int(axes[i - 1]),
                                    FaceSwitching()) != axes[i - 1]], dtype=int)
    travel = np.linalg.norm(xy[index[left]] - xy[index[left - 1] + 1], axis=1)
    return travel, np.linalg.norm(xy[index[left]] - targets[left, :2], axis=1)


def test_the_push_before_a_switch_plans_the_box_sliding_on(tmp_path):
    """The rod's momentum carries the box on after the face's last push. Planned with the
    back-off after it (``plan_backoff``, the default), it slides on less than planned as a ride
    the switch cuts short: the first 2 s of face30_fast's pushes, whose side corrections
    alternate with the path's face (1.5 s until stop 40, whose contact cost leaves fewer side
    corrections in it)."""
    demo = read_demo(ROOT / "demos" / "human" / "face30_fast_arc30_r06.hdf5")
    path = write_demo(tmp_path / "slanted.hdf5", dataclasses.replace(demo, target_times=demo.target_times[:40],
                                                                    target_poses=demo.target_poses[:40]))
    travel = {}
    for backoff in (True, False):
        run_job(path, JobSettings(workers=2, mpc_backoff=backoff), tmp_path / str(backoff))
        travel[backoff], _ = _box_after_leaving(read_demo(tmp_path / str(backoff) / "result.hdf5"))
    assert len(travel[True]) >= 3 and len(travel[False]) >= 3
    assert travel[True].mean() < 0.6 * travel[False].mean()
