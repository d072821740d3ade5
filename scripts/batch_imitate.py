#!/usr/bin/env python
"""Run many imitation jobs, each as imitate.py would, on a local Ray or a Ray cluster.

    python scripts/batch_imitate.py --demo demos/default.hdf5 demos/s_curve.hdf5 --method paper cma --seed 0 1 2
    python scripts/batch_imitate.py --jobs jobs.yaml --out out/batch
    python scripts/batch_imitate.py --jobs jobs.yaml --out /shared/batch --address 10.0.0.1:6379

Each job writes OUT/<demo-stem>/<method>_s<seed>/ (result.hdf5, metrics.json, trajectory.png);
finished jobs are skipped, so running the same batch again resumes it. A failed job is
reported and the others go on; the exit status is 1 if any failed. Needs Ray
(pip install '.[ray]') unless --serial. See docs/batch.md.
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
    positive_int, run,
)

DEFAULT_DEMO = ROOT / "demos" / "default.hdf5"


def main() -> int:
    parser = ArgumentParser(prog="batch_imitate.py", description=__doc__.split("\n\n")[0])
    jobs = parser.add_argument_group("jobs: a job file, or the cross product of --demo, --method and --seed")
    jobs.add_argument("--jobs", metavar="FILE", help="JSON or YAML job file (see docs/batch.md)")
    jobs.add_argument("--demo", nargs="+", default=None, help="demo files (demos/default.hdf5)")
    jobs.add_argument("--method", nargs="+", default=None, choices=METHOD_NAMES, help="search methods (paper; a job file's job without one gets auto)")
    jobs.add_argument("--seed", nargs="+", type=int, default=None, help="seeds (0)")
    settings = parser.add_argument_group("settings of every job (a job file's own settings take precedence)")
    settings.add_argument("--samples", type=positive_int, default=None, help=f"candidate evaluations per step ({SAMPLES_HELP})")
    settings.add_argument("--horizon", type=positive_int, default=None, help="control steps per candidate (1)")
    settings.add_argument("--steer-gain", type=float, default=None, help="rad/m (0)")
    settings.add_argument("--w-l", type=float, default=None, help="orientation weight of eq. 3 (100)")
    settings.add_argument("--w-v", type=float, default=None, help="weight of the velocity error, s (0.05)")
    settings.add_argument("--force-cost", type=float, default=None, help="cost of push force, m/N (1e-5)")
    settings.add_argument("--identify", action="store_true", default=None, help="fit mass and friction online")
    settings.add_argument("--switch-faces", action=argparse.BooleanOptionalAction, default=None,
                          help="re-contact other faces (on)")
    settings.add_argument("--switch-lookahead", type=positive_int, default=None, metavar="STEPS",
                          help=LOOKAHEAD_HELP)
    settings.add_argument("--switch-keep-angle", type=float, default=None, metavar="DEG",
                          help=KEEP_ANGLE_HELP)
    settings.add_argument("--switch-place-gain", type=float, default=None, metavar="FRACTION",
                          help=PLACE_GAIN_HELP)
    settings.add_argument("--switch-round", action=argparse.BooleanOptionalAction, default=None,
                          help=SWITCH_ROUND_HELP)
    settings.add_argument("--switch-at-end", action=argparse.BooleanOptionalAction, default=None,
                          help=SWITCH_AT_END_HELP)
    settings.add_argument("--switch-end-radius", type=float, default=None, metavar="MM",
                          help=SWITCH_END_RADIUS_HELP)
    settings.add_argument("--mpc-horizon", type=positive_int, default=None, metavar="STEPS",
                          help=MPC_HORIZON_HELP)
    settings.add_argument("--mpc-decay", type=float, default=None, metavar="FRACTION",
                          help=MPC_DECAY_HELP)
    settings.add_argument("--mpc-backoff", action=argparse.BooleanOptionalAction, default=None,
                          help=MPC_BACKOFF_HELP)
    settings.add_argument("--mpc-contact-weight", type=float, default=None, metavar="W", dest="mpc_contact",
                          help=MPC_CONTACT_HELP)
    settings.add_argument("--pusher-friction", type=float, default=None, metavar="MU",
                          help=PUSHER_FRICTION_HELP)
    settings.add_argument("--workers", type=positive_int, default=None,
                          help="parallel search envs per job (1); each job reserves that many CPUs")
    settings.add_argument("--gap", default=None, help="sim-to-real gap: default, strong, none")
    settings.add_argument("--baseline", action="store_true", default=None, help="also run the baseline")
    batch = parser.add_argument_group("batch")
    batch.add_argument("--out", default=str(ROOT / "out" / "batch"), help="output folder (out/batch)")
    batch.add_argument("--address", default=None,
                       help="join this Ray cluster (host:port, or 'auto'); default: start a local Ray")
    batch.add_argument("--ray-workers", type=positive_int, default=None,
                       help="jobs at once (default: Ray's CPUs / CPUs per job)")
    batch.add_argument("--serial", action="store_true", help="no Ray: one job after another in this process")
    batch.add_argument("--force", action="store_true", help="rerun finished jobs too")
    batch.add_argument("--list", action="store_true", help="print the jobs and whether each is finished; run none")
    batch.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args()

    from robosuite_push.batch import check_out, cross_product, plan, read_jobs, run_batch

    given = {name: getattr(args, name) for name in
             ("samples", "horizon", "steer_gain", "w_l", "w_v", "force_cost", "identify", "switch_faces",
              "switch_lookahead", "switch_keep_angle", "switch_place_gain", "switch_round", "switch_at_end", "switch_end_radius", "mpc_horizon", "mpc_decay", "mpc_backoff",
              "mpc_contact",
              "pusher_friction", "workers", "gap",
              "baseline")
             if getattr(args, name) is not None}
    if args.jobs:
        if args.demo or args.method or args.seed:
            parser.error("--jobs: give either a job file or --demo/--method/--seed, not both")
        job_list = read_jobs(args.jobs, given)
    else:
        job_list = cross_product(args.demo or [str(DEFAULT_DEMO)], args.method or ["paper"],
                                 args.seed if args.seed is not None else [0], **given)
    if args.serial and args.address:
        parser.error("--serial: runs without Ray, so takes no --address")

    out = Path(args.out)
    check_out(out.expanduser().resolve())
    if args.list:
        todo, _ = plan(job_list, out, args.force) if out.is_dir() else (job_list, [])
        pending = {job.folder for job in todo}
        for job in job_list:
            state = "to run" if job.folder in pending else "finished"
            print(f"{state:8s}  {out / job.folder}  {job.demo.name} {job.settings.method} seed {job.settings.seed}")
        print(f"{len(job_list)} jobs, {len(todo)} to run")
        return 0

    report = run_batch(job_list, out, address=args.address, workers=args.ray_workers, force=args.force,
                       progress=not args.no_progress, serial=args.serial)
    for outcome in report.failed:
        print(f"failed: {out / outcome.job.folder}: {outcome.error}", file=sys.stderr)
    ran = len(report.done) + len(report.failed)
    rate = f", {report.jobs_per_minute:.1f} jobs/min with {report.workers} workers" if ran else ""
    print(f"{len(report.done)} done, {len(report.skipped)} already finished, {len(report.failed)} failed"
          f" ({report.total_s:.0f} s{rate}); outcomes in {out / 'batch.json'}")
    return 1 if report.failed else 0


if __name__ == "__main__":
    run(main)
