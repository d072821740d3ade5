#!/usr/bin/env python
"""Make the project's default demo: a PushBox video of a tagged box (tags on its top and on the side
facing the camera) pushed under hidden dynamics, run through the video → demo stage, with its
ground truth.

    python scripts/make_synthetic_demo.py --out demos/default.hdf5 [--seed 0] [--force]

Writes DEMO.hdf5, the rendered video DEMO.mp4 (640x480, 30 fps, MPEG-4 part 2) and its camera
file DEMO_camera.json beside it, and prints how well the extraction recovered the true motion.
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
    parser = ArgumentParser(prog="make_synthetic_demo.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, help="demo file to write (.hdf5); the video and camera file go beside it")
    parser.add_argument("--seed", type=int, default=0, help="seed of the start-yaw / contact jitter and the tremor (0)")
    parser.add_argument("--force", action="store_true", help="overwrite existing output files")
    args = parser.parse_args()

    from robosuite_push.demo.synthetic import SyntheticConfig, make_synthetic_demo

    result = make_synthetic_demo(args.out, SyntheticConfig(seed=args.seed), overwrite=args.force)
    rec, demo = result.recording, result.demo
    syn = demo.attrs["synthetic"]
    print(f"push: peak force {rec.f_peak:.2f} N, contact offset {1000 * rec.contact_offset_m:.2f} mm, "
          f"travelled {rec.distance_m:.3f} m; hidden box mass {syn['hidden_box_mass_kg']} kg, "
          f"box friction {syn['hidden_box_friction'][0]}, table friction {syn['hidden_table_friction'][0]}")
    traj = result.trajectory
    print(f"extraction: tags {', '.join(f'{t} in {n}' for t, n in traj.detections.counts().items())} of "
          f"{traj.n_frames} frames; {traj.mode} motion; {traj.rest_frames} resting frames as the reference")
    for name, e in (("frames (30 fps)", result.frame_errors), ("targets (20 Hz)", result.target_errors)):
        print(f"extraction vs truth, {name}: motion position mean {e['mean_position_error_mm']:.3f} / max "
              f"{e['max_position_error_mm']:.3f} mm, yaw mean {e['mean_yaw_error_deg']:.3f} / max "
              f"{e['max_yaw_error_deg']:.3f} deg")
    e = result.frame_errors
    print(f"extraction vs truth, box pose in the camera frame: position mean {e['camera_mean_position_error_mm']:.3f}"
          f" / max {e['camera_max_position_error_mm']:.3f} mm, rotation mean {e['camera_mean_rotation_error_deg']:.3f}"
          f" / max {e['camera_max_rotation_error_deg']:.3f} deg")
    sizes = {k: p.stat().st_size for k, p in result.paths.items()}
    print("wrote " + ", ".join(f"{p} ({sizes[k] / 1e6:.2f} MB)" for k, p in result.paths.items()))
    print(f"{len(demo.target_poses)} targets over {demo.duration:.2f} s; top tag found in "
          f"{demo.attrs['frames_detected']}/{demo.attrs['video_frames']} frames; time "
          + ", ".join(f"{k} {v:.1f} s" for k, v in result.timings_s.items())
          + f" (total {sum(result.timings_s.values()):.1f} s)")
    return 0


if __name__ == "__main__":
    run(main)
