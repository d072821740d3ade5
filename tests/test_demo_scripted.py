"""Scripted pushes a person makes: the script's maths, the shipped set's coverage, and that the
shipped demos are what the script renders."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosuite_push.demo.io import read_demo
from robosuite_push.demo.scripted import (BOXES, HUMAN_PUSHES, RANDOM_RANGES, REAL_BOX, Arc, Move, ScriptedPush,
                                          _profile, make_scripted_demo, mirrored, path_at, random_push, script_poses,
                                          travelled, with_box)
from tests.conftest import ROOT

HUMAN = ROOT / "demos" / "human"


@pytest.mark.parametrize("profile", ["smooth", "abrupt"])
def test_a_move_starts_and_ends_at_rest_and_covers_its_distance(profile):
    tau = np.linspace(0.0, 1.0, 2001)
    s = _profile(tau, profile, 3.0)
    assert s[0] == 0.0 and s[-1] == pytest.approx(1.0) and np.all(np.diff(s) >= -1e-12)
    speed = np.gradient(s, tau)
    assert speed[0] == pytest.approx(0.0, abs=1e-2) and speed[-1] == pytest.approx(0.0, abs=1e-2)
    if profile == "abrupt":  # at cruise speed after a 0.12 s ramp
        assert speed[int(0.1 * len(tau))] == pytest.approx(speed[len(tau) // 2], rel=1e-6)


def test_rests_are_still_and_moves_follow_each_other():
    moves = (Move(1.0), Move(2.0, 0.2), Move(0.5), Move(1.0, 0.1, "abrupt"))
    t = np.linspace(0.0, 4.5, 901)
    s, envelope = travelled(moves, t)
    assert np.all(s[t <= 1.0] == 0.0) and np.all(envelope[t < 1.0] == 0.0)
    assert np.allclose(s[(t >= 3.0) & (t <= 3.5)], 0.2) and s[-1] == pytest.approx(0.3)
    assert np.all(np.diff(s) >= -1e-12)


def test_an_arc_ends_where_geometry_says():
    radius = 0.3
    arcs = (Arc(0.1), Arc(radius * math.pi / 2, 90.0, 60.0))
    xyyaw, heading = path_at(arcs, np.array([0.0, 0.1, 0.1 + radius * math.pi / 2]), math.radians(15.0))
    assert xyyaw[1, :2] == pytest.approx([0.1, 0.0])
    assert xyyaw[2, :2] == pytest.approx([0.1 + radius, radius])  # a quarter circle to the left
    assert heading[2] == pytest.approx(math.pi / 2)
    assert math.degrees(xyyaw[2, 2]) == pytest.approx(15.0 + 60.0)  # the box turns its own 60°


def test_the_hand_is_still_at_rest_and_the_script_is_a_pure_function():
    push = HUMAN_PUSHES[0]
    t = np.linspace(0.0, push.duration_s, 400)
    a, b = script_poses(push, t), script_poses(push, t)
    assert np.array_equal(a, b)
    rest = t < push.moves[0].duration_s
    assert np.all(a[rest] == a[0])


def test_moves_must_cover_the_path():
    with pytest.raises(ValueError, match="cover"):
        ScriptedPush("x", "x", "real", (Arc(0.2),), (Move(2.0, 0.1),))


def _turns(push: ScriptedPush) -> list[tuple[float, float]]:
    """(turn in degrees, radius in m) of each turning arc."""
    return [(a.turn_deg, a.length_m / math.radians(abs(a.turn_deg))) for a in push.arcs if a.turn_deg]


def test_the_shipped_set_covers_what_a_person_does():
    pushes = HUMAN_PUSHES
    assert len(pushes) >= 8
    moving = [[m for m in p.moves if m.distance_m > 0] for p in pushes]
    assert any(p.moves[0].distance_m == 0 for p in pushes)  # a rest before the start
    assert any(any(m.distance_m == 0 for m in p.moves[1:-1]) for p in pushes)  # a stop in the middle
    assert {m.profile for ms in moving for m in ms} == {"smooth", "abrupt"}
    turns = [t for p in pushes for t in _turns(p)]
    for angle in (30, 60, 90):
        assert any(abs(abs(t) - angle) < 1 and 0.2 - 1e-9 <= r <= 0.6 + 1e-9 for t, r in turns), angle
    assert {round(r, 3) for _, r in turns} >= {0.2, 0.6}
    s_bends = [p for p in pushes if len({np.sign(a.turn_deg) for a in p.arcs if a.turn_deg}) == 2]
    assert any(max(abs(a.turn_deg) for a in p.arcs) <= 60 and abs(sum(a.turn_deg for a in p.arcs)) < 1
               for p in s_bends)  # ±30° of heading: 30, −60, 30
    assert any(np.sign(a.turn_deg) == -np.sign(a.box_turn) and a.turn_deg for p in pushes for a in p.arcs)
    offsets = {abs(p.face_offset_deg) for p in pushes}
    assert {0.0, 15.0, 30.0} <= offsets
    speeds = [m.distance_m / m.duration_s for ms in moving for m in ms]
    assert min(speeds) <= 0.031 and max(speeds) >= 0.14
    assert {p.box for p in pushes} == {"real", "small"} and tuple(REAL_BOX.box_size) == (0.25, 0.16, 0.14)


@pytest.mark.parametrize("push", HUMAN_PUSHES, ids=lambda p: p.name)
def test_each_shipped_demo_says_what_it_is(push):
    demo = read_demo(HUMAN / f"{push.name}.hdf5")
    assert (HUMAN / f"{push.name}.mp4").is_file() and (HUMAN / f"{push.name}_camera.json").is_file()
    assert demo.attrs["description"] == push.description
    assert demo.attrs["scripted"]["push"] == push.to_dict()
    assert demo.attrs["kind"] == "video"  # it went through the video stage
    # the extraction found the scripted motion to the millimetre
    error = np.linalg.norm(demo.datasets["truth/targets"][:, :2] - demo.target_poses[:, :2], axis=1)
    assert error.max() < 1e-3


def test_the_script_renders_the_shipped_demo(tmp_path):
    """The shortest of the set, rendered again: the same targets, to the rendering's noise.

    On one machine rendering, encoding and the video stage are deterministic (equal to 1e-6),
    but MuJoCo's software renderer does not draw the same pixels on every CPU: the file shipped
    from an Intel host, remade on an AMD EPYC one, is 0.06 mm and 0.08° off at worst. The bounds
    are a few times that and far inside the extraction's own 1 mm (the test above)."""
    push = min(HUMAN_PUSHES, key=lambda p: p.duration_s)
    made = make_scripted_demo(tmp_path / f"{push.name}.hdf5", push).demo
    shipped = read_demo(HUMAN / f"{push.name}.hdf5")
    assert made.target_poses.shape == shipped.target_poses.shape
    np.testing.assert_allclose(made.target_poses[:, :3], shipped.target_poses[:, :3], rtol=0, atol=2e-4)  # m
    np.testing.assert_allclose(made.target_poses[:, 3:], shipped.target_poses[:, 3:], rtol=0, atol=2e-3)  # ≈ 0.2°


def test_random_pushes_are_drawn_from_the_shipped_class_and_repeat_by_seed():
    """Held-out draws: the same push for the same seed, other pushes for other seeds, each
    inside the ranges of the shipped set (its turns, radii, face offsets, speeds)."""
    r = RANDOM_RANGES
    pushes = [random_push(seed) for seed in range(40)]
    assert random_push(3) == pushes[3] and len({p.arcs for p in pushes}) == 40
    for seed, p in enumerate(pushes):
        assert p.name == f"random_{seed}" and p.box in ("real", "small")
        length = sum(a.length_m for a in p.arcs)
        assert length <= r["max_length_m"] + 1e-9
        moving = [m for m in p.moves if m.distance_m > 0]
        assert len(moving) == 1 and r["speed_m_s"][0] - 1e-3 <= moving[0].distance_m / moving[0].duration_s
        assert moving[0].distance_m / moving[0].duration_s <= r["speed_m_s"][1] + 1e-3
        assert abs(p.face_offset_deg) <= r["face_offset_deg"][1]
        for turn, radius in _turns(p):
            assert r["turn_deg"][0] * 0.5 - 0.1 <= abs(turn) <= r["turn_deg"][1] + 0.1
            assert radius <= r["radius_m"][1] + 1e-9
    # the class holds both boxes, both profiles, single turns and S-bends, either way round
    assert {p.box for p in pushes} == {"real", "small"}
    assert {m.profile for p in pushes for m in p.moves if m.distance_m} == {"smooth", "abrupt"}
    assert {len(_turns(p)) for p in pushes} == {1, 2}
    assert {np.sign(_turns(p)[0][0]) for p in pushes} == {-1.0, 1.0}


@pytest.mark.parametrize("seed", [5, 11])  # one turn, and an S
def test_a_mirrored_push_is_the_same_motion_reflected_across_its_starting_line(seed):
    push = random_push(seed)
    mirror = mirrored(push)
    assert mirror.name == f"random_{seed}_mirror"
    assert (mirror.box, mirror.moves, mirror.seed) == (push.box, push.moves, push.seed)
    s = np.linspace(0.0, sum(a.length_m for a in push.arcs), 200)
    (pose, heading), (reflected, mirror_heading) = (path_at(p.arcs, s, math.radians(p.face_offset_deg))
                                                    for p in (push, mirror))
    np.testing.assert_allclose(reflected, pose * [1.0, -1.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(mirror_heading, -heading, atol=1e-12)
    assert np.ptp(pose[:, 1]) > 0.02  # it turns: the reflection is not trivially the same path
    again = mirrored(mirror)
    assert (again.arcs, again.face_offset_deg) == (push.arcs, push.face_offset_deg)


def test_a_push_with_the_other_box_keeps_its_path_and_timing():
    push = random_push(5)  # odd: the real box
    small = with_box(push, "small")
    assert push.box == "real" and small.name == "random_5_small" and small.scene == BOXES["small"]
    assert (small.arcs, small.moves, small.face_offset_deg, small.camera, small.seed) == (
        push.arcs, push.moves, push.face_offset_deg, push.camera, push.seed)
