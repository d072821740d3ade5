"""Scripts on bad input: exit status 2, one line naming the file and the problem, no output."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import h5py
import numpy as np
import pytest

from tests.conftest import REAL, ROOT

needs_real = pytest.mark.skipif(not REAL.exists(), reason=f"shared test data not found: {REAL}")


def run_script(name: str, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": "egl"}
    return subprocess.run([sys.executable, str(ROOT / "scripts" / name), *map(str, args)],
                          capture_output=True, text=True, env=env, timeout=600)


def assert_clean_error(proc: subprocess.CompletedProcess, *needles: str) -> None:
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]


@pytest.fixture
def camera(tmp_path):
    data = json.loads((REAL / "camera.json").read_text()) if REAL.exists() else {
        "image_width": 640, "image_height": 480, "fx": 615.6, "fy": 615.9, "cx": 326.1, "cy": 242.6,
        "fps": 30.0, "tag_size_m": 0.08, "tag_id": 0}
    path = tmp_path / "camera.json"
    path.write_text(json.dumps(data))
    return path


def test_video_missing(tmp_path, camera):
    out = tmp_path / "demo.hdf5"
    proc = run_script("video_to_demo.py", tmp_path / "nope.mp4", "--camera", camera, "--out", out)
    assert_clean_error(proc, "nope.mp4", "not found")
    assert not out.exists()


def test_video_not_a_video(tmp_path, camera):
    video = tmp_path / "text.mp4"
    video.write_text("this is not a video\n")
    out = tmp_path / "demo.hdf5"
    assert_clean_error(run_script("video_to_demo.py", video, "--camera", camera, "--out", out), "text.mp4")
    assert not out.exists()


@needs_real
def test_video_truncated(tmp_path, camera):
    video = tmp_path / "cut.mp4"
    video.write_bytes((REAL / "pushing_straight.mp4").read_bytes()[:20000])
    out = tmp_path / "demo.hdf5"
    assert_clean_error(run_script("video_to_demo.py", video, "--camera", camera, "--out", out), "cut.mp4")
    assert not out.exists()


@needs_real
def test_camera_without_focal_length(tmp_path, camera):
    data = json.loads(camera.read_text())
    del data["fx"]
    camera.write_text(json.dumps(data))
    out = tmp_path / "demo.hdf5"
    proc = run_script("video_to_demo.py", REAL / "pushing_straight.mp4", "--camera", camera, "--out", out)
    assert_clean_error(proc, "camera.json", "fx")
    assert not out.exists()


def test_tag_never_appears(tmp_path, camera):
    import cv2

    video = tmp_path / "black.mp4"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (640, 480))
    for _ in range(15):
        writer.write(np.zeros((480, 640, 3), np.uint8))
    writer.release()
    out = tmp_path / "demo.hdf5"
    proc = run_script("video_to_demo.py", video, "--camera", camera, "--out", out)
    assert_clean_error(proc, "black.mp4", "never detected")
    assert not out.exists()


def test_output_folder_missing(tmp_path, camera):
    out = tmp_path / "no" / "demo.hdf5"
    proc = run_script("video_to_demo.py", tmp_path / "x.mp4", "--camera", camera, "--out", out)
    assert_clean_error(proc, "does not exist")


@pytest.fixture
def broken_demo(tmp_path):
    """A copy of the default demo without its target group."""
    from tests.conftest import DEFAULT_DEMO

    path = tmp_path / "broken.hdf5"
    path.write_bytes(DEFAULT_DEMO.read_bytes())
    with h5py.File(path, "a") as f:
        del f["data/demo_1/target"]
    return path


def test_demo_missing_group(tmp_path, broken_demo):
    out = tmp_path / "run"
    proc = run_script("imitate.py", "--demo", broken_demo, "--out", out, "--no-progress")
    assert_clean_error(proc, "broken.hdf5", "target/poses")
    assert not out.exists()


def test_demo_not_hdf5(tmp_path):
    demo = tmp_path / "demo.hdf5"
    demo.write_text("not hdf5")
    out = tmp_path / "run"
    assert_clean_error(run_script("imitate.py", "--demo", demo, "--out", out), "demo.hdf5", "not an hdf5")
    assert not out.exists()


@pytest.mark.parametrize("args,needle", [
    (("--samples", "0"), "--samples"),
    (("--method", "magic"), "--method"),
    (("--gap", "huge"), "--gap"),
])
def test_bad_options(tmp_path, args, needle):
    out = tmp_path / "run"
    assert_clean_error(run_script("imitate.py", "--out", out, *args), needle)
    assert not out.exists()


def test_an_interrupt_wrapped_by_numba_still_counts_as_one():
    """numba turns a KeyboardInterrupt raised inside its Python helpers into a SystemError."""
    from robosuite_push.cli import was_interrupted

    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as inner:
            raise SystemError("returned a result with an exception set") from inner
    except SystemError as err:
        assert was_interrupted(err)
    assert not was_interrupted(SystemError("other"))
    assert not was_interrupted(ValueError())


@pytest.mark.parametrize("teardown", [True, False])
def test_a_script_ends_with_its_status_and_its_output_written_with_or_without_teardown(teardown):
    """``run(main, teardown=False)`` (imitate.py) ends the process at once: the status and every
    printed byte as with a teardown, only the atexit handlers not run."""
    code = ("import atexit, sys; from robosuite_push.cli import run; "
            "atexit.register(lambda: print('tore down', file=sys.stderr)); "
            f"run(lambda: print('result', end='') or 3, teardown={teardown})")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert (out.returncode, out.stdout) == (3, "result")
    assert ("tore down" in out.stderr) == teardown


def test_feasibility_reads_every_demo_before_printing(tmp_path):
    proc = run_script("feasibility.py", ROOT / "demos" / "default.hdf5", tmp_path / "gone.hdf5")
    assert_clean_error(proc, "gone.hdf5", "not found")
    assert proc.stdout == ""
    assert_clean_error(run_script("feasibility.py", ROOT / "demos" / "default.hdf5", "--mu", "-1"), "--mu")
    table = run_script("feasibility.py", ROOT / "demos" / "default.hdf5", ROOT / "demos" / "human" / "s_bend30.hdf5")
    assert table.returncode == 0, table.stderr
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]]
            for line in table.stdout.splitlines()[2:]}
    assert rows["default"][1] == rows["default"][2] and rows["default"][-1] == "–"  # every moving step feasible
    assert int(rows["s_bend30"][4]) > int(rows["s_bend30"][1]) / 2  # it turns faster than a rod can turn it
