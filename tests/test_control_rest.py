"""No push while the target rests: the gate's rule, and what a run does to a resting box —
before the first push, and through a first second at rest."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robosuite_push.control.rest import RestGate, final_approach, final_rest, rest_ahead, target_rests
from robosuite_push.control.faces import dominant_push_axis
from robosuite_push.control.ik import face_frame
from robosuite_push.demo.io import read_demo
from robosuite_push.demo.placement import moved_start
from robosuite_push.imitation import ImitationConfig, imitate
from robosuite_push.search.methods import make_method
from tests.conftest import REAL, ROOT

SHIPPED = [*sorted((ROOT / "demos").glob("*.hdf5")), *sorted((ROOT / "demos" / "human").glob("*.hdf5"))]


def _poses(xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    return np.column_stack([xy, np.full(len(xy), 0.85), np.cos(yaw / 2), np.zeros((len(xy), 2)), np.sin(yaw / 2)])


def test_rest_needs_a_still_target_ahead_and_the_box_not_behind_it():
    gate, n = RestGate(lookahead=3), np.array([0.0, 1.0, 0.0])  # pushed along +y
    still = _poses(np.zeros((10, 2)), np.zeros(10))
    box = still[0]
    assert target_rests(still, box, gate, n)
    moving = still.copy()
    moving[4:, 0] += 1e-3  # moves 4 steps on: inside the lookahead (1 + 3)
    assert not target_rests(moving, box, gate, n)
    assert target_rests(moving[0:], box, RestGate(lookahead=2), n)
    turning = still.copy()
    turning[2:] = _poses(np.zeros((8, 2)), np.full(8, 1e-3))
    assert not target_rests(turning, box, gate, n)
    behind = box.copy()
    behind[1] -= 0.003  # the box 3 mm short of its target: it is still pushed onto it
    assert not target_rests(still, behind, gate, n)
    for dx, dy in [(0.0, 0.003), (0.005, 0.0), (-0.005, 0.001)]:  # past it or beside it: no push helps
        off = box.copy()
        off[:2] += [dx, dy]
        assert target_rests(still, off, gate, n), (dx, dy)
        turned = _poses(off[None, :2], np.array([np.deg2rad(1.0)]))[0]  # and turned 1° off it: pushed
        assert not target_rests(still, turned, gate, n), (dx, dy)
    turned_on = _poses(box[None, :2], np.array([np.deg2rad(1.0)]))[0]
    assert target_rests(still, turned_on, gate, n)  # on it (within 2 mm), turned or not: held, as ever
    assert not target_rests(still[:1], box, gate, n)  # no next target
    assert rest_ahead(moving, box, gate, n) == 3 and rest_ahead(still, box, gate, n) == gate.lookahead + 1
    assert rest_ahead(still, behind, gate, n) == 0
    assert final_rest(still, gate) == 0 and final_rest(moving, gate) == 4 and final_rest(turning, gate) == 2
    assert final_rest(moving[:5], gate) == 4  # its last step moves: no rest at the end


def test_the_final_approach_is_where_the_rest_of_the_path_stays_near_its_end():
    """A path slowing into its stop (steps of 8, 4, 2, 1, 0.5 mm, then at rest) is within 5 mm of
    its last target from the step that leaves 3.5 mm to go; the rest comes later."""
    steps = np.array([8.0, 4.0, 2.0, 1.0, 0.5, 0.0, 0.0]) * 1e-3
    poses = _poses(np.column_stack([np.concatenate([[0.0], np.cumsum(steps)]), np.zeros(8)]), np.zeros(8))
    assert final_approach(poses, 0.005) == 2 and final_rest(poses, RestGate()) == 5
    assert final_approach(poses, 0.0) == 5 and final_approach(poses, 1.0) == 0
    assert final_approach(poses[:2], 0.001) == 1  # only the last target is that near


def _first_moving(poses: np.ndarray) -> int:
    steps = np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1)
    return int(np.argmax(steps > 1e-5))


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_nothing_moves_the_box_before_the_first_push(path: Path):
    """Every shipped demo, as imitate.py runs it: the approach and any rest leave the box where
    the demo starts it (≤ 0.05 mm, ≤ 0.01°), recorded in the metrics."""
    demo = read_demo(path)
    targets = demo.target_poses[: _first_moving(demo.target_poses) + 3]
    result = imitate(demo.env_info, targets, make_method("paper", 10, 1e-5), ImitationConfig(seed=1, w_v=0.05),
                     progress=False)
    m = result.metrics
    assert m["pre_push_displacement_mm"] <= 0.05 and m["pre_push_rotation_deg"] <= 0.01, m


def test_real_straight_start_is_clean(tmp_path):
    """The real video's demo, made as the README makes it."""
    if not REAL.is_dir():
        pytest.skip("../shared/data/real_straight is not here")
    from robosuite_push.config import SceneConfig
    from robosuite_push.demo.make import demo_from_video

    demo = demo_from_video(REAL / "pushing_straight.mp4", REAL / "camera.json",
                           SceneConfig.load(ROOT / "demos" / "scenes" / "real_straight.json"))
    targets = demo.target_poses[: _first_moving(demo.target_poses) + 3]
    m = imitate(demo.env_info, targets, make_method("paper", 10, 1e-5), ImitationConfig(seed=0), progress=False).metrics
    assert m["pre_push_displacement_mm"] <= 0.05 and m["pre_push_rotation_deg"] <= 0.01, m


@pytest.mark.parametrize("method", ["paper", "cma"])
def test_a_first_second_at_rest_leaves_the_box_still(method):
    """``arc90_r02`` rests 1 s (and starts slowly): the gate holds the rod behind the face, then
    presses it onto it a few steps before the target moves; through the first second the box
    moves ≤ 0.5 mm."""
    demo = read_demo(ROOT / "demos" / "human" / "arc90_r02.hdf5")
    rest = _first_moving(demo.target_poses)
    assert 20 <= rest <= 26  # the first second is at rest
    targets = demo.target_poses[: rest + 6]
    result = imitate(demo.env_info, targets, make_method(method, 25, 1e-5),
                     ImitationConfig(seed=2, w_v=0.05, steer_gain=5.0 if method == "cma" else 0.0), progress=False)
    moved = np.linalg.norm(result.achieved[:21, :2] - targets[0, :2], axis=1)
    assert moved.max() <= 0.5e-3, moved
    assert result.held[: rest - 1].all() and not result.held[rest + 1:].any()
    assert result.metrics["rest_steps"] == int(result.held.sum())


@pytest.mark.parametrize("along, beside, held", [(4.0, 0.0, True), (0.0, 4.0, True), (0.0, 0.0, True),
                                                (-4.0, 0.0, False)], ids=["past", "beside", "on", "short"])
def test_a_box_no_push_can_bring_nearer_is_left_alone(along, beside, held):
    """``arc90_r02``'s first second at rest, the box started 4 mm off its target (mm along the
    push, and across it): past it or beside it, no push can bring it nearer, so the rod waits
    and the box stays where it started; short of it, it is pushed on."""
    demo = read_demo(ROOT / "demos" / "human" / "arc90_r02.hdf5")
    targets = demo.target_poses[: _first_moving(demo.target_poses) - 4]
    axis = dominant_push_axis(targets)  # the face the run pushes
    _, normal, tangent = face_frame(targets[0], axis, demo.env_info["scene"]["box_size"])
    dx, dy = (along * normal + beside * tangent)[:2]  # mm, world frame
    demo = moved_start(demo, dx, dy, 0.0)
    result = imitate(demo.env_info, targets, make_method("paper", 10, 1e-5), ImitationConfig(seed=2), progress=False)
    assert (result.push_axes == axis).all()
    start = np.asarray(demo.env_info["box_init_pose"][:2])
    moved = float(np.linalg.norm(result.achieved[1:, :2] - start, axis=1).max())
    if held:
        assert result.held.all() and moved <= 0.05e-3, (result.held, moved)
    else:
        assert not result.held[:3].any() and moved > 1e-3, (result.held, moved)
