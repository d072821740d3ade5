#!/usr/bin/env python
"""Turn a video of a tagged box being pushed into a PushBox demo (hdf5).

    python scripts/video_to_demo.py VIDEO --camera CAMERA.json --out DEMO.hdf5 [--scene SCENE.json]

Detects the AprilTag in every frame, computes the box's motion (report, eq. 1), resamples it to
the control frequency, places it on the robot's table and writes a robosuite-style demo with
the target trajectory and the raw detections.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

# The project's matrices are 7x7: threaded BLAS only adds overhead (and steals the other core).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from robosuite_push.cli import ArgumentParser, run  # noqa: E402


def main() -> int:
    parser = ArgumentParser(prog="video_to_demo.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("video", help="the video file (any format OpenCV decodes)")
    parser.add_argument("--camera", required=True, help="camera intrinsics JSON (fx, fy, cx, cy, ...)")
    parser.add_argument("--out", required=True, help="demo file to write (.hdf5)")
    parser.add_argument("--scene", help="scene JSON: box size, mass, friction, tags (default: built-in)")
    parser.add_argument("--heading", type=float, default=90.0, help="world direction of the push, degrees (90)")
    parser.add_argument("--force", action="store_true", help="overwrite an existing output file")
    args = parser.parse_args()

    from robosuite_push.config import SceneConfig
    from robosuite_push.demo.io import write_demo
    from robosuite_push.demo.make import demo_from_video
    from robosuite_push.demo.placement import Placement
    from robosuite_push.errors import InputError

    out = Path(args.out)
    if out.exists() and not args.force:
        raise InputError(f"{out}: exists (use --force to overwrite)")
    if not out.parent.is_dir():
        raise InputError(f"{out}: folder {out.parent} does not exist")
    scene = SceneConfig.load(args.scene) if args.scene else SceneConfig()
    demo = demo_from_video(args.video, args.camera, scene, Placement(heading_deg=args.heading))
    write_demo(out, demo)
    a = demo.attrs
    print(f"{out}: {len(demo.target_poses)} targets over {demo.duration:.2f} s from {a['video_name']} "
          f"(tag {a['tag_id']} in {a['frames_detected']}/{a['video_frames']} frames)")
    return 0


if __name__ == "__main__":
    run(main)
