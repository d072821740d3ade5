"""scripts/playback.py: exact replay of imitation results, target demos, headless MP4s, clean errors.

The short demos built here (a 10-step straight target, imitated with PaperSearch(samples=3)) are
shared with the video and dataset tests through :func:`short_result` / :func:`short_target`.
"""

from __future__ import annotations

import functools
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from robosuite_push.config import SceneConfig
from robosuite_push.demo.io import Demo, read_demo, write_demo
from tests.conftest import ROOT

#: Steps of the short target trajectory.
SHORT_STEPS = 10


@functools.lru_cache(maxsize=None)
def short_target() -> Demo:
    """A target demo: the box slides 4 mm per control step along +y, 10 targets."""
    from robosuite_push.demo.make import demo_from_targets

    scene = SceneConfig()
    poses = np.tile([-0.15, -0.1, scene.box_rest_z(), 1.0, 0.0, 0.0, 0.0], (SHORT_STEPS, 1))
    poses[:, 1] += 0.004 * np.arange(SHORT_STEPS)
    return demo_from_targets(scene, np.arange(SHORT_STEPS) / 20.0, poses, source="short target")


@functools.lru_cache(maxsize=None)
def short_result(seed: int = 0) -> Demo:
    """An imitation result of :func:`short_target` (approach + 9 pushes), execution seed ``seed``."""
    from robosuite_push.imitation import ImitationConfig, config_dict, imitate
    from robosuite_push.outputs.result import result_demo
    from robosuite_push.search.methods import PaperSearch

    target = short_target()
    method, config = PaperSearch(samples=3), ImitationConfig(seed=seed)
    result = imitate(target.env_info, target.target_poses, method, config, progress=False)
    return result_demo(target, result, config_dict(method, config))


def run_script(name: str, *args) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": "egl", "OPENBLAS_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, str(ROOT / "scripts" / name), *map(str, args)],
                          capture_output=True, text=True, env=env, timeout=600)


def assert_clean_error(proc: subprocess.CompletedProcess, *needles: str) -> None:
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]


def mp4_frames(path: Path) -> tuple[int, int, int, bytes]:
    """(frames, width, height, first bytes) of an MP4, decoded with OpenCV."""
    import cv2

    cap = cv2.VideoCapture(str(path))
    assert cap.isOpened()
    frames = 0
    width = height = 0
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames += 1
        height, width = frame.shape[:2]
    cap.release()
    return frames, width, height, path.read_bytes()[:64]


@pytest.fixture
def result_file(tmp_path) -> Path:
    return write_demo(tmp_path / "result.hdf5", short_result(0))


def test_use_actions_replays_exactly_and_writes_a_playable_mp4(tmp_path, result_file):
    video = tmp_path / "replay.mp4"
    proc = run_script("playback.py", result_file, "--use-actions", "--video", video, "--width", "160",
                      "--height", "120")
    assert proc.returncode == 0, proc.stderr
    match = re.search(r"replay error: max \|state - recorded\| = (\S+)", proc.stdout)
    assert match, proc.stdout
    assert float(match.group(1)) <= 1e-6
    assert "diverged" not in proc.stdout
    demo = read_demo(result_file)
    frames, width, height, head = mp4_frames(video)
    assert (frames, width, height) == (len(demo.actions) + 1, 160, 120)
    assert b"ftyp" in head  # an MP4 container ...
    assert b"avc1" in video.read_bytes()  # ... with H.264, which browsers and QuickTime play
    assert sorted(p.name for p in tmp_path.iterdir()) == ["replay.mp4", "result.hdf5"]  # no temporaries


def test_replay_in_process_matches_every_recorded_state(result_file):
    from robosuite_push.demo.playback import replay_actions

    errors = replay_actions(read_demo(result_file))
    assert errors.shape == (len(read_demo(result_file).actions) - 1,)
    assert errors.max() <= 1e-6


def test_a_result_with_a_pusher_friction_replays_with_it():
    import dataclasses

    from robosuite_push.demo.playback import replay_actions
    from robosuite_push.imitation import ImitationConfig, config_dict, imitate
    from robosuite_push.outputs.result import result_demo
    from robosuite_push.run import with_pusher_friction
    from robosuite_push.search.methods import PaperSearch

    target = with_pusher_friction(short_target(), 0.1)
    method, config = PaperSearch(samples=3), ImitationConfig(seed=0)
    result = imitate(target.env_info, target.target_poses, method, config, progress=False)
    demo = result_demo(target, result, config_dict(method, config))
    assert demo.env_info["pusher_friction"] == 0.1
    assert replay_actions(demo).max() <= 1e-6
    # the stored value matters: the same actions with the box's own friction go elsewhere
    info = {k: v for k, v in demo.env_info.items() if k != "pusher_friction"}
    assert replay_actions(dataclasses.replace(demo, env_info=info)).max() > 1e-5


def test_target_demo_plays_its_states(tmp_path):
    path = write_demo(tmp_path / "target.hdf5", short_target())
    video = tmp_path / "target.mp4"
    proc = run_script("playback.py", path, "--video", video, "--camera", "frontview", "--width", "96", "--height", "64")
    assert proc.returncode == 0, proc.stderr
    assert f"played {SHORT_STEPS} states" in proc.stdout
    assert mp4_frames(video)[:3] == (SHORT_STEPS, 96, 64)
    # its actions only hold the robot: stepping them does not move the box along the target
    proc = run_script("playback.py", path, "--use-actions")
    assert proc.returncode == 0 and "diverged" in proc.stdout and "target demo" in proc.stdout, proc.stdout


@pytest.mark.parametrize(
    "args, needles",
    [
        (("{missing}",), ("missing.hdf5", "not found")),
        (("{result}", "--video", "{tmp}/out.avi"), ("out.avi", ".mp4")),
        (("{result}", "--video", "{tmp}/nowhere/out.mp4"), ("nowhere", "does not exist")),
        (("{result}", "--video", "{tmp}/out.mp4", "--camera", "nope"), ("--camera", "nope", "frontview")),
        (("{result}", "--camera", "frontview"), ("--camera", "only with --video")),
        (("{notdemo}",), ("not.hdf5", "not an hdf5 file")),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, result_file, args, needles):
    (tmp_path / "not.hdf5").write_text("plain text")
    before = sorted(p.name for p in tmp_path.iterdir())
    values = {"missing": tmp_path / "missing.hdf5", "result": result_file, "tmp": tmp_path,
              "notdemo": tmp_path / "not.hdf5"}
    proc = run_script("playback.py", *(a.format(**values) for a in args))
    assert_clean_error(proc, *needles)
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_existing_video_needs_force(tmp_path, result_file):
    video = tmp_path / "v.mp4"
    video.write_bytes(b"old")
    assert_clean_error(run_script("playback.py", result_file, "--video", video), "exists", "--force")
    assert video.read_bytes() == b"old"


def test_ghost_and_frames_wait_during_a_recontact():
    """Push i is action ``push/action_index[i]``; between two pushes a re-contact's actions show
    the target the box waits at, and so do the video's frames of its states."""
    from robosuite_push.demo.playback import push_action_index, target_at_action
    from robosuite_push.outputs.video import run_frames

    targets = np.zeros((5, 7))
    targets[:, 0] = np.arange(5)  # target i is recognisable by its x
    # 2 approach actions, pushes 0 and 1, a 3-action re-contact, pushes 2 and 3: 9 actions
    index = np.array([2, 3, 7, 8])
    demo = Demo(env_info={}, target_times=np.arange(5) * 0.05, target_poses=targets, states=np.zeros((9, 3)),
                actions=np.zeros((9, 6)), model_file="", attrs={"kind": "imitation", "approach_steps": 2},
                datasets={"push/action_index": index})
    np.testing.assert_array_equal(push_action_index(demo), index)
    ghosts = [int(target_at_action(demo, k)[0]) for k in range(9)]
    assert ghosts == [0, 0, 1, 2, 2, 2, 2, 3, 4]  # the approach at the start, the re-contact waiting at 2
    assert run_frames(demo) == [(0, 0), (1, 0), (2, 0), (3, 1), (4, 2), (5, 2), (6, 2), (7, 2), (8, 3), (9, 4)]
    del demo.datasets["push/action_index"]  # without re-contacts: the pushes follow the approach
    np.testing.assert_array_equal(push_action_index(demo), [2, 3, 4, 5])
