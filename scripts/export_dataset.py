#!/usr/bin/env python
"""Merge imitation results into one dataset for imitation learning, in robomimic's hdf5 layout.

    python scripts/export_dataset.py out/*/result.hdf5 --out dataset.hdf5 [--images]

Each result becomes data/demo_i (states, actions, rewards, dones, obs/<key>, next_obs/<key>),
its observations recomputed by setting the stored states in the env; data attrs total and
env_args (robomimic's env metadata); mask/train and mask/valid split the demos (seeded).
With --images, camera images too (default camera agentview, 84x84).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

# The project's matrices are 7x7: threaded BLAS only adds overhead (and steals the other core).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from robosuite_push.cli import ArgumentParser, positive_int, run  # noqa: E402


def main() -> int:
    parser = ArgumentParser(prog="export_dataset.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("results", nargs="+", help="imitation result files (imitate.py's DIR/result.hdf5)")
    parser.add_argument("--out", required=True, help="dataset file to write (.hdf5)")
    parser.add_argument("--images", action="store_true", help="also store camera images (obs/<camera>_image)")
    parser.add_argument("--camera", action="append", default=None,
                        help="camera for --images, repeatable (default: agentview)")
    parser.add_argument("--image-size", type=positive_int, default=84, help="image height and width (84)")
    parser.add_argument("--valid-ratio", type=float, default=0.1, help="share of demos in mask/valid (0.1)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the train/valid split (0)")
    parser.add_argument("--force", action="store_true", help="overwrite an existing --out file")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args()

    from robosuite_push.errors import InputError
    from robosuite_push.outputs.dataset import export_dataset

    out = Path(args.out)
    if out.exists() and not args.force:
        raise InputError(f"{out}: exists (use --force to overwrite)")
    if args.camera and not args.images:
        raise InputError("--camera: only with --images")
    cameras = tuple(args.camera or ["agentview"]) if args.images else ()
    summary = export_dataset(args.results, out, cameras=cameras, image_size=args.image_size,
                             valid_ratio=args.valid_ratio, seed=args.seed, progress=not args.no_progress)
    print(f"{out}: {summary['demos']} demos, {summary['total']} transitions "
          f"(train {len(summary['train'])}, valid {len(summary['valid'])}: {', '.join(summary['valid']) or 'none'}), "
          f"max replay error {summary['max_replay_error']:.3g}, {out.stat().st_size / 1e6:.1f} MB")
    return 0


if __name__ == "__main__":
    run(main)
