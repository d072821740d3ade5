"""One command from a video to a result: imitate.py --from-video makes the demo exactly as
video_to_demo.py does (the same code), writes it beside the result, and a bad input is one line
with exit status 2 and nothing written."""

from __future__ import annotations

import numpy as np
import pytest

from robosuite_push.demo.io import read_demo
from tests.conftest import REAL, ROOT
from tests.test_outputs_playback import assert_clean_error, run_script

VIDEO, CAMERA = REAL / "pushing_straight.mp4", REAL / "camera.json"
SCENE = ROOT / "demos" / "scenes" / "real_straight.json"
FAST = ("--samples", "3", "--workers", "1", "--no-progress")


def test_from_video_to_a_result(tmp_path):
    out = tmp_path / "run"
    proc = run_script("imitate.py", "--from-video", VIDEO, "--camera", CAMERA, "--scene", SCENE, "--out", out, *FAST)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["demo.hdf5", "metrics.json", "result.hdf5", "trajectory.png"]
    assert f"{out / 'demo.hdf5'}: " in proc.stdout and "targets over" in proc.stdout
    # the demo is video_to_demo.py's, and the result imitates it
    reference = tmp_path / "reference.hdf5"
    assert run_script("video_to_demo.py", VIDEO, "--camera", CAMERA, "--scene", SCENE, "--out", reference).returncode == 0
    made, expected = read_demo(out / "demo.hdf5"), read_demo(reference)
    np.testing.assert_array_equal(made.target_poses, expected.target_poses)
    np.testing.assert_array_equal(made.datasets["tag/camera_poses"], expected.datasets["tag/camera_poses"])
    assert made.env_info == expected.env_info
    result = read_demo(out / "result.hdf5")
    assert result.attrs["kind"] == "imitation"
    np.testing.assert_array_equal(result.target_poses, made.target_poses)


@pytest.mark.parametrize("args, needles", [
    (("--from-video", "{tmp}/missing.mp4", "--camera", "{camera}"), ("missing.mp4",)),
    (("--from-video", "{video}", "--camera", "{tmp}/missing.json"), ("missing.json",)),
    (("--from-video", "{tmp}/notavideo.mp4", "--camera", "{camera}"), ("notavideo.mp4",)),
    (("--from-video", "{video}", "--camera", "{camera}", "--scene", "{tmp}/bad.json"), ("bad.json",)),
    (("--from-video", "{video}"), ("--camera",)),
    (("--from-video", "{video}", "--camera", "{camera}", "--demo", "{tmp}/d.hdf5"), ("--demo", "--from-video")),
    (("--scene", "{scene}"), ("--scene", "only with --from-video")),
])
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, args, needles):
    (tmp_path / "notavideo.mp4").write_text("not a video")
    (tmp_path / "bad.json").write_text("{")
    before = sorted(p.name for p in tmp_path.iterdir())
    values = {"tmp": tmp_path, "video": VIDEO, "camera": CAMERA, "scene": SCENE}
    proc = run_script("imitate.py", *(a.format(**values) for a in args), "--out", tmp_path / "run", *FAST)
    assert_clean_error(proc, *needles)
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no output folder, no temporaries
