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
from contextlib import ExitStack
from pathlib import Path

# The project's matrices are 7x7: threaded BLAS only adds overhead (and steals the other core).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from robosuite_push.cli import ArgumentParser, run  # noqa: E402
from robosuite_push.demo.from_video import add_video_options, video_demo  # noqa: E402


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
    parser.add_argument("--out", required=True, help="demo file to write (.hdf5)")
    add_video_options(parser)
    parser.add_argument("--preview", help="also write the annotated video here (.mp4)")
    parser.add_argument("--plot", help="also plot the trajectory and the detection quality here (.png)")
    parser.add_argument("--force", action="store_true", help="overwrite existing output files")
    args = parser.parse_args()

    from robosuite_push.demo.io import write_demo
    from robosuite_push.errors import InputError
    from robosuite_push.outputs.files import atomic_path

    out = Path(args.out)
    preview = Path(args.preview) if args.preview else None
    plot = Path(args.plot) if args.plot else None
    check_output(out, None, args.force, "--out")
    check_output(preview, ".mp4", args.force, "--preview")
    check_output(plot, ".png", args.force, "--plot")
    if len({p.resolve() for p in (out, preview, plot) if p is not None}) < sum(p is not None for p in (out, preview, plot)):
        raise InputError("--out, --preview and --plot must be different files")

    made = video_demo(args.video, args, "video_to_demo.py")
    with ExitStack() as stack:  # every output complete, or none
        if preview is not None:
            from robosuite_push.vision.report import write_preview

            write_preview(args.video, made.trajectory, stack.enter_context(atomic_path(preview)))
        if plot is not None:
            from robosuite_push.vision.report import plot_trajectory

            plot_trajectory(made.trajectory, stack.enter_context(atomic_path(plot)))
        write_demo(stack.enter_context(atomic_path(out)), made.demo)
    for note in made.notes:
        print(note, file=sys.stderr)
    print(made.summary(out))
    for extra in (preview, plot):
        if extra is not None:
            print(f"wrote {extra}")
    return 0


if __name__ == "__main__":
    run(main)
