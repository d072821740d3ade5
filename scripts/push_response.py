#!/usr/bin/env python
"""Measure how the box answers a push held for a while: its speed, its sideslip (the angle of its
motion off its own axis) and its curvature (turn per metre), for force pushes at contact offsets
along the face and push angles, from a box already sliding straight.

    python scripts/push_response.py [--box 0.25 0.16 0.14] [--force 4.5] [--offsets -0.06 -0.03 0 0.03 0.06]

It shows which motions a point pusher on one face can make with this arm and box: a push that
turns the box also makes it slip sideways, and the push angle barely steers it.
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
    parser = ArgumentParser(prog="push_response.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--box", nargs=3, type=float, default=[0.25, 0.16, 0.14], metavar=("X", "Y", "Z"),
                        help="box extents, m (the real video's box)")
    parser.add_argument("--force", nargs="+", type=float, default=[4.5], help="push forces, N (4.5)")
    parser.add_argument("--offsets", nargs="+", type=float, default=[-0.06, -0.03, 0.0, 0.03, 0.06],
                        help="contact offsets along the face from its centre, m")
    parser.add_argument("--angles", nargs="+", type=float, default=[-25.0, 0.0, 25.0],
                        help="push angles from the face normal, degrees")
    parser.add_argument("--steps", type=int, default=10, help="control steps each push is held (10)")
    args = parser.parse_args()

    import numpy as np

    from robosuite_push.config import SceneConfig
    from robosuite_push.control.approach import ApproachPath
    from robosuite_push.control.ik import Push, PushGeometry, face_frame, hold_action, push_action
    from robosuite_push.control.ride import planar, wrap
    from robosuite_push.env.cloning import restore_snapshot, take_snapshot
    from robosuite_push.env.factory import CONTROL_FREQ, env_info, make_env
    from robosuite_push.errors import InputError

    if args.steps < 4 or any(not v > 0 for v in args.box):
        raise InputError("--steps must be at least 4 and --box three positive lengths")
    scene = SceneConfig(box_size=tuple(args.box))
    geometry = PushGeometry(scene.box_size, scene.table_top_z)
    # heading +y, where the placement puts a video's push
    start = np.array([-0.15, -0.25, scene.box_rest_z(), np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])
    env = make_env(env_info(scene, start))
    eef = lambda: np.array(env.sim.data.site_xpos[env.robots[0].eef_site_id["right"]])  # noqa: E731
    path = ApproachPath.to_face(eef(), env.box_pose, 1, geometry, CONTROL_FREQ)
    while (goal := path.next_goal(eef())) is not None:
        env.step(hold_action(goal))

    def push(f: float, offset: float, angle_deg: float) -> None:
        centre, normal, tangent = face_frame(env.box_pose, 1, scene.box_size)
        a = np.deg2rad(angle_deg)
        env.step(push_action(env, Push(f, centre + offset * tangent, normal, np.cos(a) * normal + np.sin(a) * tangent),
                             geometry))

    for _ in range(20):  # get the box sliding straight
        push(5.0, 0.0, 0.0)
    sliding = take_snapshot(env)
    print("| force (N) | offset (cm) | angle (°) | speed (cm/s) | sideslip (°) | curvature (rad/m) |")
    print("|---:|---:|---:|---:|---:|---:|")
    for f in args.force:
        for offset in args.offsets:
            for angle in args.angles:
                restore_snapshot(env, sliding)
                poses = []
                for _ in range(args.steps):
                    push(f, offset, angle)
                    poses.append(planar(env.box_pose))
                a, b = poses[3], poses[-1]  # past the first steps' transient
                c, s = np.cos(a[2]), np.sin(a[2])
                d = b[:2] - a[:2]
                along, across = c * d[0] + s * d[1], -s * d[0] + c * d[1]
                dist = float(np.hypot(along, across))
                speed = dist * CONTROL_FREQ / (len(poses) - 4)
                slip = np.degrees(np.arctan2(across, along))
                curvature = float(wrap(b[2] - a[2])) / max(dist, 1e-9)
                print(f"| {f:g} | {100 * offset:+.1f} | {angle:+.0f} | {100 * speed:.1f} | {slip:+.1f} | {curvature:+.2f} |")
    return 0


if __name__ == "__main__":
    run(main)
