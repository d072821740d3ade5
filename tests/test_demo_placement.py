"""Placing a path on the table: on it, in reach, and never where the robot's start would touch
the box — over a grid of paths (lengths 5–60 cm, every heading, box yaws against the motion,
two boxes), checked geometrically for all of it and in simulation (the approach in a real
PushBox) for a spread of it."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from robosuite_push.config import SceneConfig
from robosuite_push.control.approach import ApproachPath
from robosuite_push.control.faces import dominant_push_axis
from robosuite_push.control.ik import PushGeometry, hold_action
from robosuite_push.demo.placement import (REACH, Placement, RobotStart, box_clearance, check_clear_start,
                                           check_reachable, place_motion, place_on_table, reach_margin, robot_start)
from robosuite_push.env.factory import CONTROL_FREQ, env_info, make_env
from robosuite_push.env.pusher import ROD_RADIUS
from robosuite_push.errors import InputError
from robosuite_push.metrics import pre_push_motion

BOXES = {"real": SceneConfig(box_size=(0.25, 0.16, 0.14)), "small": SceneConfig(box_size=(0.12, 0.12, 0.10))}
LENGTHS = (0.05, 0.2, 0.4, 0.6)
HEADINGS = tuple(range(0, 360, 30))
YAWS = (0, 15, 30, 45, 90)  # the box's +x axis against the motion, degrees


def straight(length: float, yaw_deg: float, n: int = 60) -> np.ndarray:
    """(n, 4, 4) a straight motion of ``length`` m at ``yaw_deg`` from the box's x axis."""
    a, s = np.deg2rad(yaw_deg), np.linspace(0.0, length, n)
    m = np.tile(np.eye(4), (n, 1, 1))
    m[:, 0, 3], m[:, 1, 3] = s * np.cos(a), s * np.sin(a)
    return m


def turning(length: float, yaw_deg: float, turn_deg: float = 60.0, n: int = 60) -> np.ndarray:
    """(n, 4, 4) an arc of ``length`` m turning ``turn_deg``, the box turning with it."""
    k = np.deg2rad(turn_deg) / length
    u = np.linspace(0.0, length, n)
    a = np.deg2rad(yaw_deg)
    m = np.tile(np.eye(4), (n, 1, 1))
    x, y = np.sin(k * u) / k, (1 - np.cos(k * u)) / k
    m[:, 0, 3], m[:, 1, 3] = np.cos(a) * x - np.sin(a) * y, np.sin(a) * x + np.cos(a) * y
    c, s = np.cos(k * u), np.sin(k * u)
    m[:, 0, 0], m[:, 0, 1], m[:, 1, 0], m[:, 1, 1] = c, -s, s, c
    return m


def grid():
    for box, length, heading, yaw in itertools.product(BOXES, LENGTHS, HEADINGS, YAWS):
        yield box, length, heading, yaw


def test_robot_start_is_the_home_pose():
    robot = robot_start()
    assert robot.base_xy == pytest.approx((-0.66, 0.0), abs=1e-6)
    assert -0.25 < robot.rod_xy[0] < -0.15 and abs(robot.rod_xy[1]) < 1e-6  # above the table, in front


def test_grid_every_path_is_placed_clear_or_refused_as_unreachable():
    """The whole grid, geometrically: each placement keeps the box on the table, the rod in
    reach and the start clear; a refusal is only ever for a path no translation can fit."""
    robot, placed, refused = robot_start(), 0, 0
    for box, length, heading, yaw in grid():
        scene = BOXES[box]
        for motion in (straight(length, yaw), turning(length, yaw)):
            try:
                poses = place_on_table(motion, scene, Placement(heading_deg=heading), robot=robot)
            except InputError as err:
                assert "no place on the table" in str(err), (box, length, heading, yaw, str(err))
                refused += 1
                continue
            placed += 1
            check_reachable(poses, scene, dominant_push_axis(poses), np.array(robot.base_xy), "grid")
            gap = box_clearance(np.array(robot.rod_xy)[None], poses[0], scene.box_size)[0] - ROD_RADIUS
            assert gap >= Placement().clearance_m - 1e-9, (box, length, heading, yaw, gap)
            # the motion is the video's: only translated and turned
            rel = place_motion(motion, scene, heading, (0.0, 0.0))
            assert np.allclose(poses[:, :2] - poses[0, :2], rel[:, :2] - rel[0, :2], atol=1e-9)
            assert np.allclose(np.abs(poses[:, 3:]), np.abs(rel[:, 3:]), atol=1e-9)
    assert placed > 0.7 * (placed + refused)  # most of the grid fits; the rest is the arm's reach
    # every short path fits at every heading
    assert all(_fits(place_on_table, BOXES[b], h, y) for b in BOXES for h in HEADINGS for y in YAWS)


def _fits(place, scene, heading, yaw) -> bool:
    try:
        place(straight(0.05, yaw), scene, Placement(heading_deg=heading))
        return True
    except InputError:
        return False


def test_preferred_centre_is_kept_when_it_is_clear():
    scene = BOXES["real"]
    poses = place_on_table(straight(0.4, 0.0), scene, Placement())
    assert 0.5 * (poses[0, :2] + poses[-1, :2]) == pytest.approx((-0.15, 0.0), abs=1e-9)


def test_short_path_is_moved_off_the_rod():
    """Centred on the preferred point, a 5 cm path would put the box where the rod hangs."""
    scene, robot = BOXES["real"], robot_start()
    centred = place_motion(straight(0.05, 0.0), scene, 90.0, (-0.15, 0.0))
    assert box_clearance(np.array(robot.rod_xy)[None], centred[0], scene.box_size)[0] == 0.0
    with pytest.raises(InputError, match="knock"):
        check_clear_start(centred[0], scene, robot, "centred")
    placed = place_on_table(straight(0.05, 0.0), scene, Placement())
    check_clear_start(placed[0], scene, robot, "placed")


def test_a_path_that_fits_only_over_the_rod_is_an_input_error():
    """A table so small that every reachable place holds the rod's start: refused, by name."""
    scene = SceneConfig(box_size=(0.25, 0.16, 0.14), table_full_size=(0.5, 0.5, 0.05), table_offset=(-0.25, 0.0, 0.8))
    robot = RobotStart(base_xy=(-0.66, 0.0), rod_xy=(-0.2, 0.0))
    with pytest.raises(InputError, match="my_video.mp4: every place"):
        place_on_table(straight(0.05, 0.0), scene, Placement(), robot=robot, source="my_video.mp4")


def test_reach_margin_is_the_distance_to_the_nearest_limit():
    assert reach_margin(np.array([0.55, 0.0])) == pytest.approx(min(0.55 - REACH[0], REACH[1] - 0.55))
    assert reach_margin(np.array([REACH[0] - 0.01, 0.0])) < 0 and reach_margin(np.array([0.0, 0.55])) < 0


#: A spread of the grid run in simulation: the real box short to long every 45°, the small one
#: short and long every 90°, each square to the motion and 30° off it.
SIMULATED = ([("real", length, h, y) for length in (0.05, 0.3, 0.6) for h in range(0, 360, 45) for y in (0, 30)]
             + [("small", length, h, y) for length in (0.05, 0.6) for h in range(0, 360, 90) for y in (0, 30)])


@pytest.fixture(scope="module")
def envs():
    return {name: make_env(env_info(scene, np.array([0.3, 0.45, scene.box_rest_z(), 1.0, 0, 0, 0])))
            for name, scene in BOXES.items()}


def test_the_approach_never_touches_a_placed_box(envs):
    """From the robot's start pose to behind the pushed face, in real PushBox physics: the box
    does not move (≤ 0.05 mm, ≤ 0.01°) for any placed path of the spread."""
    worst, ran = (0.0, 0.0), 0
    for box, length, heading, yaw in SIMULATED:
        scene, env = BOXES[box], envs[box]
        try:
            poses = place_on_table(straight(length, yaw), scene, Placement(heading_deg=heading))
        except InputError:
            continue
        env.reset()
        env.set_box_pose(poses[0])
        eef = lambda: np.array(env.sim.data.site_xpos[env.robots[0].eef_site_id["right"]])  # noqa: E731
        geometry = PushGeometry(scene.box_size, scene.table_top_z)
        path = ApproachPath.to_face(eef(), poses[0], dominant_push_axis(poses), geometry, CONTROL_FREQ)
        while (goal := path.next_goal(eef())) is not None:
            env.step(hold_action(goal))
        moved = pre_push_motion(env.box_pose, poses[0])
        assert moved["pre_push_displacement_mm"] <= 0.05, (box, length, heading, yaw, moved)
        assert moved["pre_push_rotation_deg"] <= 0.01, (box, length, heading, yaw, moved)
        assert np.linalg.norm(eef() - path.end) < 0.002  # and the rod got there
        worst = max(worst[0], moved["pre_push_displacement_mm"]), max(worst[1], moved["pre_push_rotation_deg"])
        ran += 1
    assert ran >= 0.7 * len(SIMULATED)
