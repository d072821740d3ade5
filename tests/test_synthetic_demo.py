"""The synthetic demo: a short clip rendered from PushBox (real robosuite, no mocks) goes through
the video → demo stage, and the extracted motion is checked against the simulation's truth."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from robosuite_push.demo.io import read_demo
from robosuite_push.config import TagPlacement
from robosuite_push.demo.synthetic import (
    HIDDEN_SCENE,
    NOMINAL_SCENE,
    CameraSetup,
    PushProfile,
    SyntheticConfig,
    camera_intrinsics,
    force_profile,
    interpolate_qpos,
    look_at_quat,
    make_synthetic_demo,
    motion_errors,
    relative_truth,
    tag_visible_fraction,
)
from robosuite_push.errors import InputError
from robosuite_push.vision import detect_tag, interpolate_gaps, load_camera, relative_box_motion, tag_to_box_transform
from robosuite_push.vision.report import plot_trajectory, write_preview

#: A 1 s clip (30 frames): 0.1 s of rest, then a quick push, the peak force given (no calibration).
SHORT = SyntheticConfig(
    profile=PushProfile(rest_s=0.1, ramp_up_s=0.3, cruise_s=0.3, ramp_down_s=0.3, distance_m=0.1, f_peak=30.0),
    n_frames=30,
    seed=3,
)


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    """The short clip made once: (result, demo read back from its file)."""
    out = tmp_path_factory.mktemp("synthetic") / "short.hdf5"
    result = make_synthetic_demo(out, SHORT, visibility_every=1)
    return result, read_demo(out)


def test_files_beside_the_demo(clip):
    result, demo = clip
    paths = result.paths
    assert paths["video"].name == "short.mp4" and paths["camera"].name == "short_camera.json"
    cap = cv2.VideoCapture(str(paths["video"]))
    try:
        assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == SHORT.n_frames
        assert (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))) == (640, 480)
        assert cap.get(cv2.CAP_PROP_FPS) == pytest.approx(30.0)
    finally:
        cap.release()
    assert b"mp4v" in paths["video"].read_bytes()  # the MP4 sample entry: MPEG-4 part 2
    cam = json.loads(paths["camera"].read_text())
    fy = 240.0 / math.tan(math.radians(SHORT.camera.fovy_deg) / 2)
    assert cam["fy"] == pytest.approx(fy) and cam["fx"] == pytest.approx(fy)
    assert (cam["cx"], cam["cy"]) == (319.5, 239.5)
    assert cam["distortion"] == [0.0] * 5 and cam["fps"] == 30.0
    assert (cam["tag_family"], cam["tag_size_m"], cam["tag_id"]) == ("tag36h11", 0.08, 0)
    load_camera(paths["camera"])  # the project's own reader accepts it


def test_truth_and_hidden_dynamics_in_the_demo(clip):
    result, demo = clip
    truth, times = demo.datasets["truth/box_poses"], demo.datasets["truth/times"]
    assert truth.shape == (SHORT.n_frames, 7) and times.shape == (SHORT.n_frames,)
    np.testing.assert_allclose(times, np.arange(SHORT.n_frames) / 30.0)
    np.testing.assert_allclose(truth, result.truth_poses)
    syn = demo.attrs["synthetic"]
    assert syn["seed"] == SHORT.seed
    assert syn["hidden_box_mass_kg"] == pytest.approx(0.62)
    assert syn["hidden_box_friction"][0] == pytest.approx(0.42)
    assert syn["hidden_table_friction"][0] == pytest.approx(0.45)
    assert syn["push"]["f_peak_used_n"] == pytest.approx(30.0)
    assert len(syn["camera"]["pos"]) == 3 and len(syn["camera"]["quat_wxyz"]) == 4
    # The demo declares the nominal scene, not the hidden one.
    assert demo.env_info["scene"]["box_mass"] == pytest.approx(0.5)
    assert demo.env_info["scene"]["box_friction"][0] == pytest.approx(0.5)
    # The box rests at the first frame: the first frames (rest_s) show it where it started.
    np.testing.assert_allclose(truth[0], syn["push"]["start_pose"], atol=5e-4)  # settled 0.2 mm into the table
    assert np.linalg.norm(truth[3, :3] - truth[0, :3]) < 1e-4


def test_the_box_moves_and_turns_a_little(clip):
    result, _ = clip
    motion = relative_truth(result.truth_poses)
    assert np.linalg.norm(motion[-1, :2, 3]) > 0.03  # metres: enough motion to measure
    yaw = abs(math.degrees(math.atan2(motion[-1, 1, 0], motion[-1, 0, 0])))
    assert yaw < 5.0


def test_extraction_matches_truth(clip):
    """The vision functions on the rendered video recover the true motion relative to frame 0."""
    result, _ = clip
    camera = load_camera(result.paths["camera"])
    track = detect_tag(result.paths["video"], camera)
    assert track.n_detected == SHORT.n_frames
    motions = relative_box_motion(interpolate_gaps(track), tag_to_box_transform(np.asarray(SHORT.nominal_scene.box_size)))
    position, yaw = motion_errors(motions, relative_truth(result.truth_poses))
    assert position.mean() <= 1.0e-3, f"mean position error {1000 * position.mean():.3f} mm"
    assert np.degrees(yaw.mean()) <= 0.2, f"mean yaw error {np.degrees(yaw.mean()):.3f} deg"
    # the demo's own extraction: every tag fused, smoothed, relative to the resting start
    e = result.frame_errors
    print(f"\nsynthetic 640x480 ({result.trajectory.mode}): motion {e['mean_position_error_mm']:.3f} mm "
          f"{e['mean_yaw_error_deg']:.3f} deg; camera frame {e['camera_mean_position_error_mm']:.3f} mm "
          f"{e['camera_mean_rotation_error_deg']:.3f} deg")
    assert e["mean_position_error_mm"] <= 1.0 and e["mean_yaw_error_deg"] <= 0.2
    assert e["camera_mean_position_error_mm"] <= 1.0 and e["camera_mean_rotation_error_deg"] <= 0.2
    assert result.trajectory.detections.counts() == {0: SHORT.n_frames, 1: SHORT.n_frames}


def test_placed_targets_match_placed_truth(clip):
    """The demo's 20 Hz targets (resampled, placed on the table) against the truth placed alike."""
    result, demo = clip
    assert len(demo.target_poses) == 20
    assert result.target_errors["mean_position_error_mm"] <= 1.0
    assert result.target_errors["mean_yaw_error_deg"] <= 0.2


def test_tag_never_hidden(clip):
    _, demo = clip
    syn = demo.attrs["synthetic"]
    assert syn["tag_visibility_checked_frames"] == SHORT.n_frames
    assert syn["tag_visible_fraction_min"] >= 0.99


def test_refuses_to_overwrite(clip):
    result, _ = clip
    with pytest.raises(InputError, match="exists"):
        make_synthetic_demo(result.paths["demo"], SHORT)


# --------------------------------------------------------------------------- pure functions


def test_look_at_quat_points_the_camera():
    pos, target = np.array([0.4, 0.1, 1.5]), np.array([-0.15, 0.0, 0.92])
    rot = Rotation.from_quat(np.roll(look_at_quat(pos, target), -1)).as_matrix()
    forward = (target - pos) / np.linalg.norm(target - pos)
    np.testing.assert_allclose(-rot[:, 2], forward, atol=1e-12)  # MuJoCo cameras look along −z
    assert abs(rot[2, 0]) < 1e-12 and rot[2, 1] > 0  # image x horizontal, image up is up


def test_camera_intrinsics_from_fovy():
    cam = camera_intrinsics(CameraSetup(fovy_deg=60.0, width=640, height=480), tag_size_m=0.05, tag_id=2)
    assert cam.fy == pytest.approx(240.0 / math.tan(math.radians(30.0)))
    assert cam.fx == cam.fy and (cam.cx, cam.cy) == (319.5, 239.5)
    assert (cam.tag_size_m, cam.tag_id, cam.fps) == (0.05, 2, 30.0)


def test_interpolate_qpos_linear_and_slerp():
    times = np.array([0.0, 0.05])
    q0, q1 = np.array([1.0, 0.0, 0.0, 0.0]), np.roll(Rotation.from_euler("z", 0.2).as_quat(), 1)
    qpos = np.array([[0.0, 0.0, 0.0, *q0, 1.0], [0.3, 0.0, 0.0, *q1, 2.0]])
    out = interpolate_qpos(times, qpos, np.array([0.0, 0.025, 0.05]), [3])
    np.testing.assert_allclose(out[1, [0, 7]], [0.15, 1.5])
    np.testing.assert_allclose(out[1, 3:7], np.roll(Rotation.from_euler("z", 0.1).as_quat(), 1), atol=1e-12)
    np.testing.assert_allclose(out[[0, 2]], qpos, atol=1e-12)
    with pytest.raises(ValueError):
        interpolate_qpos(times, qpos, np.array([0.06]), [3])


def test_force_profile_rests_ramps_cruises_and_stops():
    p = PushProfile(rest_s=0.3, ramp_up_s=1.0, cruise_s=2.0, ramp_down_s=1.0, tremor=0.0)
    t = np.array([0.0, 0.3, 0.8, 1.3, 2.0, 3.3, 3.8, 4.3, 5.0])
    f = force_profile(t, p, 10.0)
    np.testing.assert_allclose(f, [0, 0, 5, 10, 10, 10, 5, 0, 0], atol=1e-12)
    wobbly = force_profile(np.linspace(0, 5, 101), replace(p, tremor=0.05), 10.0,
                           {"freq_hz": [0.5, 0.8, 1.2], "amplitude": [0.6, 0.3, 0.1], "phase_rad": [0, 1, 2]})
    assert wobbly.min() >= 0.0 and wobbly.max() <= 10.0 * 1.05 + 1e-9


def test_tag_visible_fraction_counts_hidden_pixels():
    seg = np.zeros((100, 100, 2), dtype=np.int32)
    seg[..., 0] = 5  # mjOBJ_GEOM
    seg[20:60, 20:60, 1] = 7
    square = np.array([[25.0, 25.0], [55.0, 25.0], [55.0, 55.0], [25.0, 55.0]])
    assert tag_visible_fraction(seg, 7, square) == pytest.approx(1.0, abs=0.05)
    seg[20:40, 20:60, 1] = 3  # something else covers the top half
    assert tag_visible_fraction(seg, 7, square) == pytest.approx(0.5, abs=0.05)
    assert tag_visible_fraction(seg, 7, square + 70.0) < 0.2  # mostly outside the image


# --------------------------------------------------------------------------- the top tag hidden

#: Tags on the top and on two sides, a camera that sees both sides, the top tag hidden for 18 of 45
#: frames, blur and noise on every frame.
SIDE_TAGS = (TagPlacement(0, "+z", 0.08), TagPlacement(1, "-y", 0.07), TagPlacement(2, "+x", 0.07))
HIDDEN_TOP = SyntheticConfig(
    hidden_scene=replace(HIDDEN_SCENE, tags=SIDE_TAGS),
    nominal_scene=replace(NOMINAL_SCENE, tags=SIDE_TAGS),
    profile=PushProfile(rest_s=0.2, ramp_up_s=0.4, cruise_s=0.4, ramp_down_s=0.4, distance_m=0.12, f_peak=30.0,
                        contact_offset_m=0.004),
    camera=CameraSetup(azimuth_deg=35.0, elevation_deg=45.0),
    n_frames=45,
    seed=3,
    occlusions=((0, 15, 32),),
    blur_sigma_px=0.8,
    noise_std=3.0,
)


@pytest.fixture(scope="module")
def hidden_top(tmp_path_factory):
    out = tmp_path_factory.mktemp("hidden_top") / "hidden.hdf5"
    return make_synthetic_demo(out, HIDDEN_TOP, visibility_every=3)


def test_top_tag_hidden_only_side_tags(hidden_top):
    """While the top tag is covered, the side tags alone carry the box pose, within the budget."""
    traj = hidden_top.trajectory
    det = traj.detections
    assert det.tag_ids == (0, 1, 2)
    assert not det.detected[15:33, 0].any() and det.detected[:15, 0].all() and det.detected[33:, 0].all()
    assert det.detected[15:33, 1:].any(axis=1).all()
    e = hidden_top.frame_errors
    print(f"\nhidden top tag, blur 0.8 px, noise 3: motion {e['mean_position_error_mm']:.3f} mm "
          f"{e['mean_yaw_error_deg']:.3f} deg; camera frame {e['camera_mean_position_error_mm']:.3f} mm "
          f"{e['camera_mean_rotation_error_deg']:.3f} deg; tags per frame {det.counts()}")
    assert e["camera_mean_position_error_mm"] <= 1.0 and e["camera_mean_rotation_error_deg"] <= 0.2
    assert e["mean_position_error_mm"] <= 1.0 and e["mean_yaw_error_deg"] <= 0.2
    # the hidden stretch alone
    from robosuite_push.demo.synthetic import camera_box_poses, camera_pose, camera_to_world_opencv

    truth = camera_box_poses(hidden_top.truth_poses, camera_to_world_opencv(*camera_pose(HIDDEN_TOP)))
    err = 1000 * np.linalg.norm(traj.camera_poses[15:33, :3, 3] - truth[15:33, :3, 3], axis=1)
    assert err.mean() <= 1.0 and err.max() <= 2.5
    assert len(hidden_top.demo.target_poses) == 30 and hidden_top.target_errors["mean_position_error_mm"] <= 1.0


def test_preview_and_plot_by_eye(hidden_top, tmp_path):
    """The annotated video has every frame, drawn over where the tags and the box are; the plot is a PNG."""
    video = hidden_top.paths["video"]
    out = tmp_path / "preview.mp4"
    assert write_preview(video, hidden_top.trajectory, out) == HIDDEN_TOP.n_frames
    raw, ann = cv2.VideoCapture(str(video)), cv2.VideoCapture(str(out))
    try:
        assert int(ann.get(cv2.CAP_PROP_FRAME_COUNT)) == HIDDEN_TOP.n_frames
        for _ in range(20):
            _, a = raw.read()
            _, b = ann.read()
    finally:
        raw.release()
        ann.release()
    diff = np.abs(a.astype(int) - b.astype(int)).sum(axis=2) > 60
    det = hidden_top.trajectory.detections
    for k in (1, 2):  # outlines drawn along the visible tags' edges in frame 19
        quad = det.corners[19, k]
        mid = 0.5 * (quad + np.roll(quad, -1, axis=0))
        for p in mid.round().astype(int):
            assert diff[p[1] - 2 : p[1] + 3, p[0] - 2 : p[0] + 3].any()
    assert diff[:60, :240].mean() > 0.2  # the quality panel
    png = tmp_path / "plot.png"
    plot_trajectory(hidden_top.trajectory, png)
    img = cv2.imread(str(png))
    assert img is not None and img.shape[0] > 600 and img.std() > 10
