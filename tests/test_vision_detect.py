"""Tag detection on the real test footage, and the detector's input errors."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from robosuite_push.errors import InputError
from robosuite_push.vision import OPENCV_TO_APRILTAG, CameraIntrinsics, detect_tag, load_camera

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
DATA = SHARED / "data" / "real_straight"
VIDEO = DATA / "pushing_straight.mp4"

needs_data = pytest.mark.skipif(
    not (VIDEO.exists() and (DATA / "camera.json").exists()),
    reason=f"shared test data not found: {DATA}",
)


@pytest.fixture(scope="module")
def camera():
    """The real camera file's intrinsics (a copy of its values when the shared data is absent,
    so the error tests still run)."""
    if (DATA / "camera.json").exists():
        return load_camera(DATA / "camera.json")
    return CameraIntrinsics(640, 480, 615.59, 615.92, 326.10, 242.59, fps=30.0, tag_size_m=0.08)


@pytest.fixture(scope="module")
def real(camera):
    """The real video decoded and detected once for the module: (track, seconds taken)."""
    if not VIDEO.exists():
        pytest.skip(f"shared test data not found: {VIDEO}")
    start = time.perf_counter()
    track = detect_tag(VIDEO, camera)
    return track, time.perf_counter() - start


@pytest.fixture(scope="module")
def short_clip(tmp_path_factory):
    """The real video's first 6 frames re-encoded (mp4v) in a temporary file."""
    if not VIDEO.exists():
        pytest.skip(f"shared test data not found: {VIDEO}")
    path = tmp_path_factory.mktemp("clip") / "short.mp4"
    cap = cv2.VideoCapture(str(VIDEO))
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (640, 480))
    for _ in range(6):
        ok, frame = cap.read()
        assert ok
        writer.write(frame)
    writer.release()
    cap.release()
    return path


def write_video(path: Path, size=(640, 480), n=8, fps=30.0) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, size)
    assert writer.isOpened(), "OpenCV cannot write mp4v here"
    frame = np.zeros((size[1], size[0], 3), np.uint8)
    for _ in range(n):
        writer.write(frame)
    writer.release()
    return path


def assert_input_error(path, camera, *fragments, **kwargs):
    with pytest.raises(InputError) as info:
        detect_tag(path, camera, **kwargs)
    msg = str(info.value)
    assert "\n" not in msg and str(path) in msg, msg
    for fragment in fragments:
        assert fragment in msg, msg
    return msg


# ---------------------------------------------------------------- real footage


@needs_data
def test_tag0_found_in_every_frame(real):
    track, seconds = real
    print(f"\ndetect_tag: {track.n_frames} frames in {seconds:.2f} s = {track.n_frames / seconds:.0f} frames/s")
    assert track.n_frames == 200
    assert track.detected.all()
    assert track.camera_poses.shape == (200, 4, 4)
    assert np.isfinite(track.camera_poses).all()
    np.testing.assert_allclose(track.times, np.arange(200) / 30.0)
    assert track.fps == 30.0 and track.tag_id == 0 and track.tag_size_m == 0.08
    assert track.video_name == "pushing_straight.mp4"
    assert track.video_sha256 == hashlib.sha256(VIDEO.read_bytes()).hexdigest()


@needs_data
def test_agrees_with_reference(real):
    track, _ = real
    ref = np.array(json.loads((DATA / "reference_tag_poses.json").read_text()))[:200]
    rot = track.camera_poses[:, :3, :3] @ OPENCV_TO_APRILTAG
    d_mm = 1000 * np.linalg.norm(track.camera_poses[:, :3, 3] - ref[:, :3, 3], axis=1)
    d_deg = np.degrees(Rotation.from_matrix(np.swapaxes(rot, 1, 2) @ ref[:, :3, :3]).magnitude())
    print(
        f"\nvs reference: translation mean {d_mm.mean():.2f} / median {np.median(d_mm):.2f} / "
        f"max {d_mm.max():.2f} mm; rotation mean {d_deg.mean():.3f} / median "
        f"{np.median(d_deg):.3f} / max {d_deg.max():.3f} deg"
    )
    assert d_mm.mean() <= 2.0
    assert d_deg.mean() <= 0.5
    # Without the 180° convention the rotations would be ~180° apart: the frame is OpenCV's.
    raw = np.degrees(
        Rotation.from_matrix(np.swapaxes(track.camera_poses[:, :3, :3], 1, 2) @ ref[:, :3, :3]).magnitude()
    )
    assert raw.min() > 170


@needs_data
def test_tag_z_points_up_toward_camera(real):
    track, _ = real
    z = track.camera_poses[:, :3, 2]
    t = track.camera_poses[:, :3, 3]
    # The top-face tag's z axis points back toward the camera (out of the face, up from the table).
    assert np.all(np.einsum("ij,ij->i", z, t) < 0)
    np.testing.assert_allclose(np.linalg.det(track.camera_poses[:, :3, :3]), 1.0, atol=1e-9)


@needs_data
def test_reprojection_error_small(real):
    track, _ = real
    err = track.reprojection_error_px
    assert np.isfinite(err).all()
    assert 0 < np.median(err) < 0.5 and err.max() < 1.0


def test_camera_fps_or_video_fps(short_clip, camera):
    track = detect_tag(short_clip, dataclasses.replace(camera, fps=None))
    assert track.fps == pytest.approx(30.0) and track.detected.all()
    with pytest.warns(UserWarning, match="30 frames/s"):
        track = detect_tag(short_clip, dataclasses.replace(camera, fps=15.0))
    assert track.fps == 15.0
    np.testing.assert_allclose(track.times, np.arange(6) / 15.0)


def test_other_tag_ids_ignored(short_clip, camera):
    assert_input_error(short_clip, camera, "tag 586 never detected", tag_id=586)


# ---------------------------------------------------------------- bad input


def test_missing_file(tmp_path, camera):
    assert_input_error(tmp_path / "none.mp4", camera, "file not found")


def test_text_file_named_mp4(tmp_path, camera):
    path = tmp_path / "notes.mp4"
    path.write_text("this is not a video\n")
    assert_input_error(path, camera, "cannot decode video")


def test_truncated_mp4(tmp_path, camera):
    if not VIDEO.exists():
        pytest.skip(f"shared test data not found: {VIDEO}")
    path = tmp_path / "truncated.mp4"
    path.write_bytes(VIDEO.read_bytes()[:10_000])
    assert_input_error(path, camera, "cannot decode video")


def test_tag_never_appears(tmp_path, camera):
    path = write_video(tmp_path / "black.mp4")
    assert_input_error(path, camera, "tag 0 never detected")


def test_wrong_frame_size(tmp_path, camera):
    path = write_video(tmp_path / "small.mp4", size=(320, 240))
    assert_input_error(path, camera, "320x240", "640x480")


def test_zero_frame_video(tmp_path, camera):
    path = write_video(tmp_path / "empty.mp4", n=0)
    assert_input_error(path, camera, "cannot decode video")
