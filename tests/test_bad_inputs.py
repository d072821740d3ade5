"""Every script on bad input: exit status 2, one line on stderr naming the file or option and the
problem, no traceback, and nothing written.

One table of cases (:data:`CASES`). Each runs a script as a subprocess on a file made broken on
purpose (:func:`inputs`, built once per session from the shipped demos) and checks that

- the exit status is 2 and stderr is exactly one line, without ``Traceback``, that contains
  every needle of the case (the file's or option's name and a word of the problem);
- no file was created, changed or removed: neither in the case's own output folder nor among
  the inputs (so a partial output, or a temporary file left behind, fails the case).

In ``args`` and needles, ``{i}`` is the folder of broken inputs, ``{o}`` the case's empty output
folder and ``{root}`` the repository; a needle ``a|b`` asks for either. Runs as root too: an
unwritable output is a path under a regular file (``file.txt/out.hdf5``), which no one can
create.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from tests.conftest import DEFAULT_DEMO, ROOT

DEFAULT_VIDEO = ROOT / "demos" / "default.mp4"
DEFAULT_CAMERA = ROOT / "demos" / "default_camera.json"
SCENE = ROOT / "demos" / "scenes" / "real_straight.json"

#: A subprocess that takes longer than this is simulating: the check comes too late.
TIMEOUT_S = 120


# ------------------------------------------------------------------------------- broken inputs


def _copy_demo(folder: Path, name: str, edit) -> None:
    path = folder / name
    path.write_bytes(DEFAULT_DEMO.read_bytes())
    with h5py.File(path, "a") as f:
        edit(f, f["data/demo_1"])


def _replace(grp: h5py.Group, key: str, value: np.ndarray) -> None:
    del grp[key]
    grp.create_dataset(key, data=value)


def _move_target(f: h5py.File, grp: h5py.Group, shift_xy: tuple[float, float]) -> None:
    """Shift the whole target, and the box's start pose with it, by ``shift_xy`` metres."""
    poses = grp["target/poses"][()]
    poses[:, :2] += shift_xy
    _replace(grp, "target/poses", poses)
    info = json.loads(f["data"].attrs["env_info"])
    info["box_init_pose"][0] += shift_xy[0]
    info["box_init_pose"][1] += shift_xy[1]
    f["data"].attrs["env_info"] = json.dumps(info)


def _edit_env_info(f: h5py.File, edit) -> None:
    info = json.loads(f["data"].attrs["env_info"])
    edit(info)
    f["data"].attrs["env_info"] = json.dumps(info)


def _nan_pose(f, g):
    poses = g["target/poses"][()]
    poses[5, 1] = np.nan
    _replace(g, "target/poses", poses)


def _long_quat(f, g):
    poses = g["target/poses"][()]
    poses[7, 3:] *= 2.0
    _replace(g, "target/poses", poses)


def _as_result(f, g, states=None):
    g.attrs["kind"] = "imitation"
    if states is not None:
        _replace(g, "states", states)


def _shorten(f, g, n=6):
    for key in ("target/poses", "target/times", "states", "actions"):
        _replace(g, key, g[key][()][:n])


#: name -> edit(file, data/demo_1) of a copy of demos/default.hdf5
DEMO_EDITS = {
    # valid, 6 targets: imitate.py --method baseline runs it in ~2 s (for checks that come late)
    "tiny.hdf5": lambda f, g: _shorten(f, g),
    "no_target.hdf5": lambda f, g: g.__delitem__("target"),
    "no_demo.hdf5": lambda f, g: f["data"].__delitem__("demo_1"),
    "no_env_info.hdf5": lambda f, g: f["data"].attrs.__delitem__("env_info"),
    "poses_shape.hdf5": lambda f, g: _replace(g, "target/poses", g["target/poses"][()][:, :6]),
    "times_shape.hdf5": lambda f, g: _replace(g, "target/times", g["target/times"][()][:-3]),
    "states_shape.hdf5": lambda f, g: _replace(g, "states", g["states"][()][:, :5]),
    "nan_pose.hdf5": _nan_pose,
    "long_quat.hdf5": _long_quat,
    # the table is 1.2 m wide: 1 m along +y puts the box beyond its edge
    "far.hdf5": lambda f, g: _move_target(f, g, (0.0, 1.0)),
    # on the table, but ~1 m from the Panda's base (reach 0.3-0.7 m)
    "unreachable.hdf5": lambda f, g: _move_target(f, g, (0.45, 0.0)),
    "bad_scene.hdf5": lambda f, g: _edit_env_info(f, lambda i: i["scene"].update(box_size=[-0.2, 0.14, 0.12])),
    "bad_pusher.hdf5": lambda f, g: _edit_env_info(f, lambda i: i.update(pusher_friction=-0.5)),
    "result.hdf5": lambda f, g: _as_result(f, g),
    "result_states.hdf5": lambda f, g: _as_result(f, g, g["states"][()][:, :5]),
}

CAMERA = json.loads(DEFAULT_CAMERA.read_text())
#: name -> camera JSON object
CAMERAS = {
    "cam_no_fx.json": {k: v for k, v in CAMERA.items() if k != "fx"},
    "cam_no_tag_size.json": {k: v for k, v in CAMERA.items() if k != "tag_size_m"},
    "cam_fx0.json": {**CAMERA, "fx": 0.0},
    "cam_fy_neg.json": {**CAMERA, "fy": -579.4},
    "cam_fx_text.json": {**CAMERA, "fx": "579"},
    "cam_tag0.json": {**CAMERA, "tag_size_m": 0},
    "cam_tag_neg.json": {**CAMERA, "tag_size_m": -0.08},
    "cam_list.json": [CAMERA],
}

SCENE_DATA = json.loads(SCENE.read_text())
TAG = SCENE_DATA["tags"][0]
#: name -> scene JSON object
SCENES = {
    "scene_tag0.json": {**SCENE_DATA, "tags": [{**TAG, "size": 0.0}]},
    "scene_tag_neg.json": {**SCENE_DATA, "tags": [{**TAG, "size": -0.08}]},
    "scene_tag_face.json": {**SCENE_DATA, "tags": [{**TAG, "face": "top"}]},
    "scene_box0.json": {**SCENE_DATA, "box_size": [0.25, 0.0, 0.14]},
    "scene_box_neg.json": {**SCENE_DATA, "box_size": [-0.25, 0.16, 0.14]},
    "scene_box2.json": {**SCENE_DATA, "box_size": [0.25, 0.16]},
    "scene_box_text.json": {**SCENE_DATA, "box_size": "big"},
    "scene_unknown.json": {**SCENE_DATA, "colour": "red"},
    "scene_list.json": [SCENE_DATA],
}


@pytest.fixture(scope="session")
def inputs(tmp_path_factory) -> Path:
    """A folder of broken (and a few valid) inputs, shared by every case; never written to."""
    folder = tmp_path_factory.mktemp("bad_inputs")
    (folder / "empty.hdf5").write_bytes(b"")
    (folder / "empty.mp4").write_bytes(b"")
    (folder / "empty.json").write_bytes(b"")
    (folder / "text.hdf5").write_text("this is not an hdf5 file\n")
    (folder / "text.mp4").write_text("this is not a video\n")
    (folder / "text.json").write_text("fx = 600\n")
    demo_bytes = DEFAULT_DEMO.read_bytes()
    (folder / "cut.hdf5").write_bytes(demo_bytes[: len(demo_bytes) // 2])
    (folder / "cut.mp4").write_bytes(DEFAULT_VIDEO.read_bytes()[:20000])
    (folder / "file.txt").write_text("a regular file: nothing can be created under it\n")
    (folder / "exists.hdf5").write_bytes(demo_bytes)
    (folder / "exists.mp4").write_bytes(b"an existing video\n")
    for name, edit in DEMO_EDITS.items():
        _copy_demo(folder, name, edit)
    for name, data in {**CAMERAS, **SCENES}.items():
        (folder / name).write_text(json.dumps(data))
    (folder / "jobs_unknown.json").write_text(json.dumps({"jobs": [{"demo": str(DEFAULT_DEMO), "colour": 1}]}))
    (folder / "jobs_empty.json").write_text(json.dumps({"jobs": []}))
    done = folder / "done"  # a finished imitate.py output folder
    done.mkdir()
    for name in ("result.hdf5", "metrics.json", "trajectory.png"):
        (done / name).write_text("x")
    (folder / "dir.mp4").mkdir()  # a folder with a video's name
    (folder / "folder.hdf5").mkdir()  # a folder with a demo's name
    (folder / "bad_checkpoint").mkdir()
    (folder / "bad_checkpoint" / "checkpoint.h5").write_bytes(b"not a checkpoint")
    (folder / "curves").mkdir()  # make_curve_demos.py: the second of its two demos exists
    (folder / "curves" / "arc90.hdf5").write_bytes(b"existing")
    return folder


def snapshot(*folders: Path) -> dict[str, tuple[int, int]]:
    """Every file and folder under ``folders``: path -> (size, mtime_ns)."""
    out = {}
    for folder in folders:
        for dirpath, dirnames, filenames in os.walk(folder):
            for name in dirnames + filenames:
                p = Path(dirpath) / name
                st = p.lstat()
                out[str(p)] = (st.st_size if p.is_file() else 0, st.st_mtime_ns)
    return out


# ----------------------------------------------------------------------------------- the table

IMITATE = "imitate.py"
V2D = "video_to_demo.py"
PLAYBACK = "playback.py"
EXPORT = "export_dataset.py"
STUDY = "study.py"
CURVES = "make_curve_demos.py"
SYNTH = "make_synthetic_demo.py"
BATCH = "batch_imitate.py"

IM = "--out {o}/run --no-progress"  # imitate.py: the output folder
VIDEO_ARGS = "--camera {root}/demos/default_camera.json --out {o}/demo.hdf5"
VIDEO = "{root}/demos/default.mp4"
ST = "--methods baseline --seeds 0 --out {o}/study"
BA = "--method baseline --seed 0 --serial --no-progress --out {o}/batch"


def case(script: str, name: str, args: str, *needles: str):
    return pytest.param(script, args, needles, id=f"{script[:-3]}-{name}")


CASES = [
    # --- imitate.py: the demo
    case(IMITATE, "demo-missing", "--demo {i}/nope.hdf5 " + IM, "nope.hdf5", "not found"),
    case(IMITATE, "demo-empty", "--demo {i}/empty.hdf5 " + IM, "empty.hdf5", "not an hdf5"),
    case(IMITATE, "demo-text", "--demo {i}/text.hdf5 " + IM, "text.hdf5", "not an hdf5"),
    case(IMITATE, "demo-truncated", "--demo {i}/cut.hdf5 " + IM, "cut.hdf5", "truncated"),
    case(IMITATE, "demo-is-folder", "--demo {i} " + IM, "{i}", "not found"),
    case(IMITATE, "demo-no-target", "--demo {i}/no_target.hdf5 " + IM, "no_target.hdf5", "target/poses"),
    case(IMITATE, "demo-no-group", "--demo {i}/no_demo.hdf5 " + IM, "no_demo.hdf5", "data/demo_1"),
    case(IMITATE, "demo-no-env-info", "--demo {i}/no_env_info.hdf5 " + IM, "no_env_info.hdf5", "env_info"),
    case(IMITATE, "poses-shape", "--demo {i}/poses_shape.hdf5 " + IM, "poses_shape.hdf5", "target/poses", "shape"),
    case(IMITATE, "times-shape", "--demo {i}/times_shape.hdf5 " + IM, "times_shape.hdf5", "target/times"),
    case(IMITATE, "pose-nan", "--demo {i}/nan_pose.hdf5 " + IM, "nan_pose.hdf5", "NaN"),
    case(IMITATE, "quat-not-unit", "--demo {i}/long_quat.hdf5 " + IM, "long_quat.hdf5", "non-unit quaternion"),
    case(IMITATE, "scene-box-negative", "--demo {i}/bad_scene.hdf5 " + IM, "bad_scene.hdf5", "box_size"),
    case(IMITATE, "env-info-pusher-friction", "--demo {i}/bad_pusher.hdf5 " + IM, "bad_pusher.hdf5",
         "pusher_friction", "≥ 0"),
    case(IMITATE, "target-off-table", "--demo {i}/far.hdf5 " + IM, "far.hdf5", "table"),
    case(IMITATE, "target-unreachable", "--demo {i}/unreachable.hdf5 " + IM, "unreachable.hdf5", "reach"),
    # --- imitate.py: options and the output folder
    case(IMITATE, "samples-0", "--samples 0 " + IM, "--samples"),
    case(IMITATE, "samples-text", "--samples many " + IM, "--samples", "integer"),
    case(IMITATE, "w-v-negative", "--w-v -1 " + IM, "--w-v", "≥ 0"),
    case(IMITATE, "force-cost-nan", "--force-cost nan " + IM, "--force-cost", "≥ 0"),
    case(IMITATE, "pusher-friction-negative", "--pusher-friction -0.1 " + IM, "--pusher-friction", "≥ 0"),
    case(IMITATE, "workers-0", "--workers 0 " + IM, "--workers"),
    case(IMITATE, "mpc-horizon-0", "--mpc-horizon 0 " + IM, "--mpc-horizon", "at least 1"),
    case(IMITATE, "mpc-decay-1", "--mpc-decay 1 " + IM, "--mpc-decay", "[0, 1)"),
    case(IMITATE, "mpc-contact-weight-negative", "--mpc-contact-weight -1 " + IM, "--mpc-contact-weight", "≥ 0"),
    case(IMITATE, "switch-keep-angle-45", "--switch-keep-angle 45 " + IM, "--switch-keep-angle", "above 45"),
    case(IMITATE, "switch-place-gain-2", "--switch-place-gain 2 " + IM, "--switch-place-gain", "[0, 1]"),
    case(IMITATE, "switch-end-radius-negative", "--switch-end-radius -1 " + IM, "--switch-end-radius", "≥ 0"),
    case(IMITATE, "checkpoint-every-negative", "--checkpoint-every -1 " + IM, "--checkpoint-every", "≥ 0"),
    case(IMITATE, "checkpoint-every-nan", "--checkpoint-every nan " + IM, "--checkpoint-every", "≥ 0"),
    case(IMITATE, "method-unknown", "--method magic " + IM, "--method", "magic"),
    case(IMITATE, "gap-unknown", "--gap huge " + IM, "--gap", "huge"),
    case(IMITATE, "option-unknown", "--bogus " + IM, "--bogus"),
    case(IMITATE, "out-folder-missing", "--out {o}/no/run --no-progress", "{o}/no/run", "does not exist"),
    case(IMITATE, "out-under-file", "--out {i}/file.txt/run --no-progress", "file.txt"),
    case(IMITATE, "out-is-file", "--out {i}/file.txt --no-progress", "file.txt"),
    case(IMITATE, "source-video-missing", "--demo {i}/tiny.hdf5 --method baseline --video --source-video "
         "{i}/nope.mp4 " + IM, "nope.mp4", "not found"),
    case(IMITATE, "source-video-without-video", "--demo {i}/tiny.hdf5 --method baseline --source-video "
         "{root}/demos/default.mp4 " + IM, "--source-video"),
    case(IMITATE, "out-holds-results", "--out {i}/done --no-progress", "done", "already holds results"),
    case(IMITATE, "resume-bad-checkpoint", "--out {i}/bad_checkpoint --resume --no-progress",
         "checkpoint.h5", "checkpoint"),
    # --- video_to_demo.py: the video
    case(V2D, "video-missing", "{i}/nope.mp4 " + VIDEO_ARGS, "nope.mp4", "not found"),
    case(V2D, "video-empty", "{i}/empty.mp4 " + VIDEO_ARGS, "empty.mp4"),
    case(V2D, "video-text", "{i}/text.mp4 " + VIDEO_ARGS, "text.mp4"),
    case(V2D, "video-truncated", "{i}/cut.mp4 " + VIDEO_ARGS, "cut.mp4"),
    case(V2D, "video-is-folder", "{i} " + VIDEO_ARGS, "{i}"),
    # --- video_to_demo.py: the camera file
    case(V2D, "camera-missing", VIDEO + " --camera {i}/nope.json --out {o}/demo.hdf5", "nope.json", "not found"),
    case(V2D, "camera-empty", VIDEO + " --camera {i}/empty.json --out {o}/demo.hdf5", "empty.json", "JSON|empty"),
    case(V2D, "camera-not-json", VIDEO + " --camera {i}/text.json --out {o}/demo.hdf5", "text.json", "JSON"),
    case(V2D, "camera-list", VIDEO + " --camera {i}/cam_list.json --out {o}/demo.hdf5", "cam_list.json", "object"),
    case(V2D, "camera-no-fx", VIDEO + " --camera {i}/cam_no_fx.json --out {o}/demo.hdf5", "cam_no_fx.json", "fx"),
    case(V2D, "camera-no-tag-size", VIDEO + " --camera {i}/cam_no_tag_size.json --out {o}/demo.hdf5",
         "cam_no_tag_size.json", "tag_size_m|tag size"),
    case(V2D, "camera-fx-zero", VIDEO + " --camera {i}/cam_fx0.json --out {o}/demo.hdf5", "cam_fx0.json", "fx"),
    case(V2D, "camera-fy-negative", VIDEO + " --camera {i}/cam_fy_neg.json --out {o}/demo.hdf5",
         "cam_fy_neg.json", "fy"),
    case(V2D, "camera-fx-text", VIDEO + " --camera {i}/cam_fx_text.json --out {o}/demo.hdf5",
         "cam_fx_text.json", "fx"),
    case(V2D, "camera-tag-size-zero", VIDEO + " --camera {i}/cam_tag0.json --out {o}/demo.hdf5",
         "cam_tag0.json", "tag_size_m"),
    case(V2D, "camera-tag-size-negative", VIDEO + " --camera {i}/cam_tag_neg.json --out {o}/demo.hdf5",
         "cam_tag_neg.json", "tag_size_m"),
    # --- video_to_demo.py: the scene file
    case(V2D, "scene-missing", VIDEO + " --scene {i}/nope.json " + VIDEO_ARGS, "nope.json", "not found"),
    case(V2D, "scene-not-json", VIDEO + " --scene {i}/text.json " + VIDEO_ARGS, "text.json", "JSON"),
    case(V2D, "scene-list", VIDEO + " --scene {i}/scene_list.json " + VIDEO_ARGS, "scene_list.json", "object"),
    case(V2D, "scene-tag-size-zero", VIDEO + " --scene {i}/scene_tag0.json " + VIDEO_ARGS,
         "scene_tag0.json", "tag size"),
    case(V2D, "scene-tag-size-negative", VIDEO + " --scene {i}/scene_tag_neg.json " + VIDEO_ARGS,
         "scene_tag_neg.json", "tag size"),
    case(V2D, "scene-tag-face", VIDEO + " --scene {i}/scene_tag_face.json " + VIDEO_ARGS,
         "scene_tag_face.json", "face"),
    case(V2D, "scene-box-zero", VIDEO + " --scene {i}/scene_box0.json " + VIDEO_ARGS, "scene_box0.json", "box_size"),
    case(V2D, "scene-box-negative", VIDEO + " --scene {i}/scene_box_neg.json " + VIDEO_ARGS,
         "scene_box_neg.json", "box_size"),
    case(V2D, "scene-box-two-values", VIDEO + " --scene {i}/scene_box2.json " + VIDEO_ARGS,
         "scene_box2.json", "box_size"),
    case(V2D, "scene-box-text", VIDEO + " --scene {i}/scene_box_text.json " + VIDEO_ARGS,
         "scene_box_text.json", "box_size"),
    case(V2D, "scene-unknown-field", VIDEO + " --scene {i}/scene_unknown.json " + VIDEO_ARGS,
         "scene_unknown.json", "colour"),
    # --- video_to_demo.py: the output
    case(V2D, "out-folder-missing", VIDEO + " --camera {root}/demos/default_camera.json --out {o}/no/demo.hdf5",
         "{o}/no/demo.hdf5", "does not exist"),
    case(V2D, "out-under-file", VIDEO + " --camera {root}/demos/default_camera.json --out {i}/file.txt/demo.hdf5",
         "file.txt"),
    case(V2D, "out-exists", VIDEO + " --camera {root}/demos/default_camera.json --out {i}/exists.hdf5",
         "exists.hdf5", "exists"),
    case(V2D, "out-is-folder", VIDEO + " --camera {root}/demos/default_camera.json --out {i}/done --force",
         "done", "folder"),
    case(V2D, "camera-option-missing", VIDEO + " --out {o}/demo.hdf5", "--camera"),
    # --- playback.py
    case(PLAYBACK, "demo-missing", "{i}/nope.hdf5", "nope.hdf5", "not found"),
    case(PLAYBACK, "demo-empty", "{i}/empty.hdf5", "empty.hdf5", "not an hdf5"),
    case(PLAYBACK, "demo-text", "{i}/text.hdf5", "text.hdf5", "not an hdf5"),
    case(PLAYBACK, "demo-truncated", "{i}/cut.hdf5", "cut.hdf5", "truncated"),
    case(PLAYBACK, "demo-no-target", "{i}/no_target.hdf5", "no_target.hdf5", "target/poses"),
    case(PLAYBACK, "poses-shape", "{i}/poses_shape.hdf5", "poses_shape.hdf5", "target/poses"),
    case(PLAYBACK, "pose-nan", "{i}/nan_pose.hdf5", "nan_pose.hdf5", "NaN"),
    case(PLAYBACK, "quat-not-unit", "{i}/long_quat.hdf5", "long_quat.hdf5", "quaternion"),
    case(PLAYBACK, "states-shape", "{i}/states_shape.hdf5", "states_shape.hdf5", "states"),
    case(PLAYBACK, "scene-box-negative", "{i}/bad_scene.hdf5", "bad_scene.hdf5", "box_size"),
    case(PLAYBACK, "env-info-pusher-friction", "{i}/bad_pusher.hdf5", "bad_pusher.hdf5", "pusher_friction"),
    case(PLAYBACK, "video-folder-missing", "{root}/demos/default.hdf5 --video {o}/no/run.mp4",
         "{o}/no/run.mp4", "does not exist"),
    case(PLAYBACK, "video-under-file", "{root}/demos/default.hdf5 --video {i}/file.txt/run.mp4", "file.txt"),
    case(PLAYBACK, "video-not-mp4", "{root}/demos/default.hdf5 --video {o}/run.avi", "run.avi", ".mp4"),
    case(PLAYBACK, "video-exists", "{root}/demos/default.hdf5 --video {i}/exists.mp4", "exists.mp4", "exists"),
    case(PLAYBACK, "video-is-folder", "{root}/demos/default.hdf5 --video {i}/dir.mp4 --force", "dir.mp4", "folder"),
    case(PLAYBACK, "video-bad-demo", "{i}/nan_pose.hdf5 --video {o}/run.mp4", "nan_pose.hdf5", "NaN"),
    case(PLAYBACK, "width-0", "{root}/demos/default.hdf5 --video {o}/run.mp4 --width 0", "--width"),
    case(PLAYBACK, "camera-without-video", "{root}/demos/default.hdf5 --camera frontview", "--camera"),
    case(PLAYBACK, "camera-unknown", "{root}/demos/default.hdf5 --video {o}/run.mp4 --camera nocam",
         "--camera", "nocam"),
    # --- export_dataset.py
    case(EXPORT, "result-missing", "{i}/nope.hdf5 --out {o}/ds.hdf5", "nope.hdf5", "not found"),
    case(EXPORT, "result-empty", "{i}/empty.hdf5 --out {o}/ds.hdf5", "empty.hdf5", "not an hdf5"),
    case(EXPORT, "result-text", "{i}/text.hdf5 --out {o}/ds.hdf5", "text.hdf5", "not an hdf5"),
    case(EXPORT, "result-truncated", "{i}/cut.hdf5 --out {o}/ds.hdf5", "cut.hdf5", "truncated"),
    case(EXPORT, "result-no-target", "{i}/no_target.hdf5 --out {o}/ds.hdf5", "no_target.hdf5", "target/poses"),
    case(EXPORT, "result-pose-nan", "{i}/nan_pose.hdf5 --out {o}/ds.hdf5", "nan_pose.hdf5", "NaN"),
    case(EXPORT, "not-a-result", "{root}/demos/default.hdf5 --out {o}/ds.hdf5", "default.hdf5",
         "not an imitation result"),
    case(EXPORT, "result-states-shape", "{i}/result.hdf5 {i}/result_states.hdf5 --out {o}/ds.hdf5",
         "result_states.hdf5", "states"),
    case(EXPORT, "result-twice", "{i}/result.hdf5 {i}/result.hdf5 --out {o}/ds.hdf5", "result.hdf5", "twice"),
    case(EXPORT, "out-folder-missing", "{i}/result.hdf5 --out {o}/no/ds.hdf5", "{o}/no/ds.hdf5", "does not exist"),
    case(EXPORT, "out-under-file", "{i}/result.hdf5 --out {i}/file.txt/ds.hdf5", "file.txt"),
    case(EXPORT, "out-exists", "{i}/result.hdf5 --out {i}/exists.hdf5", "exists.hdf5", "exists"),
    case(EXPORT, "out-is-folder", "{i}/result.hdf5 --out {i}/done --force", "done", "folder"),
    case(EXPORT, "valid-ratio", "{i}/result.hdf5 --out {o}/ds.hdf5 --valid-ratio 1.5", "--valid-ratio"),
    case(EXPORT, "image-size-0", "{i}/result.hdf5 --out {o}/ds.hdf5 --images --image-size 0", "--image-size"),
    case(EXPORT, "camera-without-images", "{i}/result.hdf5 --out {o}/ds.hdf5 --camera agentview", "--camera"),
    case(EXPORT, "camera-unknown", "{i}/result.hdf5 --out {o}/ds.hdf5 --images --camera nocam", "--camera", "nocam"),
    # --- study.py
    case(STUDY, "demo-missing", "--demos {i}/nope.hdf5 " + ST, "nope.hdf5", "not found"),
    case(STUDY, "demo-text", "--demos {i}/text.hdf5 " + ST, "text.hdf5", "not an hdf5"),
    case(STUDY, "pose-nan", "--demos {i}/nan_pose.hdf5 " + ST, "nan_pose.hdf5", "NaN"),
    case(STUDY, "second-demo-bad", "--demos {root}/demos/default.hdf5 {i}/no_target.hdf5 " + ST,
         "no_target.hdf5", "target/poses"),
    case(STUDY, "target-unreachable", "--demos {i}/unreachable.hdf5 " + ST, "unreachable.hdf5", "reach"),
    case(STUDY, "samples-0", "--samples 0 " + ST, "--samples"),
    case(STUDY, "method-unknown", "--demos {root}/demos/default.hdf5 --methods magic --out {o}/study",
         "--method", "magic"),
    case(STUDY, "gap-unknown", "--gap huge " + ST, "--gap", "huge"),
    case(STUDY, "start-moved-off-table", "--demos {root}/demos/default.hdf5 --start-offset 900 0 0 " + ST,
         "default.hdf5", "start", "leaves the table"),
    case(STUDY, "start-moved-onto-rod", "--demos {root}/demos/default.hdf5 --start-offset 0 150 0 " + ST,
         "default.hdf5", "start moved", "would knock it"),
    case(STUDY, "pusher-friction-nan", "--pusher-friction nan " + ST, "--pusher-friction", "≥ 0"),
    case(STUDY, "switch-lookahead-0", "--switch-lookahead 0 " + ST, "--switch-lookahead", "at least 1"),
    case(STUDY, "switch-keep-angle-180", "--switch-keep-angle 180 " + ST, "--switch-keep-angle", "below 180"),
    case(STUDY, "switch-place-gain-negative", "--switch-place-gain -0.5 " + ST, "--switch-place-gain", "[0, 1]"),
    case(STUDY, "switch-end-radius-nan", "--switch-end-radius nan " + ST, "--switch-end-radius", "≥ 0"),
    case(STUDY, "out-under-file", "--methods baseline --seeds 0 --out {i}/file.txt/study", "file.txt"),
    case(STUDY, "out-is-file", "--methods baseline --seeds 0 --out {i}/file.txt", "file.txt"),
    case(STUDY, "name-with-folder", "--name sub/table " + ST, "--name"),
    # --- make_curve_demos.py
    case(CURVES, "out-dir-missing", "--out-dir {o}/no", "{o}/no", "does not exist"),
    case(CURVES, "out-dir-is-file", "--out-dir {i}/file.txt", "file.txt"),
    case(CURVES, "out-exists", "--out-dir {i}/curves", "arc90.hdf5", "exists"),
    case(CURVES, "option-unknown", "--out-dir {o} --bogus", "--bogus"),
    # --- make_synthetic_demo.py
    case(SYNTH, "out-folder-missing", "--out {o}/no/demo.hdf5", "{o}/no/demo.hdf5", "does not exist"),
    case(SYNTH, "out-under-file", "--out {i}/file.txt/demo.hdf5", "file.txt"),
    case(SYNTH, "out-exists", "--out {i}/exists.hdf5", "exists.hdf5", "exists"),
    case(SYNTH, "out-option-missing", "", "--out"),
    case(SYNTH, "out-not-hdf5", "--out {o}/demo.mp4", "demo.mp4", ".hdf5"),
    case(SYNTH, "out-is-folder", "--out {i}/done --force", "done", ".hdf5"),
    case(SYNTH, "out-is-folder-hdf5", "--out {i}/folder.hdf5 --force", "folder.hdf5", "folder"),
    case(SYNTH, "seed-text", "--out {o}/demo.hdf5 --seed abc", "--seed"),
    # --- batch_imitate.py
    case(BATCH, "demo-missing", "--demo {i}/nope.hdf5 " + BA, "nope.hdf5", "not found"),
    case(BATCH, "demo-text", "--demo {i}/text.hdf5 " + BA, "text.hdf5", "not an hdf5"),
    case(BATCH, "pose-nan", "--demo {i}/nan_pose.hdf5 " + BA, "nan_pose.hdf5", "NaN"),
    case(BATCH, "target-unreachable", "--demo {i}/unreachable.hdf5 " + BA, "unreachable.hdf5", "reach"),
    case(BATCH, "jobs-missing", "--jobs {i}/nope.json --serial --out {o}/batch", "nope.json", "not found"),
    case(BATCH, "jobs-empty", "--jobs {i}/empty.json --serial --out {o}/batch", "empty.json"),
    case(BATCH, "jobs-not-json", "--jobs {i}/text.json --serial --out {o}/batch", "text.json", "JSON"),
    case(BATCH, "jobs-no-jobs", "--jobs {i}/jobs_empty.json --serial --out {o}/batch", "jobs_empty.json", "jobs"),
    case(BATCH, "jobs-unknown-key", "--jobs {i}/jobs_unknown.json --serial --out {o}/batch",
         "jobs_unknown.json", "colour"),
    case(BATCH, "samples-0", "--samples 0 " + BA, "--samples"),
    case(BATCH, "switch-lookahead-text", "--switch-lookahead two " + BA, "--switch-lookahead"),
    case(BATCH, "mpc-horizon-text", "--mpc-horizon ten " + BA, "--mpc-horizon"),
    case(BATCH, "mpc-decay-text", "--mpc-decay fast " + BA, "--mpc-decay"),
    case(BATCH, "mpc-contact-weight-text", "--mpc-contact-weight heavy " + BA, "--mpc-contact-weight"),
    case(BATCH, "switch-keep-angle-text", "--switch-keep-angle wide " + BA, "--switch-keep-angle"),
    case(BATCH, "switch-place-gain-text", "--switch-place-gain half " + BA, "--switch-place-gain"),
    case(BATCH, "method-unknown", "--method magic --seed 0 --serial --out {o}/batch", "--method", "magic"),
    case(BATCH, "gap-unknown", "--gap huge " + BA, "--gap", "huge"),
    case(BATCH, "out-folder-missing", "--method baseline --seed 0 --serial --out {o}/no/batch",
         "{o}/no/batch", "does not exist"),
    case(BATCH, "out-is-file", "--method baseline --seed 0 --serial --out {i}/file.txt", "file.txt"),
    case(BATCH, "out-under-file", "--method baseline --seed 0 --serial --out {i}/file.txt/batch", "file.txt"),
]


@pytest.mark.parametrize("script,args,needles", CASES)
def test_bad_input(script, args, needles, inputs, tmp_path):
    fill = {"i": inputs, "o": tmp_path, "root": ROOT}
    argv = [a.format(**fill) for a in args.split()]
    before = snapshot(inputs, tmp_path)
    env = {**os.environ, "MUJOCO_GL": "egl", "OPENBLAS_NUM_THREADS": "1"}
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / script), *argv], capture_output=True, text=True,
                          env=env, timeout=TIMEOUT_S, cwd=tmp_path)
    seconds = time.perf_counter() - start
    assert proc.returncode == 2, f"exit {proc.returncode} after {seconds:.1f} s\n{proc.stderr[-3000:]}"
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr[-3000:]
    for needle in needles:  # "a|b": either
        assert any(n.format(**fill) in lines[0] for n in needle.split("|")), (needle, lines[0])
    after = snapshot(inputs, tmp_path)
    assert after == before, (f"files created, changed or removed: "
                             f"{sorted(set(after.items()) ^ set(before.items()))}")
