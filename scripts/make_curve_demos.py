#!/usr/bin/env python
"""Write the curved test demos: demos/s_curve.hdf5 (an S, the box turning ±27°, ~108° in all),
demos/arc90.hdf5 (a quarter circle, the box turning 90°) and demos/l_turn.hdf5 (an L the box
does not turn on, which needs a second face), generated from PushBox.

    python scripts/make_curve_demos.py [--out-dir demos] [--force]
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from robosuite_push.cli import ArgumentParser, run  # noqa: E402

NAMES = ("s_curve", "arc90", "l_turn")


def main() -> int:
    parser = ArgumentParser(prog="make_curve_demos.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out-dir", default=str(ROOT / "demos"), help="folder to write to (demos/)")
    parser.add_argument("--force", action="store_true", help="overwrite existing demos")
    args = parser.parse_args()

    from robosuite_push.config import SceneConfig
    from robosuite_push.demo.io import write_demo
    from robosuite_push.demo.make import demo_from_targets
    from robosuite_push.demo.paths import arc, l_turn, s_curve
    from robosuite_push.errors import InputError

    folder = Path(args.out_dir)
    if not folder.is_dir():  # checked for both demos before either is written
        raise InputError(f"{folder}: {'not a folder' if folder.exists() else 'folder does not exist'}")
    existing = [str(folder / f"{name}.hdf5") for name in NAMES if (folder / f"{name}.hdf5").exists()]
    if existing and not args.force:
        raise InputError(f"{', '.join(existing)}: exists (use --force to overwrite)")
    scene = SceneConfig()
    demos = {  # both made before either is written
        name: demo_from_targets(scene, times, poses, source=name, attrs={"kind": "synthetic_path", "path": params})
        for name, (times, poses), params in (
            ("s_curve", s_curve(scene), {"path": "s_curve", "length_m": 0.5, "amplitude_m": 0.04}),
            ("arc90", arc(scene), {"path": "arc", "radius_m": 0.25, "turn_deg": 90.0}),
            ("l_turn", l_turn(scene), {"path": "l_turn", "first_m": 0.15, "second_m": 0.15, "pause_s": 1.0}),
        )
    }
    for name, demo in demos.items():
        out = folder / f"{name}.hdf5"
        write_demo(out, demo, overwrite=args.force)
        print(f"{out}: {len(demo.target_poses)} targets over {demo.duration:.2f} s")
    return 0


if __name__ == "__main__":
    run(main)
