"""Loading the project's camera JSON file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from robosuite_push.errors import InputError
from robosuite_push.vision import CameraIntrinsics, load_camera

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
REAL_CAMERA = SHARED / "data" / "real_straight" / "camera.json"

VALID = {
    "image_width": 640,
    "image_height": 480,
    "fx": 615.587890625,
    "fy": 615.9234619140625,
    "cx": 326.09588623046875,
    "cy": 242.5946044921875,
    "distortion": [0.0, 0.0, 0.0, 0.0, 0.0],
    "fps": 30.0,
    "tag_family": "tag36h11",
    "tag_size_m": 0.08,
    "tag_id": 0,
}


def write(tmp_path: Path, data, name: str = "cam.json") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def assert_error(path: Path, *fragments: str) -> None:
    with pytest.raises(InputError) as info:
        load_camera(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(str(path)), msg
    for fragment in fragments:
        assert fragment in msg, msg


def test_valid_file_loads(tmp_path):
    cam = load_camera(write(tmp_path, VALID))
    assert (cam.width, cam.height) == (640, 480)
    assert cam.fx == VALID["fx"] and cam.cy == VALID["cy"]
    assert cam.fps == 30.0 and cam.tag_family == "tag36h11"
    assert cam.tag_size_m == 0.08 and cam.tag_id == 0
    np.testing.assert_array_equal(cam.distortion, np.zeros(5))
    np.testing.assert_allclose(
        cam.matrix, [[VALID["fx"], 0, VALID["cx"]], [0, VALID["fy"], VALID["cy"]], [0, 0, 1]]
    )


@pytest.mark.skipif(not REAL_CAMERA.exists(), reason=f"shared test data not found: {REAL_CAMERA}")
def test_real_camera_file_loads():
    cam = load_camera(REAL_CAMERA)
    assert cam.width == 640 and cam.height == 480 and cam.tag_size_m == 0.08


def test_optional_fields_default(tmp_path):
    data = {k: v for k, v in VALID.items() if k not in ("distortion", "fps", "tag_family", "tag_id")}
    cam = load_camera(write(tmp_path, data))
    assert cam.fps is None and cam.tag_family == "tag36h11" and cam.tag_id == 0
    np.testing.assert_array_equal(cam.distortion, np.zeros(5))


def test_to_dict_round_trip(tmp_path):
    cam = load_camera(write(tmp_path, VALID))
    d = cam.to_dict()
    json.dumps(d)  # plain types
    assert d == VALID
    assert CameraIntrinsics.from_dict(d) == cam
    no_fps = CameraIntrinsics.from_dict({**VALID, "fps": None})
    assert "fps" not in no_fps.to_dict()


@pytest.mark.parametrize(
    "field", ["fx", "fy", "cx", "cy", "image_width", "image_height", "tag_size_m"]
)
def test_missing_field(tmp_path, field):
    data = {k: v for k, v in VALID.items() if k != field}
    assert_error(write(tmp_path, data), f"missing field '{field}'")


@pytest.mark.parametrize("field", ["fx", "fy", "tag_size_m"])
@pytest.mark.parametrize("value", [0, -1.5])
def test_non_positive(tmp_path, field, value):
    assert_error(write(tmp_path, {**VALID, field: value}), f"'{field}'", "> 0")


@pytest.mark.parametrize(
    "change, fragment",
    [
        ({"fx": "615"}, "'fx'"),
        ({"cx": True}, "'cx'"),
        ({"image_width": 640.5}, "'image_width'"),
        ({"image_height": -480}, "'image_height'"),
        ({"distortion": [0.1, 0.0, 0.0]}, "'distortion'"),
        ({"distortion": [0.1, "a", 0.0, 0.0]}, "'distortion'"),
        ({"distortion": 0.0}, "'distortion'"),
        ({"fps": 0}, "'fps'"),
        ({"tag_family": "tag25h9"}, "tag25h9"),
        ({"tag_id": -1}, "'tag_id'"),
        ({"tag_id": 1.5}, "'tag_id'"),
    ],
)
def test_invalid_values(tmp_path, change, fragment):
    assert_error(write(tmp_path, {**VALID, **change}), fragment)


@pytest.mark.parametrize("n", [4, 8, 12, 14])
def test_distortion_lengths(tmp_path, n):
    cam = load_camera(write(tmp_path, {**VALID, "distortion": [0.01] * n}))
    assert cam.distortion.shape == (n,)
    assert not cam.distortion.flags.writeable


def test_not_json(tmp_path):
    assert_error(write(tmp_path, "fx = 615\n"), "not valid JSON")


def test_not_an_object(tmp_path):
    assert_error(write(tmp_path, [1, 2, 3]), "JSON object")


def test_binary_file(tmp_path):
    path = tmp_path / "cam.json"
    path.write_bytes(b"\xff\xfe\x00\x81 binary")
    assert_error(path, "not a JSON file")


def test_missing_file(tmp_path):
    assert_error(tmp_path / "nope.json", "file not found")


def test_directory(tmp_path):
    assert_error(tmp_path, "not a file")


def test_constructor_validates():
    with pytest.raises(InputError, match="'fx'"):
        CameraIntrinsics(640, 480, -1.0, 600.0, 320.0, 240.0, tag_size_m=0.08)
    cam = CameraIntrinsics(640, 480, 600, 600, 320, 240, tag_size_m=0.08)
    assert isinstance(cam.fx, float) and cam.distortion.shape == (5,)
    assert hash(cam) == hash(CameraIntrinsics(640, 480, 600.0, 600.0, 320.0, 240.0, tag_size_m=0.08))
