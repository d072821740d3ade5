#!/usr/bin/env python
"""Turn a video of a tagged box being pushed into a PushBox demo (hdf5).

    python scripts/video_to_demo.py VIDEO --camera CAMERA --out DEMO.hdf5
        [--scene SCENE.json] [--layout LAYOUT.json] [--motion auto|planar|full]
        [--tag-size M] [--tag-id N] [--fps F] [--preview PREVIEW.mp4] [--plot PLOT.png]

Finds every tag of the box (the layout: --layout, else the scene's tags) in every frame, fuses
them into one box pose per frame, smooths the clip (planar x, y, yaw when the data support it),
takes the motion relative to the box's resting start, resamples it to the control frequency,
places it on the robot's table and writes a robosuite-style demo with the target trajectory, the
raw detections and the extraction's figures. CAMERA: the project's JSON, an OpenCV calibration
file (YAML/XML) or a ROS camera_info YAML (then --tag-size/--tag-id or the layout give the tag).
--preview writes the video annotated with the tags, the fused box and the quality per frame;
--plot the trajectory and the detection quality over time. All outputs are written whole or not
at all.
"""

from __future__ import annotations

import os
import sys
import warnings
from contextlib import ExitStack
from pathlib import Path

# The project's matrices are 7x7: threaded BLAS only adds overhead (and steals the other core).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from robosuite_push.cli import ArgumentParser, non_negative_int, positive_int, run  # noqa: E402


def positive_float(text: str) -> float:
    import argparse
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def check_output(path: Path | None, suffix: str | None, force: bool, option: str) -> None:
    """Refuse an output that cannot be written, before any work is done."""
    from robosuite_push.errors import InputError

    if path is None:
        return
    if suffix and path.suffix.lower() != suffix:
        raise InputError(f"{path}: {option} must be a {suffix} file")
    if path.is_dir():
        raise InputError(f"{path}: is a folder")
    if not path.parent.is_dir():
        raise InputError(f"{path}: folder {path.parent} does not exist")
    if path.exists() and not force:
        raise InputError(f"{path}: exists (use --force to overwrite)")


def main() -> int:
    parser = ArgumentParser(prog="video_to_demo.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("video", help="the video file (any format OpenCV decodes), or a folder of frames (images)")
    parser.add_argument("--camera", required=True,
                        help="camera intrinsics: project JSON, OpenCV calibration YAML/XML or ROS camera_info YAML")
    parser.add_argument("--out", required=True, help="demo file to write (.hdf5)")
    parser.add_argument("--scene", help="scene JSON: box size, mass, friction, tags (default: built-in)")
    parser.add_argument("--layout", help="box layout JSON: box_size and the tags on its faces (default: the scene's tags)")
    parser.add_argument("--motion", choices=("auto", "planar", "full"), default="auto",
                        help="motion model: planar (x, y, yaw), full (6 DoF) or auto (planar when the data support it)")
    parser.add_argument("--tag-size", type=positive_float, help="tag size (edge of the black square, m), overriding "
                        "the camera file's (OpenCV/ROS camera files have none: then this, else the layout's first tag)")
    parser.add_argument("--tag-id", type=non_negative_int, help="id of the box's top tag, overriding the camera file's")
    parser.add_argument("--fps", type=positive_float,
                        help="frame rate, overriding the camera file's and the video's (a folder of frames has none)")
    parser.add_argument("--max-gap", type=positive_int, default=5,
                        help="longest run of frames without any tag of the box that is bridged (5)")
    parser.add_argument("--heading", type=float, default=90.0, help="world direction of the push, degrees (90)")
    parser.add_argument("--preview", help="also write the annotated video here (.mp4)")
    parser.add_argument("--plot", help="also plot the trajectory and the detection quality here (.png)")
    parser.add_argument("--force", action="store_true", help="overwrite existing output files")
    args = parser.parse_args()

    from dataclasses import replace

    from robosuite_push.config import SceneConfig
    from robosuite_push.demo.io import write_demo
    from robosuite_push.demo.make import demo_from_video
    from robosuite_push.demo.placement import Placement
    from robosuite_push.errors import InputError
    from robosuite_push.outputs.files import atomic_path
    from robosuite_push.vision.extract import extract_trajectory
    from robosuite_push.vision.layout import load_layout

    out = Path(args.out)
    preview = Path(args.preview) if args.preview else None
    plot = Path(args.plot) if args.plot else None
    check_output(out, None, args.force, "--out")
    check_output(preview, ".mp4", args.force, "--preview")
    check_output(plot, ".png", args.force, "--plot")
    if len({p.resolve() for p in (out, preview, plot) if p is not None}) < sum(p is not None for p in (out, preview, plot)):
        raise InputError("--out, --preview and --plot must be different files")

    scene = SceneConfig.load(args.scene) if args.scene else SceneConfig()
    layout = None
    if args.layout:
        layout = load_layout(args.layout, box_size=scene.box_size)
        if not args.scene:  # the layout's box is the box
            scene = replace(scene, box_size=layout.box_size, tags=layout.tags)
    notes: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if layout is not None and tuple(layout.box_size) != tuple(scene.box_size):
            warnings.warn(f"{args.layout}: its box_size {list(layout.box_size)} differs from the scene's "
                          f"{list(scene.box_size)}; the layout's is used to find the box")
        traj = extract_trajectory(args.video, args.camera, scene, layout=layout, motion=args.motion,
                                  max_gap_frames=args.max_gap, tag_size_m=args.tag_size, tag_id=args.tag_id,
                                  fps=args.fps)
        demo = demo_from_video(args.video, args.camera, scene, Placement(heading_deg=args.heading), trajectory=traj)
        with ExitStack() as stack:  # every output complete, or none
            if preview is not None:
                from robosuite_push.vision.report import write_preview

                write_preview(args.video, traj, stack.enter_context(atomic_path(preview)))
            if plot is not None:
                from robosuite_push.vision.report import plot_trajectory

                plot_trajectory(traj, stack.enter_context(atomic_path(plot)))
            write_demo(stack.enter_context(atomic_path(out)), demo)
        here = str(Path(__file__).resolve().parents[1] / "robosuite_push")
        notes = [f"{Path(sys.argv[0]).name}: warning: {w.message}" for w in caught
                 if issubclass(w.category, UserWarning) and (str(w.filename).startswith(here) or w.filename == __file__)]
    for note in notes:
        print(note, file=sys.stderr)
    a = demo.attrs
    counts = ", ".join(f"{t}: {n}" for t, n in a["tag_frames"].items())
    print(f"{out}: {len(demo.target_poses)} targets over {demo.duration:.2f} s from {a['video_name']} "
          f"(tag {a['tag_id']} in {a['frames_detected']}/{a['video_frames']} frames; box seen in "
          f"{a['frames_box_seen']}; frames per tag {counts}; {traj.mode} motion, {traj.rest_frames} resting "
          f"frames as the reference, {traj.smoother['outlier_frames']} outlier frames)")
    for extra in (preview, plot):
        if extra is not None:
            print(f"wrote {extra}")
    return 0


if __name__ == "__main__":
    run(main)
