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


# ---------------------------------------------------------------- calibration files of other tools

ROS_CALIBRATION = """image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [615.5, 0.0, 326.1, 0.0, 615.9, 242.6, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.11, -0.21, 0.001, 0.002, 0.03]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [615.5, 0.0, 326.1, 0.0, 0.0, 615.9, 242.6, 0.0, 0.0, 0.0, 1.0, 0.0]
"""

ROS1_MESSAGE = """header:
  seq: 12
  stamp:
    secs: 1
    nsecs: 0
  frame_id: "camera_color_optical_frame"
height: 480
width: 640
distortion_model: "plumb_bob"
D: [0.11, -0.21, 0.001, 0.002, 0.03]
K: [615.5, 0.0, 326.1, 0.0, 615.9, 242.6, 0.0, 0.0, 1.0]
R: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
P: [615.5, 0.0, 326.1, 0.0, 0.0, 615.9, 242.6, 0.0, 0.0, 0.0, 1.0, 0.0]
binning_x: 0
binning_y: 0
---
"""

ROS2_MESSAGE = ROS1_MESSAGE.replace("\nD:", "\nd:").replace("\nK:", "\nk:").replace("\nR:", "\nr:").replace("\nP:", "\np:")


def opencv_file(tmp_path, name, k, dist, size=(640, 480)):
    import cv2

    path = tmp_path / name
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", size[0])
    fs.write("image_height", size[1])
    fs.write("camera_matrix", np.asarray(k, dtype=float))
    fs.write("distortion_coefficients", np.asarray(dist, dtype=float).reshape(1, -1))
    fs.release()
    return path


K_REAL = [[615.5, 0.0, 326.1], [0.0, 615.9, 242.6], [0.0, 0.0, 1.0]]
D_REAL = [0.11, -0.21, 0.001, 0.002, 0.03]


@pytest.mark.parametrize("kind", ["ros-calibration", "ros1-message", "ros2-message", "opencv-yaml", "opencv-xml"])
def test_other_calibration_formats(tmp_path, kind):
    if kind.startswith("ros"):
        text = {"ros-calibration": ROS_CALIBRATION, "ros1-message": ROS1_MESSAGE, "ros2-message": ROS2_MESSAGE}[kind]
        path = write(tmp_path, text, "camera_info.yaml")
    else:
        path = opencv_file(tmp_path, "calib." + ("yml" if kind.endswith("yaml") else "xml"), K_REAL, D_REAL)
    cam = load_camera(path, default_tag_size_m=0.08, default_tag_id=2)
    assert (cam.width, cam.height) == (640, 480)
    np.testing.assert_allclose(cam.matrix, K_REAL)
    np.testing.assert_allclose(cam.distortion, D_REAL)
    assert cam.fps is None and (cam.tag_size_m, cam.tag_id) == (0.08, 2)
    # options override, and without any tag size the file is refused
    cam = load_camera(path, tag_size_m=0.05, tag_id=7, fps=15.0, default_tag_size_m=0.08)
    assert (cam.tag_size_m, cam.tag_id, cam.fps) == (0.05, 7, 15.0)
    assert_error_fn(lambda: load_camera(path), path, "no tag size")


def assert_error_fn(fn, path, *fragments):
    with pytest.raises(InputError) as info:
        fn()
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(str(path)), msg
    for fragment in fragments:
        assert fragment in msg, msg


def test_project_json_keeps_its_own_tag_size(tmp_path):
    """The project's camera JSON must state its tag size; a layout's default does not fill it in."""
    data = {k: v for k, v in VALID.items() if k != "tag_size_m"}
    path = write(tmp_path, data)
    assert_error_fn(lambda: load_camera(path, default_tag_size_m=0.08), path, "missing field 'tag_size_m'")
    assert load_camera(path, tag_size_m=0.06).tag_size_m == 0.06


@pytest.mark.parametrize(
    "k, fragment",
    [
        ([[0.0, 0, 320], [0, 600, 240], [0, 0, 1]], "'fx' must be > 0"),
        ([[600.0, 0, 320], [0, -600, 240], [0, 0, 1]], "'fy' must be > 0"),
        ([[600.0, 2.0, 320], [0, 600, 240], [0, 0, 1]], "skewed"),
        ([[600.0, 0, 320], [0, 600, 240], [0, 0, 2]], "0 0 1"),
    ],
)
def test_bad_calibration_matrix(tmp_path, k, fragment):
    path = opencv_file(tmp_path, "calib.yml", k, np.zeros(5))
    assert_error_fn(lambda: load_camera(path, tag_size_m=0.08), path, fragment)


@pytest.mark.parametrize(
    "text, fragment",
    [
        (ROS_CALIBRATION.replace("plumb_bob", "equidistant"), "'equidistant' not supported"),
        (ROS_CALIBRATION.replace("camera_matrix", "kamera"), "no camera matrix"),
        (ROS_CALIBRATION.replace("image_width: 640\n", ""), "image size"),
        (ROS_CALIBRATION.replace("0.03]", "0.03, 0.1]"), "'distortion'"),
        (ROS_CALIBRATION.replace("data: [615.5, 0.0, 326.1,", "data: [615.5, 0.0,"), "3x3"),
        ("key: [1, 2\nother: {", "not a camera file"),
        ("", "empty file"),
    ],
)
def test_bad_ros_files(tmp_path, text, fragment):
    path = write(tmp_path, text, "camera_info.yaml")
    assert_error_fn(lambda: load_camera(path, tag_size_m=0.08), path, fragment)


def test_empty_json_is_not_json(tmp_path):
    path = write(tmp_path, "", "cam.json")
    assert_error_fn(lambda: load_camera(path), path, "not valid JSON")
