"""Rendered videos of a run: the box really green, the ghost red where it is not covered, MP4s
written whole, side by side with the source video."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from robosuite_push.demo.playback import playback_env
from robosuite_push.errors import InputError
from robosuite_push.outputs.video import VIEW_CAMERA, Mp4Writer, RunRenderer, render_env_kwargs, render_run_video
from tests.conftest import REAL
from tests.test_outputs_playback import mp4_frames, short_result, short_target

W, H = 160, 120


@pytest.fixture(scope="module")
def scene_env():
    """A render env for the short result, at its first state: box and ghost coincide."""
    demo = short_result(0)
    env = playback_env(demo, **render_env_kwargs(demo, VIEW_CAMERA, W, H))
    env.sim.set_state_from_flattened(demo.states[0])
    env.set_target(demo.target_poses[0])
    env.sim.forward()
    yield demo, env
    env.close()


def box_mask(env) -> np.ndarray:
    """(H, W) pixels showing the box's plain visual geom (segmentation render, ghost hidden)."""
    model = env.sim.model
    ghost = model.geom_name2id("ghost_vis")
    saved = model.geom_rgba[ghost].copy()
    model.geom_rgba[ghost, 3] = 0.0
    seg = env.sim.render(W, H, camera_name=VIEW_CAMERA, segmentation=True)[::-1]
    model.geom_rgba[ghost] = saved
    vis = model.geom_name2id("box_g0_vis")
    return (seg[..., 0] == int(mujoco.mjtObj.mjOBJ_GEOM)) & (seg[..., 1] == vis)


def is_green(pixels: np.ndarray) -> bool:
    r, g, b = np.median(pixels.astype(float), axis=0)
    return g > 80 and g > 2 * r and g > 2 * b


def test_box_is_green_even_where_the_ghost_coincides_or_covers_it(scene_env):
    demo, env = scene_env
    renderer = RunRenderer(env, VIEW_CAMERA, W, H)
    model = env.sim.model
    rgba_before = model.geom_rgba.copy()
    mask = box_mask(env)
    assert mask.sum() > 200  # the view is framed on the box

    on_target = renderer.render()
    assert on_target.shape == (H, W, 3) and on_target.dtype == np.uint8
    assert is_green(on_target[mask])
    np.testing.assert_array_equal(model.geom_rgba, rgba_before)  # colours changed for the render only

    # the ghost 4 cm towards the camera and to the side: it used to tint the box's faces brown
    ghost = demo.target_poses[0].copy()
    ghost[:2] += [0.04, -0.03]
    env.set_target(ghost)
    env.sim.forward()
    off_target = renderer.render()
    assert is_green(off_target[mask])
    # where the ghost shows (pixels that changed, off the box), it is red
    env.set_target(demo.target_poses[0] + np.array([10.0, 0, 0, 0, 0, 0, 0]))
    env.sim.forward()
    no_ghost = renderer.render()
    changed = (np.abs(off_target.astype(int) - no_ghost.astype(int)).sum(axis=2) > 30) & ~mask
    assert changed.sum() > 50
    r, g, b = off_target[changed].astype(float).mean(axis=0)
    assert r > g + 30 and r > b + 30
    env.set_target(demo.target_poses[0])
    env.sim.forward()


def test_plain_mujoco_render_shows_why_it_was_brown(scene_env):
    """The env's own render, translucent ghost on the box: the box is not green there."""
    _, env = scene_env
    mask = box_mask(env)
    image = env.sim.render(W, H, camera_name=VIEW_CAMERA)[::-1]
    r, g, b = np.median(image[mask].astype(float), axis=0)
    assert not is_green(image[mask]) and r > g  # red blended over the green: brown


def test_unknown_camera(scene_env):
    _, env = scene_env
    with pytest.raises(InputError, match="no camera 'nope'"):
        RunRenderer(env, "nope", W, H)


def test_render_run_video_frames_and_size(tmp_path):
    demo = short_result(0)
    info = render_run_video(demo, tmp_path / "run.mp4", width=W, height=H)
    assert info["frames"] == len(demo.states) + 1  # every state, then after the last action
    assert (info["width"], info["height"], info["codec"]) == (W, H, "h264")
    assert mp4_frames(tmp_path / "run.mp4")[:3] == (len(demo.states) + 1, W, H)
    assert [p.name for p in tmp_path.iterdir()] == ["run.mp4"]


@pytest.mark.skipif(not (REAL / "pushing_straight.mp4").exists(), reason="shared test video not found")
def test_side_by_side_with_the_source_video(tmp_path):
    demo = short_target()  # a target demo: the box moves along the target, no approach
    info = render_run_video(demo, tmp_path / "side.mp4", camera="frontview", width=W, height=H,
                            source_video=REAL / "pushing_straight.mp4")
    # the 640x480 source frame is scaled to the simulation's height and put on the right
    assert (info["frames"], info["width"], info["height"]) == (len(demo.states), W + H * 4 // 3, H)


def test_mp4_writer_leaves_nothing_on_failure(tmp_path):
    with pytest.raises(InputError, match=r"\.mp4"):
        Mp4Writer(tmp_path / "x.avi")
    with pytest.raises(RuntimeError):
        with Mp4Writer(tmp_path / "x.mp4") as video:
            video.write(np.zeros((10, 10, 3), np.uint8))
            raise RuntimeError("interrupted")
    with pytest.raises(InputError, match="no frames"):
        with Mp4Writer(tmp_path / "y.mp4"):
            pass
    with pytest.raises(ValueError, match="differs"):
        with Mp4Writer(tmp_path / "z.mp4") as video:
            video.write(np.zeros((10, 10, 3), np.uint8))
            video.write(np.zeros((12, 10, 3), np.uint8))
    assert list(tmp_path.iterdir()) == []
    with Mp4Writer(tmp_path / "odd.mp4") as video:  # odd sizes are padded for yuv420p
        for k in range(3):
            video.write(np.full((11, 13, 3), 40 * k, np.uint8))
    assert video.size == (14, 12) and mp4_frames(tmp_path / "odd.mp4")[:3] == (3, 14, 12)
