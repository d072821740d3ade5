"""Face choice: keep the pushed face while the path stays in its cone, else the closest face;
and where on the new face the rod lands."""

from __future__ import annotations

import numpy as np
import pytest

from robosuite_push.control.faces import (EDGE_MARGIN, PUSH_AXES, FaceSwitching, choose_face, push_axis_directions,
                                         recontact_offset)
from robosuite_push.control.ik import face_frame
from robosuite_push.control.ride import FACE_ANGLE
from tests.conftest import box_at

RULE = FaceSwitching()


def heading(deg: float) -> np.ndarray:
    return np.array([np.cos(np.deg2rad(deg)), np.sin(np.deg2rad(deg))])


def test_push_directions_are_the_faces_inward_normals(scene):
    pose = box_at(scene, x=0.0, y=0.0, yaw=0.7)
    for axis, direction in zip(PUSH_AXES, push_axis_directions(pose)):
        _, normal, _ = face_frame(pose, axis, scene.box_size)
        np.testing.assert_allclose(direction, normal[:2], atol=1e-12)


@pytest.mark.parametrize("yaw", [0.0, 0.6, -2.0])
@pytest.mark.parametrize("wanted_deg, expected", [(0.0, 1), (30.0, 1), (-45.0, 1), (-50.0, -2), (90.0, 2), (-90.0, -2),
                                                  (180.0, -1), (130.0, 2), (-140.0, -1)])
def test_switches_only_when_the_path_leaves_the_cone(scene, yaw, wanted_deg, expected):
    """From face +1 (pushing along the box's +x): within 47° it stays, beyond it takes the face
    closest to the wanted motion, whatever the box's yaw."""
    pose = box_at(scene, x=0.0, y=0.0, yaw=yaw)
    goal = pose[:2] + 0.05 * heading(np.rad2deg(yaw) + wanted_deg)
    assert choose_face(pose, goal, 1, RULE) == expected


def test_no_switch_back_across_the_hysteresis(scene):
    """At 46° from +x the face +2 is closer, but +1 is kept; once on +2 it is kept too."""
    pose = box_at(scene, x=0.0, y=0.0)
    goal = pose[:2] + 0.05 * heading(46.0)
    assert choose_face(pose, goal, 1, RULE) == 1
    assert choose_face(pose, goal, 2, RULE) == 2


def test_a_box_on_its_target_keeps_its_face(scene):
    pose = box_at(scene, x=0.0, y=0.0)
    goal = pose[:2] + 0.9 * RULE.min_distance * heading(180.0)  # a small overshoot
    assert choose_face(pose, goal, 1, RULE) == 1
    assert choose_face(pose, pose[:2] + 1.1 * RULE.min_distance * heading(180.0), 1, RULE) == -1


@pytest.mark.parametrize("kwargs", [{"lookahead": 0}, {"min_distance": -0.01}, {"keep_angle": np.deg2rad(40)},
                                    {"min_distance": float("nan")}, {"place_ahead": 0}, {"place_gain": -0.1},
                                    {"place_gain": 1.5}, {"place_gain": float("nan")}, {"end_radius": -0.001},
                                    {"end_radius": float("nan")}])
def test_rule_refuses_values_that_would_chatter_or_mean_nothing(kwargs):
    with pytest.raises(ValueError):
        FaceSwitching(**kwargs)


def test_a_box_drifting_off_the_path_leaves_the_face_early(scene):
    """A box pushed along +x at 5 cm/s (20 Hz) that has drifted 5 mm to the side: the
    default's next target (2.5 mm on) is 63° off the face's axis, so the rod changes face;
    looked at 3 steps ahead (7.5 mm on) the same drift is 34° off, at 5 (1.25 cm on) 22°.
    The drift that makes a switch, the path's length ahead times tan 47°, grows with the
    look-ahead: 2.7 mm, 8.0 mm and 1.34 cm."""
    pose = box_at(scene, x=0.0, y=0.0)
    path = lambda steps: pose[:2] + np.array([0.05 / 20 * steps, -0.005])  # the path 5 mm to the box's −y
    assert RULE.lookahead == 1
    assert choose_face(pose, path(RULE.lookahead), 1, RULE) == -2
    assert choose_face(pose, path(3), 1, FaceSwitching(lookahead=3, min_distance=0.006)) == 1
    assert choose_face(pose, path(5), 1, FaceSwitching(lookahead=5, min_distance=0.01)) == 1
    for steps, drift in ((1, 0.00268), (3, 0.00804), (5, 0.0134)):  # the drift at the cone's edge
        rule = FaceSwitching(lookahead=steps)
        assert choose_face(pose, pose[:2] + [0.05 / 20 * steps, -1.01 * drift], 1, rule) == -2
        assert choose_face(pose, pose[:2] + [0.05 / 20 * steps, -0.99 * drift], 1, rule) == 1


def test_the_scripts_help_gives_the_default_keep_angle():
    """``--switch-keep-angle``'s help (kept in cli, so ``--help`` imports no robosuite) says the rule's default."""
    from robosuite_push.cli import KEEP_ANGLE_HELP

    assert KEEP_ANGLE_HELP.endswith(f"({np.rad2deg(RULE.keep_angle):g})")


def test_looking_keeps_the_gate_at_4_cm_per_s():
    """``looking(steps)``: the default at 1 step, the rule before it (6 mm in 3 steps) at 3."""
    assert FaceSwitching.looking(1) == RULE == FaceSwitching(lookahead=1, min_distance=0.002)
    assert FaceSwitching.looking(3) == FaceSwitching(lookahead=3, min_distance=0.006)
    assert FaceSwitching.looking(5).min_distance / 5 * 20 == pytest.approx(0.04)  # m/s at 20 Hz


def sliding(pose: np.ndarray, deg: float, turn: float = 0.0, distance: float = 0.0125) -> np.ndarray:
    """The pose ``distance`` metres on from ``pose`` at ``deg`` degrees from the box's +x, turned
    by ``turn`` radians."""
    yaw = 2 * np.arctan2(pose[6], pose[3])
    moved = pose.copy()
    moved[:2] += distance * heading(np.rad2deg(yaw) + deg)
    moved[3], moved[6] = np.cos((yaw + turn) / 2), np.sin((yaw + turn) / 2)
    return moved


@pytest.mark.parametrize("yaw", [0.0, 0.6, -2.0])
def test_a_slide_at_an_angle_lands_the_rod_where_the_push_passes_through_the_centre(scene, yaw):
    """A box to slide at 30° to face +1's normal, without turning: the push's line goes through
    the centre, so it crosses the face ``half-depth · tan 30°`` to the side the box leaves; the
    rod lands at ``place_gain`` of that. Along the normal it lands at the centre. In the box's
    frame, whatever its yaw."""
    pose = box_at(scene, x=0.0, y=0.0, yaw=yaw)
    depth = 0.5 * scene.box_size[0]
    for deg in (30.0, -30.0):
        offset = recontact_offset(pose, pose, sliding(pose, deg), 0.25, 1, scene.box_size, RULE.place_gain)
        assert offset == pytest.approx(-np.sign(deg) * RULE.place_gain * depth * np.tan(np.deg2rad(30.0)), abs=1e-9)
        assert recontact_offset(pose, pose, sliding(pose, deg), 0.25, 1, scene.box_size, 1.0) == \
            pytest.approx(offset / RULE.place_gain, abs=1e-9)
    assert recontact_offset(pose, pose, sliding(pose, 0.0), 0.25, 1, scene.box_size, 1.0) == pytest.approx(0.0, abs=1e-9)


def test_the_place_stays_on_the_face_and_off_a_side_face(scene):
    """At 44° the line through the centre crosses the face past its edge: the rod lands
    EDGE_MARGIN inside it. Past 45° the face is a side correction's, and it lands at the centre;
    so it does with gain 0 and on a path at rest."""
    pose = box_at(scene, x=0.0, y=0.0)
    half_width = 0.5 * scene.box_size[1]
    assert recontact_offset(pose, pose, sliding(pose, 44.0), 0.25, 1, scene.box_size, 1.0) == \
        pytest.approx(-(half_width - EDGE_MARGIN))
    assert recontact_offset(pose, pose, sliding(pose, 46.0), 0.25, 1, scene.box_size, 1.0) == 0.0
    assert recontact_offset(pose, pose, sliding(pose, 180.0), 0.25, 1, scene.box_size, 1.0) == 0.0
    assert recontact_offset(pose, pose, sliding(pose, 30.0), 0.25, 1, scene.box_size, 0.0) == 0.0
    assert recontact_offset(pose, pose, pose, 0.25, 1, scene.box_size, 1.0) == 0.0


@pytest.mark.parametrize("axis", PUSH_AXES)
def test_a_turning_path_lands_the_rod_to_the_side_that_turns_the_box(scene, axis):
    """Straight along a face's normal but turning counter-clockwise: the push must pass to the
    right of the centre (its moment about z positive), on the face's −tangent side."""
    pose = box_at(scene, x=0.0, y=0.0, yaw=0.3)
    deg = np.rad2deg(FACE_ANGLE[axis])  # the face's normal from the box's +x
    offset = recontact_offset(pose, pose, sliding(pose, deg, turn=0.05), 0.25, axis, scene.box_size, 1.0)
    assert offset < -0.002
    assert recontact_offset(pose, pose, sliding(pose, deg, turn=-0.05), 0.25, axis, scene.box_size, 1.0) == \
        pytest.approx(-offset)


def test_the_scripts_help_gives_the_default_place_gain():
    from robosuite_push.cli import PLACE_GAIN_HELP

    assert f"({RULE.place_gain:g};" in PLACE_GAIN_HELP


def test_the_scripts_help_gives_the_default_switch_at_end():
    from robosuite_push.cli import SWITCH_AT_END_HELP
    from robosuite_push.control.approach import ApproachSettings

    assert not RULE.at_end and SWITCH_AT_END_HELP.endswith("(off)")
    assert f"more than {ApproachSettings().far_reach:g} m from the robot's base" in SWITCH_AT_END_HELP


def test_the_scripts_help_gives_the_default_end_radius():
    from robosuite_push.cli import SWITCH_END_RADIUS_HELP

    assert f"({RULE.end_radius * 1000:g}; 0: at the final rest)" in SWITCH_END_RADIUS_HELP
