#!/usr/bin/env python
"""Render the scripted pushes of demos/human/ (a person's box motions, not simulated) to tagged
videos with camera noise, and take each through the video → demo stage.

    python scripts/make_human_demos.py [--out-dir demos/human] [--only NAME ...] [--force]
    python scripts/make_human_demos.py --random 1 2 3 [--mirror] [--box real|small] [--out-dir out/heldout]

``--random`` renders pushes drawn from the same class instead (``random_push``, held-out checks:
nothing in the project was tuned on them), ``random_SEED.hdf5`` each, into ``out/heldout/``
(made if missing) unless ``--out-dir`` says otherwise. ``--mirror`` renders their mirror images
instead (``random_SEED_mirror.hdf5``: every turn the other way; into ``out/heldout_mirror/``), a
check of the robot's handedness; ``--box real`` or ``small`` renders them with that box
(``random_SEED_BOX.hdf5``, into ``out/heldout_BOX/``), the box's part apart from the path's.

Writes, per push, NAME.hdf5 (the demo, with the true motion and a description in its
attributes), NAME.mp4 (the video) and NAME_camera.json; prints the extraction's errors.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from robosuite_push.cli import ArgumentParser, run  # noqa: E402


def main() -> int:
    from robosuite_push.demo.scripted import BOXES, HUMAN_PUSHES, mirrored, random_push, with_box

    names = [p.name for p in HUMAN_PUSHES]
    parser = ArgumentParser(prog="make_human_demos.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out-dir",
                        help="folder to write to (demos/human/; with --random, out/heldout/ or the variant's "
                             "out/heldout_mirror/, out/heldout_BOX/, made if missing)")
    parser.add_argument("--only", nargs="+", choices=names, metavar="NAME", help=f"only these ({', '.join(names)})")
    parser.add_argument("--random", nargs="+", type=int, metavar="SEED",
                        help="render these draws of random_push instead (random_SEED.hdf5; held-out checks)")
    parser.add_argument("--mirror", action="store_true",
                        help="with --random: their mirror images instead (random_SEED_mirror.hdf5)")
    parser.add_argument("--box", choices=sorted(BOXES),
                        help="with --random: render them with this box instead (random_SEED_BOX.hdf5)")
    parser.add_argument("--force", action="store_true", help="overwrite existing files")
    args = parser.parse_args()
    if args.random and args.only:
        parser.error("--random and --only exclude each other")
    if (args.mirror or args.box) and not args.random:
        parser.error("--mirror and --box need --random")

    from robosuite_push.demo.scripted import make_scripted_demo
    from robosuite_push.errors import InputError

    if args.out_dir:
        folder = Path(args.out_dir)
    elif args.random:  # each variant in a folder of its own: a glob of one takes in no other's draws
        folder = ROOT / "out" / "_".join(["heldout"] + ["mirror"] * args.mirror + [args.box] * bool(args.box))
        folder.mkdir(parents=True, exist_ok=True)
    else:
        folder = ROOT / "demos" / "human"
    if not folder.is_dir():
        raise InputError(f"{folder}: {'not a folder' if folder.exists() else 'folder does not exist'}")
    pushes = [random_push(seed) for seed in args.random] if args.random else HUMAN_PUSHES
    if args.mirror:
        pushes = [mirrored(push) for push in pushes]
    if args.box:
        pushes = [with_box(push, args.box) for push in pushes]
    for push in pushes:
        if args.only and push.name not in args.only:
            continue
        result = make_scripted_demo(folder / f"{push.name}.hdf5", push, overwrite=args.force)
        e, demo = result.target_errors, result.demo
        print(f"{result.paths['demo']}: {len(demo.target_poses)} targets over {demo.duration:.2f} s; extraction "
              f"error {e['mean_position_error_mm']:.2f} mm (max {e['max_position_error_mm']:.2f}), "
              f"{e['mean_yaw_error_deg']:.2f} deg (max {e['max_yaw_error_deg']:.2f}); "
              f"{result.timings_s['render']:.0f} s to render", flush=True)
    return 0


if __name__ == "__main__":
    run(main)
