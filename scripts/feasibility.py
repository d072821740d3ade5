#!/usr/bin/env python
"""Which parts of a demo a point pusher can make at all: each step's wanted motion (target to
target ``--ahead`` steps on) against the motion cones of every contact on every face, by the
quasi-static model of robosuite_push/control/mechanics.py.

    python scripts/feasibility.py demos/human/*.hdf5 [--mu 0.5] [--ahead 2]

Prints a Markdown table: per demo, the moving steps, how many some push can make, how many would
need a push outside the friction cone (more sideslip than the rod can drag) or a contact beyond a
face's edge (more turn for the speed than an off-centre push gives), and the stretch of the demo
(seconds) where such steps lie. The model knows neither the arm's compliance nor the box's
momentum, so it is a bound on the plan, not a forecast of a run.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from robosuite_push.cli import ArgumentParser, positive_int, run  # noqa: E402


def main() -> int:
    parser = ArgumentParser(prog="feasibility.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("demos", nargs="+", help="demo files")
    parser.add_argument("--mu", type=float, default=None,
                        help="rod–box friction (default: each demo's nominal, 0.5 for the shipped ones)")
    parser.add_argument("--ahead", type=positive_int, default=2, help="steps a wanted motion spans (2)")
    args = parser.parse_args()

    import numpy as np

    from robosuite_push.config import SceneConfig
    from robosuite_push.control.mechanics import FEASIBLE, OFF_FACE, OUTSIDE_CONE, STILL, path_feasibility
    from robosuite_push.demo.io import read_demo
    from robosuite_push.errors import InputError
    from robosuite_push.imitation import contact_friction

    if args.mu is not None and not 0.0 <= args.mu < float("inf"):
        raise InputError(f"--mu: must be a number ≥ 0, got {args.mu}")
    rows = []
    for path in args.demos:  # every demo read before a line is printed
        demo = read_demo(path)
        mu = contact_friction(demo.env_info) if args.mu is None else args.mu
        dt = float(np.diff(demo.target_times).mean())
        found = np.array(path_feasibility(demo.target_poses, SceneConfig.from_dict(demo.env_info["scene"]).box_size,
                                          mu, dt, ahead=args.ahead))
        bad = np.flatnonzero((found == OUTSIDE_CONE) | (found == OFF_FACE))
        where = f"{demo.target_times[bad[0]]:.2f} – {demo.target_times[bad[-1]]:.2f}" if len(bad) else "–"
        counts = [int((found != STILL).sum())] + [int((found == kind).sum()) for kind in (FEASIBLE, OUTSIDE_CONE, OFF_FACE)]
        rows.append(f"| {Path(path).stem} | {mu:.2f} | " + " | ".join(map(str, counts)) + f" | {where} |")
    print("| demo | μ | moving steps | feasible | outside the cone | off the face | infeasible from – to (s) |")
    print("|---|---:|---:|---:|---:|---:|---|")
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    run(main)
