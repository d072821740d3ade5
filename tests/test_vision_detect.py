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
from robosuite_push.vision import (
    OPENCV_TO_APRILTAG,
    BoxLayout,
    CameraIntrinsics,
    MultiTagTracker,
    TagTracker,
    detect_tag,
    detect_tags,
    load_camera,
    load_layout,
    tag_pose_candidates,
)

ROOT = Path(__file__).resolve().parents[1]
REAL_LAYOUT = ROOT / "demos" / "scenes" / "real_straight_layout.json"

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
    assert d_mm.mean() <= 1.5
    assert d_deg.mean() <= 0.3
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
    assert 0 < np.median(err) < 0.2 and err.max() < 0.5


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


def test_empty_file(tmp_path, camera):
    path = tmp_path / "empty.mp4"
    path.write_bytes(b"")
    assert_input_error(path, camera, "empty file")


# ---------------------------------------------------------------- every tag of the box


@pytest.fixture(scope="module")
def real_frames():
    if not VIDEO.exists():
        pytest.skip(f"shared test data not found: {VIDEO}")
    cap = cv2.VideoCapture(str(VIDEO))
    frames = []
    ok, frame = cap.read()
    while ok:
        frames.append(cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY))
        ok, frame = cap.read()
    cap.release()
    return frames


@needs_data
def test_every_tag_of_the_box_tracked(camera):
    """With the box's layout, the side tag is tracked too — in more frames than OpenCV's ArUco
    detector finds it on its own (134 of 200) — and nothing else is reported."""
    layout = load_layout(REAL_LAYOUT)
    det = detect_tags(VIDEO, camera, layout)
    counts = det.counts()
    print(f"\ntags found: {counts}; how: {det.stats}")
    assert det.tag_ids == (0, 2) and counts[0] == 200 and counts[2] >= 150
    assert det.code_errors[det.detected].max() <= 3
    # mostly tracked, rarely searched for
    assert det.stats["track"] >= 0.95 * sum(counts.values()) and det.stats["frame_searches"] <= 3
    # the side tag's corners are those OpenCV finds where it finds them
    aruco = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11))
    cap = cv2.VideoCapture(str(VIDEO))
    diffs = []
    for i in range(0, 200, 10):
        cap.set(cv2.CAP_PROP_POS_FRAMES, i)
        _, frame = cap.read()
        corners, ids, _ = aruco.detectMarkers(cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY))
        if ids is not None and 2 in ids.ravel():
            c = corners[list(ids.ravel()).index(2)].reshape(4, 2)
            diffs.append(np.abs(c - det.corners[i, 1]).max())
    cap.release()
    assert diffs and max(diffs) < 2.0


@needs_data
def test_tags_of_no_configured_box_ignored(camera, real_frames):
    """Only the layout's ids are reported (the side tag 2 is in view but not in this layout), and a
    second copy of the box's tag pasted into the background does not pull the track away."""
    tracker = MultiTagTracker([0], camera, BoxLayout.single(0, 0.08, (0.25, 0.16, 0.14)))
    first = tracker.find_all(real_frames[0])
    assert set(first) == {0}
    quad = first[0].corners
    x0, y0 = np.floor(quad.min(axis=0)).astype(int) - 12
    x1, y1 = np.ceil(quad.max(axis=0)).astype(int) + 12
    centres = []
    for g in real_frames[1:40]:
        img = g.copy()
        img[20 : 20 + y1 - y0, 400 : 400 + x1 - x0] = real_frames[0][y0:y1, x0:x1]  # a decoy tag 0
        hits = tracker.find_all(img)
        assert set(hits) <= {0}
        centres.append(hits[0].corners.mean(axis=0))
    assert np.all(np.array(centres)[:, 1] > 200)  # still the box's tag (lower half), not the decoy


def _interleaved_fps(frames, runs):
    best = {}
    for _ in range(3):
        for name, fn in runs.items():
            t = time.perf_counter()
            fn()
            best[name] = max(best.get(name, 0.0), len(frames) / (time.perf_counter() - t))
    return best


@needs_data
def test_faster_than_pupil_apriltags(camera, real_frames):
    """Per-frame detection (both tags of the box, with poses) at least as fast as the AprilTag 3 C
    library through pupil-apriltags on the same frames (a benchmark-only extra; skipped without it)."""
    pupil = pytest.importorskip("pupil_apriltags")
    frames = real_frames[:100]
    layout = load_layout(REAL_LAYOUT)
    peer = pupil.Detector(families="tag36h11", nthreads=1)
    params = (camera.fx, camera.fy, camera.cx, camera.cy)

    def ours():
        tracker = MultiTagTracker(layout.tag_ids, camera, layout)
        for g in frames:
            for t, hit in tracker.find_all(g).items():
                tag_pose_candidates(hit.corners, 0.08, camera.matrix)

    def theirs():
        for g in frames:
            peer.detect(g, estimate_tag_pose=True, camera_params=params, tag_size=0.08)

    ours()  # numba kernels loaded
    fps = _interleaved_fps(frames, {"ours": ours, "pupil": theirs})
    print(f"\nframes/s: ours {fps['ours']:.0f}, pupil-apriltags {fps['pupil']:.0f}")
    assert fps["ours"] >= 1.0 * fps["pupil"]


@needs_data
def test_image_sequence_clip(tmp_path, camera, real_frames):
    """A folder of frames is a clip too; it has no frame rate of its own."""
    folder = tmp_path / "frames"
    folder.mkdir()
    for i in range(12):
        cv2.imwrite(str(folder / f"frame_{i}.png"), real_frames[i])
    (folder / "notes.txt").write_text("not a frame")
    track = detect_tag(folder, camera)
    assert track.n_frames == 12 and track.detected.all() and track.fps == 30.0
    assert_input_error(folder, dataclasses.replace(camera, fps=None), "no frame rate")
    empty = tmp_path / "none"
    empty.mkdir()
    assert_input_error(empty, camera, "without image frames")


def test_tracker_api_kept(short_clip):
    """``TagTracker(tag_id).find(gray)``: corners (4, 2) or None."""
    cap = cv2.VideoCapture(str(short_clip))
    _, frame = cap.read()
    cap.release()
    gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    quad = TagTracker(0).find(gray)
    assert quad.shape == (4, 2)
    assert TagTracker(586).find(gray) is None
    assert TagTracker(0).find(np.zeros_like(gray)) is None


def test_lens_distortion_is_removed(tmp_path):
    """The shipped synthetic clip seen through a lens with strong barrel distortion: with the
    distortion in the camera file the tag poses are those of the undistorted clip; without it,
    they are not."""
    from robosuite_push.vision.corners import Undistorter

    video = ROOT / "demos" / "default.mp4"
    base = load_camera(ROOT / "demos" / "default_camera.json")
    dist = np.array([-0.28, 0.09, 0.0005, -0.0008, 0.0])
    lens = Undistorter(base.matrix, dist, base.image_size)
    h, w = base.height, base.width
    grid = np.stack(np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64)), axis=-1)
    src = lens.undistort(grid.reshape(-1, 2)).reshape(h, w, 2).astype(np.float32)  # raw pixel -> ideal pixel
    cap = cv2.VideoCapture(str(video))
    clean, warped = tmp_path / "clean.mp4", tmp_path / "warped.mp4"
    writers = [cv2.VideoWriter(str(p), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (w, h)) for p in (clean, warped)]
    for i in range(60):
        _, frame = cap.read()
        if i % 2:
            continue
        writers[0].write(frame)
        writers[1].write(cv2.remap(frame, src[..., 0], src[..., 1], cv2.INTER_LINEAR, borderValue=(128, 128, 128)))
    for wr in writers:
        wr.release()
    cap.release()
    ref = detect_tag(clean, base)
    good = detect_tag(warped, dataclasses.replace(base, distortion=dist))
    bad = detect_tag(warped, base)
    d_good = 1000 * np.linalg.norm(good.camera_poses[:, :3, 3] - ref.camera_poses[:, :3, 3], axis=1)
    d_bad = 1000 * np.linalg.norm(bad.camera_poses[:, :3, 3] - ref.camera_poses[:, :3, 3], axis=1)
    print(f"\nwith the lens model {d_good.mean():.2f} mm, without {d_bad.mean():.2f} mm from the undistorted clip")
    assert good.detected.all() and d_good.mean() < 0.5 and d_bad.mean() > 5 * d_good.mean()


def test_top_tag_partly_hidden(tmp_path):
    """The shipped synthetic clip with a bar across part of the top tag for a stretch (a finger, the
    pole): the box pose stays within a millimetre of the truth there (the half-seen tag is dropped
    or fitted on its visible edges; the side tag carries the pose)."""
    from robosuite_push.demo.io import read_demo
    from robosuite_push.demo.synthetic import NOMINAL_SCENE, TAG_PLATE_THICKNESS
    from robosuite_push.vision import extract_box_trajectory

    demo = read_demo(ROOT / "demos" / "default.hdf5")
    truth = demo.datasets["truth/camera_box_poses"]
    corners = demo.datasets["tags/corners_px"]
    camera = load_camera(ROOT / "demos" / "default_camera.json")
    layout = BoxLayout.from_scene(NOMINAL_SCENE, tag_thickness_m=TAG_PLATE_THICKNESS)
    n, covered = 90, range(30, 60)
    clip = tmp_path / "covered.mp4"
    cap = cv2.VideoCapture(str(ROOT / "demos" / "default.mp4"))
    writer = cv2.VideoWriter(str(clip), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (camera.width, camera.height))
    for i in range(n):
        _, frame = cap.read()
        if i in covered:  # a bar over the right 40 % of tag 0 (its corners 1 and 2 hidden)
            q = corners[i, 0]
            a, b = 0.6 * q[0] + 0.4 * q[1], 0.6 * q[3] + 0.4 * q[2]
            poly = np.array([a, q[1] + (q[1] - q[0]) * 0.3, q[2] + (q[2] - q[3]) * 0.3, b]).round().astype(np.int32)
            cv2.fillConvexPoly(frame, poly, (200, 190, 180))
        writer.write(frame)
    writer.release()
    cap.release()
    det = detect_tags(clip, camera, layout)
    traj = extract_box_trajectory(det)
    err = 1000 * np.linalg.norm(traj.camera_poses[:, :3, 3] - truth[:n, :3, 3], axis=1)
    used0 = traj.measurements.used[list(covered), 0]
    print(f"\ntop tag used in {used0.sum()} of {len(covered)} covered frames; error there {err[30:60].mean():.3f} mm "
          f"(max {err[30:60].max():.3f}), elsewhere {np.r_[err[:30], err[60:]].mean():.3f} mm")
    assert det.detected[:, 1].all()
    assert err[30:60].mean() < 1.0 and err.mean() < 1.0
