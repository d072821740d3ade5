#!/usr/bin/env python
"""Imitate a demo's box trajectory with the Panda: search in a cloned env, execute in a
dynamics-randomized one, step by step.

    python scripts/imitate.py                      # the shipped default demo, the default method
    python scripts/imitate.py --demo D.hdf5 --method baseline --seed 3 --out out/run
    python scripts/imitate.py --from-video V.mp4 --camera C.json [--scene S.json] [--layout L.json]

Writes DIR/result.hdf5 (replayable robosuite-style demo of the executed run), DIR/metrics.json
and DIR/trajectory.png; with --video also DIR/run.mp4 and DIR/run_frame.png. With --from-video
the video becomes a demo first (as scripts/video_to_demo.py makes it, with the same options),
written to DIR/demo.hdf5, and that demo is imitated.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

# The project's matrices are 7x7: threaded BLAS only adds overhead (and steals the other core).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from robosuite_push.cli import (  # noqa: E402
    KEEP_ANGLE_HELP, LOOKAHEAD_HELP, METHOD_NAMES, MPC_BACKOFF_HELP, MPC_CONTACT_HELP, MPC_DECAY_HELP, MPC_HORIZON_HELP, PLACE_GAIN_HELP,
    SWITCH_AT_END_HELP,
    SWITCH_END_RADIUS_HELP,
    SWITCH_ROUND_HELP,
    PUSHER_FRICTION_HELP,
    SAMPLES_HELP, ArgumentParser,
    default_workers, non_negative_float, positive_int, run, was_interrupted,
)
from robosuite_push.demo.from_video import add_video_options, given_video_options, video_demo  # noqa: E402
from robosuite_push.outputs.checkpoint import CHECKPOINT_EVERY_S  # noqa: E402

DEFAULT_DEMO = ROOT / "demos" / "default.hdf5"
#: The demo --from-video makes, in the output folder.
FROM_VIDEO_DEMO = "demo.hdf5"


def demo_from_video_into(out: Path, args) -> Path:
    """The video stage (video_to_demo.py's, same options), its demo written to ``out/demo.hdf5``
    (the folder made only once the demo is made; nothing written on a bad input)."""
    from robosuite_push.demo.io import write_demo
    from robosuite_push.errors import InputError
    from robosuite_push.run import check_output

    check_output(out, args.force or args.resume)
    path = out / FROM_VIDEO_DEMO
    if path.exists() and not (args.force or args.resume):
        raise InputError(f"{path}: exists (use --force to overwrite)")
    made = video_demo(args.from_video, args, "imitate.py")
    for note in made.notes:
        print(note, file=sys.stderr)
    out.mkdir(exist_ok=True)
    write_demo(path, made.demo)
    print(made.summary(path))
    return path


def main() -> int:
    parser = ArgumentParser(prog="imitate.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--demo", help="demo file (default: demos/default.hdf5)")
    parser.add_argument("--from-video", metavar="VIDEO",
                        help="make the demo from this video first (needs --camera; see video_to_demo.py)")
    parser.add_argument("--method", default="auto", choices=METHOD_NAMES,
                        help="auto (default: mpc), mpc (ride sequences planned 3 steps ahead), plan (the "
                             "one-ride planner), paper (the report's random search), cem, cma, baseline")
    parser.add_argument("--samples", type=positive_int, default=None,
                        help=f"candidates per step ({SAMPLES_HELP})")
    parser.add_argument("--horizon", type=positive_int, default=1,
                        help="control steps each candidate of paper/cem/cma is scored over (1)")
    parser.add_argument("--steer-gain", type=float, default=0.0,
                        help="turn orientation targets of paper/cem/cma towards the path, rad/m (0)")
    parser.add_argument("--w-l", type=float, default=100.0, help="orientation weight of eq. 3, m per unit (100)")
    parser.add_argument("--w-v", type=float, default=0.05,
                        help="weight of the box's velocity error in the cost, s (0.05; 0 = eq. 3 alone)")
    parser.add_argument("--force-cost", type=float, default=1e-5,
                        help="cost of push force, m/N (1e-5; 0 = eq. 3 alone)")
    parser.add_argument("--identify", action="store_true", help="fit the box's mass and friction online")
    parser.add_argument("--switch-faces", action=argparse.BooleanOptionalAction, default=True,
                        help="back off and re-contact another face when the path leaves the pushed one's reach (on)")
    parser.add_argument("--switch-lookahead", type=positive_int, default=None, metavar="STEPS",
                        help=LOOKAHEAD_HELP)
    parser.add_argument("--switch-keep-angle", type=float, default=None, metavar="DEG",
                        help=KEEP_ANGLE_HELP)
    parser.add_argument("--switch-place-gain", type=float, default=None, metavar="FRACTION",
                        help=PLACE_GAIN_HELP)
    parser.add_argument("--switch-round", action=argparse.BooleanOptionalAction, default=None,
                        help=SWITCH_ROUND_HELP)
    parser.add_argument("--switch-at-end", action=argparse.BooleanOptionalAction, default=None,
                        help=SWITCH_AT_END_HELP)
    parser.add_argument("--switch-end-radius", type=float, default=None, metavar="MM",
                        help=SWITCH_END_RADIUS_HELP)
    parser.add_argument("--mpc-horizon", type=positive_int, default=None, metavar="STEPS",
                        help=MPC_HORIZON_HELP)
    parser.add_argument("--mpc-decay", type=float, default=None, metavar="FRACTION",
                        help=MPC_DECAY_HELP)
    parser.add_argument("--mpc-backoff", action=argparse.BooleanOptionalAction, default=None,
                        help=MPC_BACKOFF_HELP)
    parser.add_argument("--mpc-contact-weight", type=float, default=None, metavar="W",
                        help=MPC_CONTACT_HELP)
    parser.add_argument("--pusher-friction", type=float, default=None, metavar="MU",
                        help=PUSHER_FRICTION_HELP)
    parser.add_argument("--workers", type=positive_int, default=default_workers(),
                        help=f"parallel search envs, threads (this machine's cores, {default_workers()}; same results)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the execution dynamics and the search (0)")
    parser.add_argument("--gap", default="default", help="sim-to-real gap: default (±30%%), strong (±50%%), none")
    parser.add_argument("--out", default=None, help="output folder (default: out/<demo>_<method>_s<seed>)")
    parser.add_argument("--baseline", action="store_true", help="also run the baseline and print it beside")
    parser.add_argument("--force", action="store_true", help="overwrite existing results in --out")
    parser.add_argument("--resume", action="store_true", help="continue an interrupted run from its checkpoint")
    parser.add_argument("--checkpoint-every", type=non_negative_float, default=CHECKPOINT_EVERY_S, metavar="SECONDS",
                        help=f"write the run's progress at most this often ({CHECKPOINT_EVERY_S:g} s; 0: after every "
                             "push); an interrupted run writes it at once")
    parser.add_argument("--video", action="store_true", help="also render run.mp4 (green box, red target) and run_frame.png")
    parser.add_argument("--source-video", default=None, help="the demo's video, shown beside the run (default: "
                        "the file the demo names, if it lies next to the demo)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    video_options = parser.add_argument_group("making the demo from a video (with --from-video)")
    add_video_options(video_options, camera_required=False)
    args = parser.parse_args()
    if args.source_video and not args.video:
        parser.error("--source-video: only with --video")
    if args.from_video is None and given_video_options(args):
        parser.error(f"{given_video_options(args)[0]}: only with --from-video")
    if args.from_video is not None and args.demo is not None:
        parser.error("--demo and --from-video: give one")
    if args.from_video is not None and args.camera is None:
        parser.error("--from-video needs --camera")

    from robosuite_push.imitation import SimulationFault
    from robosuite_push.outputs.plots import PlotProcess
    from robosuite_push.run import CHECKPOINT, JobSettings, run_job

    settings = JobSettings(method=args.method, samples=args.samples, seed=args.seed, gap=args.gap,
                           horizon=args.horizon, steer_gain=args.steer_gain, w_l=args.w_l, w_v=args.w_v,
                           force_cost=args.force_cost, identify=args.identify, switch_faces=args.switch_faces,
                           switch_lookahead=args.switch_lookahead, switch_keep_angle=args.switch_keep_angle,
                           switch_place_gain=args.switch_place_gain, switch_round=args.switch_round,
                           switch_at_end=args.switch_at_end, switch_end_radius=args.switch_end_radius,
                           mpc_horizon=args.mpc_horizon, mpc_decay=args.mpc_decay, mpc_backoff=args.mpc_backoff,
                           mpc_contact=args.mpc_contact_weight,
                           pusher_friction=args.pusher_friction, workers=args.workers, baseline=args.baseline)
    source = Path(args.from_video or args.demo or DEFAULT_DEMO)
    out = Path(args.out) if args.out else ROOT / "out" / f"{source.stem}_{args.method}_s{args.seed}"
    if not args.out:
        out.parent.mkdir(exist_ok=True)
    demo_path, source_video = source, args.source_video
    # forked before anything starts threads: matplotlib's import and the plot run beside the run
    plots = PlotProcess() if PlotProcess.available() else None
    try:
        if args.from_video is not None:
            demo_path = demo_from_video_into(out, args)
            source_video = source_video or args.from_video
        metrics, runs = run_job(demo_path, settings, out, force=args.force, progress=not args.no_progress,
                                resume=args.resume, video=args.video, source_video=source_video,
                                checkpoint_every_s=args.checkpoint_every, plots=plots)
    except (KeyboardInterrupt, SystemError) as err:
        if not was_interrupted(err):
            raise
        print(f"imitate.py: interrupted; progress kept in {out / CHECKPOINT}, run again with --resume to continue",
              file=sys.stderr)
        return 130
    except SimulationFault as err:
        print(f"imitate.py: simulation fault at {err}; progress up to it kept in {out / CHECKPOINT}", file=sys.stderr)
        return 1
    finally:
        if plots is not None:
            plots.close()

    print(f"{'method':<10} {'pos err (cm)':>12} {'quat diff':>10} {'yaw err (deg)':>13} {'final (cm)':>10}"
          f" {'evals':>7} {'time (s)':>8}")
    for name, r in runs.items():
        m = r.metrics
        print(f"{name:<10} {m['mean_position_error_cm']:12.3f} {m['mean_quaternion_difference']:10.5f}"
              f" {m['mean_yaw_error_deg']:13.3f} {m['final_position_error_cm']:10.3f}"
              f" {m['candidate_evaluations']:7d} {m['wall_time_s']:8.1f}")
    if "identification" in metrics:
        ident = metrics["identification"]
        est, true = ident["estimated"], ident["true"]
        print(f"identified: mass {est['box_mass']:.3f} kg (true {true['box_mass']:.3f}), friction box "
              f"{est['box_friction']:.3f} (true {true['box_friction']:.3f}), box-table contact "
              f"{est['contact_friction']:.3f} (true {true['contact_friction']:.3f}), friction force "
              f"{est['friction_force_n']:.2f} N (true {true['friction_force_n']:.2f}); one-step prediction error, "
              f"2nd half: {ident['prediction_error_mm']['second_half']:.2f} mm "
              f"(nominal model {ident['nominal_prediction_error_mm']['second_half']:.2f} mm)")
    f = metrics["execution_dynamics"]["factors"]
    print(f"execution dynamics (seed {args.seed}): box mass x{f['box_mass']:.3f}, box friction "
          f"x{f['box_friction']:.3f}, table friction x{f['table_friction']:.3f}")
    print(f"wrote {out}/result.hdf5, metrics.json, trajectory.png" + (", run.mp4, run_frame.png" if args.video else ""))
    return 0


if __name__ == "__main__":
    run(main, teardown=False)  # main closes its pools and its plot process itself
