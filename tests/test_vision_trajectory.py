"""Trajectory maths: gap filling, box motion relative to frame 0, resampling, pose conversions."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from robosuite_push.errors import InputError
from robosuite_push.vision import (
    TagTrack,
    detect_tag,
    estimate_table_normal,
    interpolate_gaps,
    invert_transforms,
    load_camera,
    matrices_to_poses,
    missing_frame_ranges,
    poses_to_matrices,
    relative_box_motion,
    resample,
    tag_to_box_transform,
)

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
DATA = SHARED / "data" / "real_straight"

BOX = np.array([0.30, 0.20, 0.16])  # any box; the real one's estimate is in the scene config
FPS = 30.0


def rigid(rot: np.ndarray, trans) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = rot
    out[:3, 3] = trans
    return out


def scene(n=200, speed=(0.08, 0.01), yaw_rate=0.03, yaw0=0.4):
    """A box sliding at constant velocity and turning at a constant rate on a table seen by a
    tilted camera. Returns (times, tag poses in the camera frame (n,4,4), true M_i (n,4,4),
    table normal in the camera frame)."""
    t = np.arange(n) / FPS
    # Camera looking down at the table at about 50° from the vertical, slightly rolled.
    r_cw = Rotation.from_euler("xyz", [-130.0, 3.0, 5.0], degrees=True).as_matrix()
    t_cw = rigid(r_cw, [0.05, 0.12, 0.75])
    yaw = yaw0 + yaw_rate * t
    box_w = np.stack(
        [
            rigid(Rotation.from_euler("z", y).as_matrix(), [0.1 + speed[0] * ti, -0.05 + speed[1] * ti, BOX[2] / 2])
            for y, ti in zip(yaw, t)
        ]
    )
    tag_c = t_cw @ box_w @ invert_transforms(tag_to_box_transform(BOX))
    truth = invert_transforms(box_w[0]) @ box_w
    return t, tag_c, truth, r_cw[:, 2]


def make_track(poses, detected, name="clip.mp4") -> TagTrack:
    poses = np.array(poses)
    poses[~detected] = np.nan
    n = len(detected)
    err = np.where(detected, 0.1, np.nan)
    return TagTrack(poses, detected, err, np.arange(n) / FPS, FPS, name, "0" * 64, 0, 0.08)


def yaw_of(m: np.ndarray) -> np.ndarray:
    return np.arctan2(m[..., 1, 0], m[..., 0, 0])


# ---------------------------------------------------------------- conversions


def test_quaternion_order_is_wxyz():
    m = rigid(Rotation.from_euler("z", 90, degrees=True).as_matrix(), [1.0, 2.0, 3.0])
    pose = matrices_to_poses(m)
    np.testing.assert_allclose(pose, [1, 2, 3, np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=1e-12)
    np.testing.assert_allclose(poses_to_matrices(pose), m, atol=1e-12)


def test_pose_round_trip_and_continuity():
    rng = np.random.default_rng(0)
    rots = Rotation.from_rotvec(np.linspace(0, 1, 50)[:, None] * [0.0, 0.0, 1.5 * np.pi])  # > 180°
    m = np.stack([rigid(r, rng.normal(size=3)) for r in rots.as_matrix()])
    poses = matrices_to_poses(m)
    assert poses.shape == (50, 7) and poses[0, 3] >= 0
    assert np.all(np.einsum("ij,ij->i", poses[1:, 3:], poses[:-1, 3:]) > 0)  # no sign flips
    np.testing.assert_allclose(poses_to_matrices(poses), m, atol=1e-12)


# ---------------------------------------------------------------- box motion


def test_tag_to_box_transform():
    t = tag_to_box_transform([0.3, 0.2, 0.16])
    np.testing.assert_allclose(t, rigid(np.eye(3), [0, 0, -0.08]))
    for bad in ([0.3, 0.2], [0.3, -0.2, 0.1], [0.3, np.nan, 0.1]):
        with pytest.raises(InputError, match="box_size"):
            tag_to_box_transform(bad)


@pytest.mark.parametrize("planar", [True, False])
def test_relative_motion_recovers_known_motion(planar):
    _, tag_c, truth, normal = scene()
    m = relative_box_motion(tag_c, tag_to_box_transform(BOX), planar=planar)
    np.testing.assert_allclose(m, truth, atol=1e-9)
    np.testing.assert_allclose(m[0], np.eye(4), atol=1e-12)
    np.testing.assert_allclose(estimate_table_normal(tag_c), normal, atol=1e-12)


def test_planar_motion_uses_the_normal_of_all_frames():
    """Frame 0 tilted by 0.5° and every frame noisy by ~0.3°: the planar motion stays accurate,
    while the plain B_0^-1 B_i puts millimetres of fake height change into the target."""
    rng = np.random.default_rng(1)
    _, tag_c, truth, _ = scene()
    noisy = tag_c.copy()
    tilt = Rotation.from_rotvec(rng.normal(scale=np.radians(0.3) / np.sqrt(2), size=(len(tag_c), 3)) * [1, 1, 0])
    noisy[:, :3, :3] = tag_c[:, :3, :3] @ tilt.as_matrix()
    noisy[0, :3, :3] = tag_c[0, :3, :3] @ Rotation.from_euler("y", 0.5, degrees=True).as_matrix()
    to_box = tag_to_box_transform(BOX)

    planar = relative_box_motion(noisy, to_box, planar=True)
    xy_err = np.linalg.norm(planar[:, :2, 3] - truth[:, :2, 3], axis=1)
    assert xy_err.max() < 0.1e-3  # the tilts do not reach the centre through the lever arm
    assert np.all(planar[:, 2, 3] == 0) and np.allclose(planar[:, 2, :3], [0, 0, 1])
    assert np.degrees(np.abs(yaw_of(planar) - yaw_of(truth))).max() < 0.1
    np.testing.assert_allclose(planar[0], np.eye(4), atol=1e-12)

    full = relative_box_motion(noisy, to_box, planar=False)
    print(f"\nplanar xy error max {xy_err.max()*1e6:.1f} um, full z drift {full[-1, 2, 3]*1e3:.2f} mm")
    assert abs(full[-1, 2, 3]) > 3e-3  # 0.5° over the ~0.53 m slide


def test_relative_motion_rejects_nan():
    _, tag_c, _, _ = scene(n=10)
    tag_c[3] = np.nan
    with pytest.raises(InputError, match="interpolate_gaps"):
        relative_box_motion(tag_c, np.eye(4))


# ---------------------------------------------------------------- gaps


def test_interpolation_fills_a_short_gap():
    _, tag_c, _, _ = scene()
    detected = np.ones(200, bool)
    detected[[10, 11, 12, 13, 50, 120]] = False
    filled = interpolate_gaps(make_track(tag_c, detected), max_gap_frames=5)
    # Constant velocity and turn rate: lerp and slerp are exact.
    np.testing.assert_allclose(filled, tag_c, atol=1e-12)
    assert missing_frame_ranges(detected) == [(10, 13), (50, 50), (120, 120)]


def test_complete_track_unchanged():
    _, tag_c, _, _ = scene(n=20)
    track = make_track(tag_c, np.ones(20, bool))
    np.testing.assert_array_equal(interpolate_gaps(track), tag_c)


def test_too_many_missing_frames_lists_ranges():
    _, tag_c, _, _ = scene()
    detected = np.ones(200, bool)
    detected[3:51] = False
    detected[60:132] = False
    with pytest.raises(InputError) as info:
        interpolate_gaps(make_track(tag_c, detected))
    assert str(info.value) == "clip.mp4: tag 0 missing in too many frames (120 of 200): 3-50, 60-131"


@pytest.mark.parametrize(
    "missing, fragment",
    [([0, 1], "start or end of the clip (cannot interpolate): 0-1"),
     ([199], "start or end of the clip (cannot interpolate): 199"),
     (list(range(10, 18)), "more than 5 frames in a row: 10-17")],
)
def test_gaps_that_cannot_be_filled(missing, fragment):
    _, tag_c, _, _ = scene()
    detected = np.ones(200, bool)
    detected[missing] = False
    with pytest.raises(InputError, match="clip.mp4: tag 0 ") as info:
        interpolate_gaps(make_track(tag_c, detected))
    assert fragment in str(info.value)


def test_never_detected():
    _, tag_c, _, _ = scene(n=10)
    with pytest.raises(InputError, match="clip.mp4: tag 0 never detected"):
        interpolate_gaps(make_track(tag_c, np.zeros(10, bool)))


# ---------------------------------------------------------------- resampling


@pytest.mark.parametrize("as_matrices", [True, False])
def test_resample_exact_on_linear_motion(as_matrices):
    t = np.arange(200) / FPS  # last frame at 6.633 s
    yaw = 0.2 * t
    poses = np.column_stack(
        [0.08 * t, -0.01 * t, np.full_like(t, 0.05), np.cos(yaw / 2), 0 * t, 0 * t, np.sin(yaw / 2)]
    )
    grid, out = resample(t, poses_to_matrices(poses) if as_matrices else poses, 20.0)
    assert grid.shape == (133,) and out.shape == (133, 7)
    np.testing.assert_allclose(grid, np.arange(133) / 20.0, atol=1e-12)
    assert grid[0] == 0.0 and grid[-1] <= t[-1]
    g = grid
    expected = np.column_stack(
        [0.08 * g, -0.01 * g, np.full_like(g, 0.05), np.cos(0.1 * g), 0 * g, 0 * g, np.sin(0.1 * g)]
    )
    np.testing.assert_allclose(out, expected, atol=1e-12)


def test_resample_grid_ends_at_or_before_last_frame():
    t = np.arange(200) / FPS
    poses = np.tile([0, 0, 0, 1.0, 0, 0, 0], (200, 1))
    grid, _ = resample(t, poses, 15.0)
    assert len(grid) == 100 and grid[-1] == pytest.approx(6.6)
    grid, _ = resample(t[:181], poses[:181], 15.0)  # last frame at exactly 6.0 s
    assert len(grid) == 91 and grid[-1] == pytest.approx(6.0)


def test_resample_rejects_bad_input():
    t = np.arange(5) / FPS
    poses = np.tile([0, 0, 0, 1.0, 0, 0, 0], (5, 1))
    with pytest.raises(InputError, match="rate_hz"):
        resample(t, poses, 0.0)
    with pytest.raises(InputError, match="increasing"):
        resample(t[::-1], poses, 20.0)
    with pytest.raises(InputError, match="poses"):
        resample(t, poses[:, :6], 20.0)


# ---------------------------------------------------------------- the real clip


@pytest.fixture(scope="module")
def real_track():
    if not (DATA / "pushing_straight.mp4").exists():
        pytest.skip(f"shared test data not found: {DATA}")
    return detect_tag(DATA / "pushing_straight.mp4", load_camera(DATA / "camera.json"))


def test_real_clip_motion(real_track):
    """The README's description: a slide of about 0.53 m, a turn of 1–2°, top face level."""
    poses = interpolate_gaps(real_track)
    to_box = tag_to_box_transform(BOX)
    motion = relative_box_motion(poses, to_box)
    np.testing.assert_allclose(motion[0], np.eye(4), atol=1e-12)
    slide = np.linalg.norm(motion[-1, :2, 3])
    turn = np.degrees(yaw_of(motion[-1]))
    print(f"\nreal clip: slide {slide * 1000:.0f} mm, final yaw {turn:.2f} deg")
    assert 0.45 < slide < 0.60
    assert 0.3 < abs(turn) < 3.0
    # The per-frame face normals scatter by about a degree around the clip's mean normal.
    normal = estimate_table_normal(poses @ to_box)
    assert np.degrees(np.arccos(np.clip(poses[:, :3, 2] @ normal, -1, 1))).max() < 1.5
    times, target = resample(real_track.times, motion, 20.0)
    assert len(times) == 133 and np.allclose(target[0], [0, 0, 0, 1, 0, 0, 0], atol=1e-12)


# ---------------------------------------------------------------- fusion, planar fit, smoothing

from robosuite_push.config import TagPlacement  # noqa: E402
from robosuite_push.vision import BoxLayout, CameraIntrinsics, TagDetections, check_coverage  # noqa: E402
from robosuite_push.vision import extract_box_trajectory, planar_motion  # noqa: E402
from robosuite_push.vision.fuse import fuse_box_poses  # noqa: E402
from robosuite_push.vision.smooth import kalman, smooth  # noqa: E402

CAM = CameraIntrinsics(640, 480, 580.0, 580.0, 319.5, 239.5, fps=FPS, tag_size_m=0.08)
LAYOUT = BoxLayout((0.20, 0.14, 0.12), (TagPlacement(0, "+z", 0.08), TagPlacement(1, "-y", 0.07),
                                       TagPlacement(2, "+x", 0.07)))


def camera_in_world(distance=0.75, elevation=45.0, azimuth=-40.0):
    """(4, 4) OpenCV camera frame in a world whose table is z = 0, looking at the origin."""
    el, az = np.radians(elevation), np.radians(azimuth)
    pos = distance * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    z = -pos / np.linalg.norm(pos)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return rigid(np.column_stack([x, y, z]), pos)


def box_path(n=90, tilt_deg=0.0, lift_mm=0.0):
    """World box poses: at rest for 15 frames, then a smooth push 0.12 m along x with a 6° turn;
    optionally rocking by ``tilt_deg`` and lifting by ``lift_mm`` (not planar)."""
    t = np.arange(n) / FPS
    s = np.clip((t - 0.5) / 2.0, 0, 1)
    s = s * s * (3 - 2 * s)
    poses = []
    for k in range(n):
        r = Rotation.from_euler("z", 0.1 + np.radians(6.0) * s[k])
        if tilt_deg:
            r = r * Rotation.from_euler("x", np.radians(tilt_deg) * np.sin(4 * s[k] * np.pi))
        poses.append(rigid(r.as_matrix(), [-0.06 + 0.12 * s[k], 0.01 * s[k], 0.06 + 1e-3 * lift_mm * np.sin(np.pi * s[k])]))
    return np.stack(poses)


def detections(world_box, noise_px=0.1, hide=None, seed=0, layout=LAYOUT, cam=CAM):
    """TagDetections of the layout's tags projected from the camera, with corner noise; tags facing
    away are not seen, ``hide`` {tag_id: frames} hides more."""
    rng = np.random.default_rng(seed)
    t_cw = invert_transforms(camera_in_world())
    boxes = t_cw @ world_box
    n, ids = len(boxes), layout.tag_ids
    corners = np.full((n, len(ids), 4, 2), np.nan)
    seen = np.zeros((n, len(ids)), bool)
    K = cam.matrix
    for k, tag_id in enumerate(ids):
        pose = boxes @ layout.tag_pose(tag_id)
        facing = -np.einsum("fi,fi->f", pose[:, :3, 2], pose[:, :3, 3]) / np.linalg.norm(pose[:, :3, 3], axis=1)
        pts = np.einsum("fij,nj->fni", boxes[:, :3, :3], layout.tag_corners(tag_id)) + boxes[:, None, :3, 3]
        uv = pts @ K.T
        uv = uv[..., :2] / uv[..., 2:]
        ok = facing > 0.3
        if hide and tag_id in hide:
            ok[hide[tag_id]] = False
        corners[ok, k] = uv[ok] + rng.normal(0, noise_px, uv[ok].shape)
        seen[:, k] = ok
    side = np.where(seen, np.mean(np.linalg.norm(np.roll(corners, -1, axis=2) - corners, axis=3), axis=2), np.nan)
    return TagDetections(
        tag_ids=ids, corners=corners, detected=seen, edge_rms_px=np.where(seen, 0.1, np.nan),
        contrast=np.where(seen, 200.0, np.nan), side_px=side, code_errors=np.where(seen, 0, -1),
        times=np.arange(n) / FPS, fps=FPS, video_name="clip.mp4", video_sha256="0" * 64, camera=cam, layout=layout,
    ), boxes


def pose_errors(est, truth):
    pos = np.linalg.norm(est[:, :3, 3] - truth[:, :3, 3], axis=1)
    rel = np.einsum("fji,fjk->fik", est[:, :3, :3], truth[:, :3, :3])
    ang = np.degrees(np.arccos(np.clip(0.5 * (np.trace(rel, axis1=1, axis2=2) - 1), -1, 1)))
    return 1000 * pos, ang


def test_fused_planar_smoothed_beats_single_frames():
    det, truth = detections(box_path(), noise_px=0.15)
    meas = fuse_box_poses(det)
    assert meas.valid.all() and meas.n_used.min() >= 2
    raw_mm, raw_deg = pose_errors(meas.poses, truth)
    traj = extract_box_trajectory(det)
    assert traj.mode == "planar" and traj.planarity["supported"]
    mm, deg = pose_errors(traj.camera_poses, truth)
    print(f"\nper-frame fusion {raw_mm.mean():.3f} mm {raw_deg.mean():.3f} deg; smoothed planar "
          f"{mm.mean():.3f} mm {deg.mean():.3f} deg; rest frames {traj.rest_frames}")
    assert mm.mean() < 0.5 * raw_mm.mean() and deg.mean() < 0.5 * raw_deg.mean()
    assert mm.mean() < 0.3 and deg.mean() < 0.05
    assert 10 <= traj.rest_frames <= 18  # the box rests for 15 frames (then creeps off by < 0.4 mm in 3)
    truth_motion = invert_transforms(truth[0]) @ truth
    np.testing.assert_allclose(traj.motion[0], np.eye(4), atol=1e-12)
    assert np.abs(traj.motion[:, :3, 3] - truth_motion[:, :3, 3]).max() < 1e-3
    assert np.abs(traj.motion[:, 2, 3]).max() == 0.0  # planar: no height change


def test_no_lag_through_the_push():
    """A two-sided smoother does not trail the motion: the mean signed error along the push is ~0."""
    det, truth = detections(box_path(), noise_px=0.15, seed=3)
    traj = extract_box_trajectory(det)
    truth_motion = invert_transforms(truth[0]) @ truth
    moving = slice(20, 70)
    lag = (traj.motion[moving, 0, 3] - truth_motion[moving, 0, 3]).mean()
    assert abs(lag) < 0.1e-3, f"mean along-track error {lag * 1000:.3f} mm"


def test_top_tag_hidden_side_tags_carry_the_pose():
    det, truth = detections(box_path(), noise_px=0.15, hide={0: np.arange(30, 60)})
    traj = extract_box_trajectory(det)
    mm, deg = pose_errors(traj.camera_poses, truth)
    assert det.detected[30:60, 0].sum() == 0 and det.detected[30:60, 1:].any(axis=1).all()
    assert mm[30:60].mean() < 0.5 and deg[30:60].mean() < 0.1


def test_tilting_box_is_not_planar():
    det, truth = detections(box_path(tilt_deg=4.0, lift_mm=8.0), noise_px=0.1)
    traj = extract_box_trajectory(det)
    assert traj.mode == "full" and not traj.planarity["supported"]
    mm, deg = pose_errors(traj.camera_poses, truth)
    assert mm.mean() < 0.5 and deg.mean() < 0.1
    forced = extract_box_trajectory(det, motion="planar")
    assert forced.mode == "planar" and pose_errors(forced.camera_poses, truth)[1].mean() > 1.0
    flat = planar_motion(traj)
    assert np.all(flat[:, 2, 3] == 0) and np.allclose(flat[:, 2, :3], [0, 0, 1])
    with pytest.raises(InputError, match="motion"):
        extract_box_trajectory(det, motion="wobbly")


def test_ambiguous_single_tag_resolved_by_neighbours():
    """One small tag seen from afar: IPPE's two poses (the tag tilted either way about the line of
    sight, some 80° apart here) fit its noisy corners about equally, and in many frames the
    better-fitting one is the wrong one; the chosen poses follow the neighbouring frames."""
    from robosuite_push.vision.detect import tag_pose_candidates

    layout = BoxLayout((0.2, 0.14, 0.12), (TagPlacement(0, "+z", 0.05),))
    cam_w = camera_in_world(distance=2.5, elevation=50.0)
    world = box_path()
    boxes = invert_transforms(cam_w) @ world
    pts = np.einsum("fij,nj->fni", boxes[:, :3, :3], layout.tag_corners(0)) + boxes[:, None, :3, 3]
    uv = pts @ CAM.matrix.T
    rng = np.random.default_rng(5)
    corners = (uv[..., :2] / uv[..., 2:] + rng.normal(0, 0.25, (len(world), 4, 2)))[:, None]
    n = len(world)
    det = TagDetections(
        tag_ids=(0,), corners=corners, detected=np.ones((n, 1), bool), edge_rms_px=np.full((n, 1), 0.1),
        contrast=np.full((n, 1), 200.0), side_px=np.full((n, 1), 12.0), code_errors=np.zeros((n, 1), int),
        times=np.arange(n) / FPS, fps=FPS, video_name="clip.mp4", video_sha256="0" * 64, camera=CAM, layout=layout)
    wrong_best = 0
    for i in range(n):
        cands = tag_pose_candidates(corners[i, 0], 0.05, CAM.matrix)
        truth_r = (boxes[i] @ layout.tag_pose(0))[:3, :3]
        wrong_best += Rotation.from_matrix(cands[0][0][:3, :3].T @ truth_r).magnitude() > np.radians(30)
    meas = fuse_box_poses(det)
    _, deg = pose_errors(meas.poses, boxes)
    print(f"\nbest IPPE solution wrong in {wrong_best} of {n} frames; chosen: max error {deg.max():.1f} deg")
    assert wrong_best >= 10, "the test needs frames where the better-fitting solution is the wrong one"
    assert meas.ambiguous.sum() >= wrong_best
    assert deg.max() < 20.0  # noise, but no flip (a flip is ~80°)
    traj = extract_box_trajectory(det)
    assert pose_errors(traj.camera_poses, boxes)[1].max() < 5.0


def test_outlier_frame_rejected():
    det, truth = detections(box_path(), noise_px=0.1, seed=2)
    det.corners[40] += 6.0  # every tag of one frame shifted by 6 px: a glitch
    traj = extract_box_trajectory(det)
    assert traj.outliers[40] and traj.outliers.sum() <= 2
    mm, _ = pose_errors(traj.camera_poses, truth)
    assert mm[40] < 0.5


def test_one_bad_tag_dropped_from_its_frame():
    det, truth = detections(box_path(), noise_px=0.1, seed=4)
    det.corners[50, 1] += [[3.0, 0], [0, 3.0], [-3.0, 0], [0, -3.0]]  # tag 1 misread in frame 50
    meas = fuse_box_poses(det)
    assert not meas.used[50, 1] and meas.used[50, 0] and meas.used[:, 0].all()
    mm, _ = pose_errors(meas.poses, truth)
    assert mm[50] < 1.0


def test_coverage_errors():
    det, _ = detections(box_path(n=60))
    check_coverage(det)
    few = dataclasses.replace(det, detected=det.detected.copy())
    few.detected[5:] = False
    with pytest.raises(InputError, match=r"clip.mp4: the box's tags \(0, 1, 2\) seen in too few frames \(5 of 60"):
        check_coverage(few)
    gap = dataclasses.replace(det, detected=det.detected.copy())
    gap.detected[20:28] = False
    with pytest.raises(InputError, match="missing for more than 5 frames in a row: 20-27"):
        check_coverage(gap)
    check_coverage(gap, max_gap_frames=8)
    end = dataclasses.replace(det, detected=det.detected.copy())
    end.detected[-3:] = False  # a short gap at the end is bridged by the smoother
    traj = extract_box_trajectory(end)
    assert np.isfinite(traj.camera_poses).all()


def test_kalman_smoother_on_known_motion():
    """Constant-acceleration truth, white measurement noise: the RTS estimate is far better than the
    raw measurements and than the forward filter alone, and unbiased."""
    rng = np.random.default_rng(0)
    t = np.arange(150) / FPS
    truth = np.column_stack([0.5 * 0.2 * t**2, 0.03 * np.sin(2 * t)])
    z = truth + rng.normal(0, 2e-3, truth.shape)
    r = np.tile(np.eye(2) * (2e-3) ** 2, (len(t), 1, 1))
    valid = np.ones(len(t), bool)
    valid[60:70] = False  # a gap is bridged
    sm = smooth(t, z, r, valid, [[0, 1]], [np.geomspace(1e-8, 10, 19)])
    err = np.abs(sm.x - truth)
    filt, _, _ = kalman(t, z, r, valid, sm.q, sm.r_scale, smooth_back=False)
    err_f = np.abs(filt[:, :2] - truth)
    assert err.mean() < 0.6 * np.abs(z - truth)[valid].mean()
    assert err.mean() < 0.8 * err_f.mean()
    assert err[60:70].max() < 4e-3 and abs((sm.x - truth).mean()) < 3e-4  # the gap bridged within the noise
    assert not sm.outliers.any()
