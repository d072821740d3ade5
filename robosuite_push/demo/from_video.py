"""The video → demo stage as the command line runs it, shared by ``scripts/video_to_demo.py`` and
``scripts/imitate.py --from-video``: its options, the scene and layout files, the extraction
(:func:`~robosuite_push.demo.make.demo_from_video`) and the warnings worth showing.
"""

from __future__ import annotations

import argparse
import math
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

from robosuite_push.cli import non_negative_int, positive_int
from robosuite_push.demo.io import Demo

#: The stage's options (besides the video and the output), by their ``argparse`` dest.
VIDEO_OPTIONS = ("scene", "layout", "motion", "tag_size", "tag_id", "fps", "max_gap", "heading")


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def add_video_options(parser: argparse.ArgumentParser, camera_required: bool = True) -> None:
    """``--camera`` and the stage's other options (:data:`VIDEO_OPTIONS`), with no defaults that
    would hide whether they were given (``motion``, ``max_gap`` and ``heading`` default in
    :func:`video_demo`)."""
    parser.add_argument("--camera", required=camera_required,
                        help="camera intrinsics: project JSON, OpenCV calibration YAML/XML or ROS camera_info YAML")
    parser.add_argument("--scene", help="scene JSON: box size, mass, friction, tags (default: built-in)")
    parser.add_argument("--layout", help="box layout JSON: box_size and the tags on its faces (default: the scene's tags)")
    parser.add_argument("--motion", choices=("auto", "planar", "full"),
                        help="motion model: planar (x, y, yaw), full (6 DoF) or auto (planar when the data support it; "
                             "the default)")
    parser.add_argument("--tag-size", type=positive_float, help="tag size (edge of the black square, m), overriding "
                        "the camera file's (OpenCV/ROS camera files have none: then this, else the layout's first tag)")
    parser.add_argument("--tag-id", type=non_negative_int, help="id of the box's top tag, overriding the camera file's")
    parser.add_argument("--fps", type=positive_float,
                        help="frame rate, overriding the camera file's and the video's (a folder of frames has none)")
    parser.add_argument("--max-gap", type=positive_int,
                        help="longest run of frames without any tag of the box that is bridged (5)")
    parser.add_argument("--heading", type=float, help="world direction of the push, degrees (90)")


def given_video_options(args: argparse.Namespace) -> list[str]:
    """The stage's options given on the command line (as ``--name``), ``--camera`` included."""
    names = ("camera",) + VIDEO_OPTIONS
    return ["--" + n.replace("_", "-") for n in names if getattr(args, n, None) is not None]


@dataclass
class VideoDemo:
    """What the stage made: the demo, the extracted trajectory and the warnings to print."""

    demo: Demo
    trajectory: object
    notes: list[str]

    def summary(self, out: Path | str) -> str:
        """One line on what ``out`` holds (targets, duration, detections, motion)."""
        a, traj = self.demo.attrs, self.trajectory
        counts = ", ".join(f"{t}: {n}" for t, n in a["tag_frames"].items())
        return (f"{out}: {len(self.demo.target_poses)} targets over {self.demo.duration:.2f} s from {a['video_name']} "
                f"(tag {a['tag_id']} in {a['frames_detected']}/{a['video_frames']} frames; box seen in "
                f"{a['frames_box_seen']}; frames per tag {counts}; {traj.mode} motion, {traj.rest_frames} resting "
                f"frames as the reference, {traj.smoother['outlier_frames']} outlier frames)")


def video_demo(video: str | Path, args: argparse.Namespace, prog: str) -> VideoDemo:
    """Run the stage on ``video`` with the options in ``args`` (see :func:`add_video_options`).

    ``prog`` prefixes the warnings (``video_to_demo.py: warning: ...``); only the project's own
    warnings are kept (not the libraries').

    Raises:
        InputError: a bad video, camera, scene or layout file, or a path the Panda cannot push.
    """
    from robosuite_push.config import SceneConfig
    from robosuite_push.demo.make import demo_from_video
    from robosuite_push.demo.placement import Placement
    from robosuite_push.vision.extract import extract_trajectory
    from robosuite_push.vision.layout import load_layout

    scene = SceneConfig.load(args.scene) if args.scene else SceneConfig()
    layout = None
    if args.layout:
        layout = load_layout(args.layout, box_size=scene.box_size)
        if not args.scene:  # the layout's box is the box
            scene = replace(scene, box_size=layout.box_size, tags=layout.tags)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if layout is not None and tuple(layout.box_size) != tuple(scene.box_size):
            warnings.warn(f"{args.layout}: its box_size {list(layout.box_size)} differs from the scene's "
                          f"{list(scene.box_size)}; the layout's is used to find the box")
        traj = extract_trajectory(video, args.camera, scene, layout=layout, motion=args.motion or "auto",
                                  max_gap_frames=args.max_gap or 5, tag_size_m=args.tag_size, tag_id=args.tag_id,
                                  fps=args.fps)
        heading = 90.0 if args.heading is None else args.heading
        demo = demo_from_video(video, args.camera, scene, Placement(heading_deg=heading), trajectory=traj)
    here = str(Path(__file__).resolve().parents[1])
    notes = [f"{prog}: warning: {w.message}" for w in caught
             if issubclass(w.category, UserWarning) and str(w.filename).startswith(here)]
    return VideoDemo(demo, traj, notes)
