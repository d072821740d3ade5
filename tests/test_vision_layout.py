"""Box layouts: where the tags are on the box, read from layout or scene files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from robosuite_push.config import FACES, SceneConfig, TagPlacement
from robosuite_push.env.push_box import tag_pose_in_box
from robosuite_push.errors import InputError
from robosuite_push.vision.layout import BoxLayout, load_layout, tag_object_points

ROOT = Path(__file__).resolve().parents[1]
BOX = (0.25, 0.16, 0.14)


@pytest.mark.parametrize("face", FACES)
@pytest.mark.parametrize("offset,rotation", [((0.0, 0.0), 0.0), ((0.01, -0.02), 30.0)])
def test_same_geometry_as_pushbox(face, offset, rotation):
    """The layout places every tag exactly where PushBox renders it."""
    tag = TagPlacement(tag_id=3, face=face, size=0.05, offset=offset, rotation_deg=rotation)
    layout = BoxLayout(BOX, (tag,))
    pos, rot = tag_pose_in_box(tag, np.asarray(BOX))
    np.testing.assert_allclose(layout.tag_pose(3)[:3, 3], pos, atol=1e-15)
    np.testing.assert_allclose(layout.tag_pose(3)[:3, :3], rot, atol=1e-15)
    corners = layout.tag_corners(3)
    np.testing.assert_allclose(corners, tag_object_points(0.05) @ rot.T + pos, atol=1e-15)
    # on the face, its normal pointing out of the box
    axis = "xyz".index(face[1])
    np.testing.assert_allclose(corners[:, axis], (1 if face[0] == "+" else -1) * BOX[axis] / 2)


def test_thickness_moves_tags_out():
    tags = (TagPlacement(0, "+z", 0.08), TagPlacement(1, "-y", 0.08))
    thin, thick = BoxLayout(BOX, tags), BoxLayout(BOX, tags, tag_thickness_m=2e-4)
    np.testing.assert_allclose(thick.tag_pose(0)[:3, 3] - thin.tag_pose(0)[:3, 3], [0, 0, 2e-4])
    np.testing.assert_allclose(thick.tag_pose(1)[:3, 3] - thin.tag_pose(1)[:3, 3], [0, -2e-4, 0])


def write(tmp_path, data, name="layout.json"):
    path = tmp_path / name
    path.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return path


def test_layout_file_and_scene_file(tmp_path):
    data = {"box_size": list(BOX), "tags": [{"tag_id": 0, "face": "+z", "size": 0.08},
                                           {"tag_id": 2, "face": "-y", "size": 0.07, "offset": [0.01, 0.0]}]}
    layout = load_layout(write(tmp_path, data))
    assert layout.tag_ids == (0, 2) and layout.tag(2).offset == (0.01, 0.0)
    assert BoxLayout.from_dict(layout.to_dict()) == layout
    scene = SceneConfig.load(ROOT / "demos" / "scenes" / "real_straight.json")
    as_layout = load_layout(ROOT / "demos" / "scenes" / "real_straight.json")
    assert as_layout == BoxLayout.from_scene(scene)
    real = load_layout(ROOT / "demos" / "scenes" / "real_straight_layout.json")
    assert real.tag_ids == (0, 2) and real.box_size == scene.box_size
    # without box_size, the caller's
    no_size = load_layout(write(tmp_path, {"tags": data["tags"]}, "n.json"), box_size=BOX)
    assert no_size.box_size == BOX


@pytest.mark.parametrize(
    "data, fragment",
    [
        ({"box_size": list(BOX), "tags": [{"tag_id": 0, "face": "+w", "size": 0.08}]}, "unknown face '+w'"),
        ({"box_size": list(BOX), "tags": [{"tag_id": 0, "face": "top", "size": 0.08}]}, "face"),
        ({"box_size": list(BOX), "tags": []}, "'tags'"),
        ({"box_size": list(BOX)}, "'tags'"),
        ({"tags": [{"tag_id": 0}]}, "box_size"),
        ({"box_size": [0.2, 0.1], "tags": [{"tag_id": 0}]}, "box_size"),
        ({"box_size": list(BOX), "tags": [{"tag_id": 0}, {"tag_id": 0, "face": "-y"}]}, "appears more than once"),
        ({"box_size": list(BOX), "tags": [{"tag_id": 0, "face": "-y", "size": 0.2}]}, "does not fit on face -y"),
        ({"box_size": list(BOX), "tags": [{"tag_id": 0, "size": 0.08, "offset": [0.1, 0.0]}]}, "does not fit"),
        ({"box_size": list(BOX), "tags": [{"tag_id": 0, "size": -0.08}]}, "tag size"),
        ({"box_size": list(BOX), "tags": [{"tag_id": -1}]}, "tag_id"),
        ({"box_size": list(BOX), "tags": [{"tag_id": 0, "colour": "red"}]}, "colour"),
        ({"box_size": list(BOX), "tags": [{"tag_id": 0}], "colour": 1}, "colour"),
        ([1, 2], "JSON object"),
    ],
)
def test_bad_layouts(tmp_path, data, fragment):
    path = write(tmp_path, data)
    with pytest.raises(InputError) as info:
        load_layout(path)
    msg = str(info.value)
    assert msg.startswith(str(path)) and "\n" not in msg and fragment in msg, msg


def test_missing_and_not_json(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_layout(tmp_path / "nope.json")
    with pytest.raises(InputError, match="not valid JSON"):
        load_layout(write(tmp_path, "tags = 0"))
