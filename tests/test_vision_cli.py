"""scripts/video_to_demo.py: the whole video → demo stage from the command line, and its bad inputs
(exit status 2, one line naming the problem, nothing written)."""

from __future__ import annotations

import json
import os
import runpy
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from robosuite_push.demo.io import read_demo
from robosuite_push.demo.synthetic import NOMINAL_SCENE, TAG_PLATE_THICKNESS

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "video_to_demo.py"
VIDEO = ROOT / "demos" / "default.mp4"
CAMERA = ROOT / "demos" / "default_camera.json"


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    """The default demo's box (size and tags) as a scene file."""
    path = tmp_path_factory.mktemp("scene") / "scene.json"
    path.write_text(json.dumps(NOMINAL_SCENE.to_dict()))
    return path


@pytest.fixture(scope="module")
def layout_file(tmp_path_factory):
    """The default demo's tags as a layout file, with PushBox's tag plates' thickness (0.2 mm)."""
    path = tmp_path_factory.mktemp("layout") / "layout.json"
    path.write_text(json.dumps({"box_size": list(NOMINAL_SCENE.box_size), "tags": NOMINAL_SCENE.to_dict()["tags"],
                                "tag_thickness_m": TAG_PLATE_THICKNESS}))
    return path


def run_main(*args, cwd=None):
    """Run the script in this process (fast); returns (exit status, stdout, stderr) via capsys."""
    argv = [str(SCRIPT), *map(str, args)]
    old = sys.argv
    sys.argv = argv
    try:
        runpy.run_path(str(SCRIPT), run_name="__main__")
    except SystemExit as exc:
        return int(exc.code or 0)
    finally:
        sys.argv = old
    return 0


def snapshot(*folders):
    return {str(p): p.stat().st_size for f in folders for p in Path(f).rglob("*")}


def test_video_to_demo_end_to_end(tmp_path, scene_file, layout_file):
    """The shipped synthetic video → demo, preview and plot (a real subprocess, as users run it)."""
    out, preview, plot = tmp_path / "demo.hdf5", tmp_path / "preview.mp4", tmp_path / "plot.png"
    env = {**os.environ, "MUJOCO_GL": "egl", "OPENBLAS_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, str(SCRIPT), str(VIDEO), "--camera", str(CAMERA), "--scene", str(scene_file),
                           "--layout", str(layout_file), "--out", str(out), "--preview", str(preview), "--plot", str(plot)],
                          capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip() == "", proc.stderr
    assert "targets over" in proc.stdout and "planar motion" in proc.stdout
    demo = read_demo(out)
    assert demo.attrs["motion_mode"] == "planar" and demo.attrs["tag_frames"] == {"0": 200, "1": 200}
    assert demo.datasets["box/camera_poses"].shape == (200, 4, 4)
    assert demo.datasets["tags/corners_px"].shape == (200, 2, 4, 2)
    assert demo.datasets["tag/detected"].all()
    # the extraction against the video's ground truth (in the shipped demo)
    truth = read_demo(ROOT / "demos" / "default.hdf5").datasets.get("truth/camera_box_poses")
    if truth is not None:
        err = np.linalg.norm(demo.datasets["box/camera_poses"][:, :3, 3] - truth[:, :3, 3], axis=1)
        assert 1000 * err.mean() < 0.5
    cap = cv2.VideoCapture(str(preview))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 200
    cap.release()
    assert cv2.imread(str(plot)) is not None


def test_layout_option_and_ros_camera(tmp_path, capsys):
    """A ROS camera_info file (no tag size in it) with a layout file: the layout gives the tags."""
    cam = json.loads(CAMERA.read_text())
    ros = tmp_path / "camera_info.yaml"
    ros.write_text(
        f"height: {cam['image_height']}\nwidth: {cam['image_width']}\ndistortion_model: plumb_bob\n"
        f"D: [0.0, 0.0, 0.0, 0.0, 0.0]\nK: [{cam['fx']}, 0.0, {cam['cx']}, 0.0, {cam['fy']}, {cam['cy']}, 0.0, 0.0, 1.0]\n"
    )
    layout = tmp_path / "layout.json"
    layout.write_text(json.dumps({"box_size": list(NOMINAL_SCENE.box_size),
                                  "tags": [t for t in NOMINAL_SCENE.to_dict()["tags"]]}))
    out = tmp_path / "demo.hdf5"
    assert run_main(VIDEO, "--camera", ros, "--layout", layout, "--motion", "full", "--out", out) == 0
    demo = read_demo(out)
    assert demo.attrs["motion_mode"] == "full"
    assert "fps" not in demo.attrs["camera"] and demo.attrs["video_fps"] == pytest.approx(30.0)  # the video's
    assert demo.attrs["layout"]["tags"][1]["face"] == "-y"
    assert "full motion" in capsys.readouterr().out


def black_clip(path: Path, keep: set[int], n: int = 40) -> Path:
    """The default video's first ``n`` frames, all black but those in ``keep``."""
    cap = cv2.VideoCapture(str(VIDEO))
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (640, 480))
    for i in range(n):
        _, frame = cap.read()
        writer.write(frame if i in keep else np.zeros_like(frame))
    writer.release()
    cap.release()
    return path


@pytest.fixture(scope="module")
def bad(tmp_path_factory):
    """Broken inputs, made once."""
    d = tmp_path_factory.mktemp("bad")
    (d / "empty.mp4").write_bytes(b"")
    (d / "text.mp4").write_text("not a video\n")
    cam = json.loads(CAMERA.read_text())
    (d / "cam_fx0.json").write_text(json.dumps({**cam, "fx": 0.0}))
    (d / "cam_fx_neg.json").write_text(json.dumps({**cam, "fx": -579.4}))
    (d / "cam_no_fps.json").write_text(json.dumps({k: v for k, v in cam.items() if k != "fps"}))
    (d / "ros_fx0.yaml").write_text(
        "height: 480\nwidth: 640\nD: [0, 0, 0, 0, 0]\nK: [0.0, 0, 319.5, 0, 579.4, 239.5, 0, 0, 1]\n")
    (d / "layout_face.json").write_text(json.dumps(
        {"box_size": [0.2, 0.14, 0.12], "tags": [{"tag_id": 0, "face": "+z"}, {"tag_id": 1, "face": "+w"}]}))
    (d / "layout_dup.json").write_text(json.dumps(
        {"box_size": [0.2, 0.14, 0.12], "tags": [{"tag_id": 0, "face": "+z"}, {"tag_id": 0, "face": "-y"}]}))
    black_clip(d / "few.mp4", keep={3, 4, 5})
    frames = d / "frames"
    frames.mkdir()
    cap = cv2.VideoCapture(str(VIDEO))
    for i in range(8):
        _, frame = cap.read()
        cv2.imwrite(str(frames / f"{i:03d}.png"), frame)
    cap.release()
    (d / "exists.png").write_bytes(b"old")
    return d


CASES = [
    ("video-empty", ["{b}/empty.mp4"], ["empty.mp4", "empty file"]),
    ("video-unreadable", ["{b}/text.mp4"], ["text.mp4", "cannot decode video"]),
    ("camera-fx-zero", [str(VIDEO), "--camera", "{b}/cam_fx0.json"], ["cam_fx0.json", "'fx' must be > 0"]),
    ("camera-fx-negative", [str(VIDEO), "--camera", "{b}/cam_fx_neg.json"], ["cam_fx_neg.json", "'fx'"]),
    ("ros-camera-fx-zero", [str(VIDEO), "--camera", "{b}/ros_fx0.yaml"], ["ros_fx0.yaml", "'fx' must be > 0"]),
    ("layout-face", [str(VIDEO), "--layout", "{b}/layout_face.json"], ["layout_face.json", "unknown face '+w'"]),
    ("layout-duplicate", [str(VIDEO), "--layout", "{b}/layout_dup.json"], ["layout_dup.json", "more than once"]),
    ("tag-too-few-frames", ["{b}/few.mp4"], ["few.mp4", "seen in too few frames (3 of 40"]),
    ("clip-without-frame-rate", ["{b}/frames", "--camera", "{b}/cam_no_fps.json"], ["frames", "no frame rate"]),
    ("plot-exists", [str(VIDEO), "--plot", "{b}/exists.png"], ["exists.png", "exists"]),
    ("preview-not-mp4", [str(VIDEO), "--preview", "{o}/p.avi"], ["p.avi", ".mp4"]),
    ("tag-size-zero", [str(VIDEO), "--tag-size", "0"], ["--tag-size"]),
    ("motion-unknown", [str(VIDEO), "--motion", "wobbly"], ["--motion"]),
]


@pytest.mark.parametrize("name,args,needles", CASES, ids=[c[0] for c in CASES])
def test_bad_input(name, args, needles, bad, tmp_path, capsys, scene_file):
    fill = {"b": bad, "o": tmp_path}
    argv = [a.format(**fill) for a in args]
    if "--camera" not in argv:
        argv += ["--camera", str(CAMERA)]
    if "--layout" not in argv:
        argv += ["--scene", str(scene_file)]
    argv += ["--out", str(tmp_path / "demo.hdf5")]
    before = snapshot(bad, tmp_path)
    status = run_main(*argv)
    err = capsys.readouterr().err
    assert status == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle.format(**fill) in lines[0], lines[0]
    assert snapshot(bad, tmp_path) == before  # nothing written, nothing half-written
