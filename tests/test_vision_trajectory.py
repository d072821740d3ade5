"""Trajectory maths: gap filling, box motion relative to frame 0, resampling, pose conversions."""

from __future__ import annotations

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
