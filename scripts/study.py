#!/usr/bin/env python
"""Run a grid of imitation jobs (demos × methods × evaluations per step × seeds) and tabulate
mean position and yaw error, averaged over the seeds of the execution env's gap.

    python scripts/study.py --demos demos/default.hdf5 --methods paper baseline --seeds 0 1 2 3 4
    python scripts/study.py --demos demos/s_curve.hdf5 --methods paper cem cma --samples 10 30 100
    python scripts/study.py --demos demos/human/*.hdf5 --methods auto --start-offset 5 -5 2

Each job's result goes to OUT/<demo>/<method>_n<samples>_h<horizon>_s<seed>/ (skipped when it
is already there, so a study resumes; if the search configuration it records is not what this
code runs for it, as after a default changed, the study stops before any work). A run that
faults (the box tipped or left the table) leaves fault.json there and is counted in the table's
last column, its seed left out of the means. The table is printed as Markdown and written to
OUT/<name>.md and OUT/<name>.json. With ``--start-offset`` the box starts that far from where
each demo says (the targets unchanged), a start the demo does not dictate; the moved demos are
written to OUT/moved_starts/.
"""

from __future__ import annotations

import json
import argparse
import os
import sys
from pathlib import Path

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


#: What a faulted job leaves in its folder.
FAULT_FILE = "fault.json"


def _track_split(ms: list[dict]) -> tuple[float, float] | None:
    """Mean along- and cross-track error (cm) over the runs that report both (metrics.json
    from before they were recorded has neither); ``None`` if none does."""
    import numpy as np

    split = [(m["mean_along_track_error_cm"], m["mean_cross_track_error_cm"]) for m in ms
             if m.get("mean_along_track_error_cm") is not None and m.get("mean_cross_track_error_cm") is not None]
    return tuple(float(x) for x in np.mean(split, axis=0)) if split else None


def _recontact_motion(ms: list[dict]) -> tuple[float, float] | None:
    """The box's travel while the rod changed face (metrics.json's ``recontact_motion_mm_*``):
    the mean over every re-contact of the runs that report it, and the largest, mm; ``None`` if
    none re-contacted (or the runs predate the figure)."""
    ms = [m for m in ms if m.get("face_switches") and "recontact_motion_mm_mean" in m]  # one re-contact a switch
    if not ms:
        return None
    count = sum(m["face_switches"] for m in ms)
    return (sum(m["recontact_motion_mm_mean"] * m["face_switches"] for m in ms) / count,
            max(m["recontact_motion_mm_max"] for m in ms))


def main() -> int:
    parser = ArgumentParser(prog="study.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--demos", nargs="+", default=[str(ROOT / "demos" / "default.hdf5")], help="demo files")
    parser.add_argument("--methods", nargs="+", default=["auto", "baseline"],
                        help="methods (auto baseline: imitate.py's default and the constant push)")
    parser.add_argument("--samples", nargs="+", type=positive_int, default=None,
                        help=f"evaluations per step (default: {SAMPLES_HELP})")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4], help="gap seeds (0-4)")
    parser.add_argument("--horizon", type=positive_int, default=1, help="horizon of cem/cma (1)")
    parser.add_argument("--steer-gain", type=float, default=0.0, help="steering gain of cem/cma, rad/m (0)")
    parser.add_argument("--w-l", type=float, default=100.0, help="orientation weight of eq. 3 (100)")
    parser.add_argument("--w-v", type=float, default=0.05, help="weight of the velocity error, s (0.05; 0: eq. 3)")
    parser.add_argument("--force-cost", type=float, default=1e-5, help="cost of push force, m/N (1e-5; 0: eq. 3)")
    parser.add_argument("--identify", action="store_true", help="fit the box's mass and friction online")
    parser.add_argument("--switch-faces", action=argparse.BooleanOptionalAction, default=True,
                        help="re-contact another face when the path asks (on)")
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
    parser.add_argument("--gap", default="default", help="gap: default, strong, none")
    parser.add_argument("--start-offset", nargs=3, type=float, default=None, metavar=("DX_MM", "DY_MM", "DYAW_DEG"),
                        help="move the box's start from the demo's by this much (world frame), targets unchanged")
    parser.add_argument("--workers", type=positive_int, default=1, help="parallel search envs per job (1)")
    parser.add_argument("--out", default=str(ROOT / "out" / "study"), help="results folder (out/study)")
    parser.add_argument("--name", default="table", help="file name of the table (table)")
    args = parser.parse_args()

    import numpy as np
    from tqdm import tqdm

    from robosuite_push.demo.io import read_demo
    from robosuite_push.demo.placement import moved_start
    from robosuite_push.errors import InputError
    from robosuite_push.errors import SimulationFault
    from robosuite_push.batch import is_finished
    from robosuite_push.run import JobSettings, check_demo_reachable, run_job, stale_result
    from robosuite_push.search.methods import DEFAULT_SAMPLES

    unknown = [m for m in args.methods if m not in METHOD_NAMES]
    if unknown:
        raise InputError(f"--methods: unknown method {unknown[0]!r} (one of {', '.join(METHOD_NAMES)})")

    # every check before any work, and before the output folder is made
    if not args.name or Path(args.name).name != args.name or args.name in (".", ".."):
        raise InputError(f"--name: must be a file name without a folder, got {args.name!r}")
    out = Path(args.out)
    existing = out
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise InputError(f"{out}: cannot make the folder, {existing} is not a folder")
    stems: dict[str, str] = {}
    for demo in dict.fromkeys(args.demos):
        check_demo_reachable(read_demo(demo), demo)  # readable, valid and within the Panda's reach
        if stems.setdefault(Path(demo).stem, demo) != demo:
            raise InputError(f"{demo}: same name as {stems[Path(demo).stem]}; their results would share "
                             f"{out / Path(demo).stem}/")
    if args.start_offset is not None:  # checked like the demos themselves, before any work
        moved = {demo: (out / "moved_starts" / Path(demo).name, moved_start(read_demo(demo), *args.start_offset))
                 for demo in dict.fromkeys(args.demos)}
        for demo, (_, moved_demo) in moved.items():
            check_demo_reachable(moved_demo, f"{demo} (start moved by --start-offset)")
    jobs = []
    for demo in args.demos:
        for method in args.methods:
            searched, planned = method in ("cem", "cma"), method in ("auto", "mpc")
            for samples in ([1] if method == "baseline" else (args.samples or [DEFAULT_SAMPLES.get(method)])):
                for seed in args.seeds:
                    settings = JobSettings(
                        method=method, samples=None if method == "baseline" else samples, seed=seed, gap=args.gap,
                        horizon=args.horizon if searched else 1, steer_gain=args.steer_gain if searched else 0.0,
                        w_l=args.w_l, w_v=args.w_v, force_cost=args.force_cost, workers=args.workers,
                        identify=args.identify and method != "baseline", switch_faces=args.switch_faces,
                        switch_lookahead=args.switch_lookahead, switch_keep_angle=args.switch_keep_angle,
                        switch_place_gain=args.switch_place_gain, switch_round=args.switch_round,
                        switch_at_end=args.switch_at_end, switch_end_radius=args.switch_end_radius,
                        pusher_friction=args.pusher_friction,
                        mpc_horizon=args.mpc_horizon if planned else None,
                        mpc_decay=args.mpc_decay if planned else None,
                        mpc_backoff=args.mpc_backoff if planned else None,
                        mpc_contact=args.mpc_contact_weight if planned else None)
                    tag = ("_id" if settings.identify else "") + ("" if settings.switch_faces else "_onefaced")
                    tag += "" if settings.switch_lookahead is None else f"_la{settings.switch_lookahead}"
                    tag += "" if settings.switch_keep_angle is None else f"_ka{settings.switch_keep_angle:g}"
                    tag += "" if settings.switch_place_gain is None else f"_pg{settings.switch_place_gain:g}"
                    tag += "" if settings.switch_round is None else f"_sr{int(settings.switch_round)}"
                    tag += "" if settings.switch_at_end is None else f"_ae{int(settings.switch_at_end)}"
                    tag += "" if settings.switch_end_radius is None else f"_er{settings.switch_end_radius:g}"
                    tag += "" if settings.mpc_horizon is None else f"_mh{settings.mpc_horizon}"
                    tag += "" if settings.mpc_decay is None else f"_md{settings.mpc_decay:g}"
                    tag += "" if settings.mpc_backoff is None else f"_mb{int(settings.mpc_backoff)}"
                    tag += "" if settings.mpc_contact is None else f"_mc{settings.mpc_contact:g}"
                    tag += "" if settings.pusher_friction is None else f"_mu{settings.pusher_friction:g}"
                    tag += "" if args.start_offset is None else "_start{:g},{:g},{:g}".format(*args.start_offset)
                    folder = out / Path(demo).stem / f"{method}_n{samples or 'default'}_h{settings.horizon}{tag}_s{seed}"
                    jobs.append((demo, method, samples, settings, folder))
    for demo, method, samples, settings, folder in jobs:  # a finished run made by other code is not reused
        if is_finished(folder) and (why := stale_result(folder, settings)) is not None:
            raise InputError(f"{folder}: holds a result of another search configuration ({why}); "
                             f"move it away, or use another --out")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError(f"{out}: cannot make the folder ({err.strerror})") from None
    if args.start_offset is not None:
        from robosuite_push.demo.io import write_demo

        (out / "moved_starts").mkdir(exist_ok=True)
        for path, moved_demo in moved.values():
            write_demo(path, moved_demo)
        jobs = [(str(moved[demo][0]), *rest) for demo, *rest in jobs]
    rows: dict[tuple[str, str, int], list[dict]] = {}
    faults: dict[tuple[str, str, int], int] = {}
    for demo, method, samples, settings, folder in tqdm(jobs, desc="study", unit="job"):
        key = (Path(demo).stem, method, samples)
        rows.setdefault(key, [])
        if (folder / FAULT_FILE).exists():  # a run that faulted before: counted, not run again
            faults[key] = faults.get(key, 0) + 1
            continue
        if not is_finished(folder):
            folder.parent.mkdir(parents=True, exist_ok=True)
            try:
                run_job(demo, settings, folder, force=True)
            except SimulationFault as err:  # the box tipped or left the table: the run has no result
                (folder / FAULT_FILE).write_text(json.dumps({"step": err.step, "message": str(err)}) + "\n")
                faults[key] = faults.get(key, 0) + 1
                continue
        rows[key].append(json.loads((folder / "metrics.json").read_text()))

    lines = ["| demo | method | evals/step | horizon | seeds | mean position error (cm) | along / across track (cm) "
             "| mean yaw error (°) | mean quat. diff. | final error (cm) | pre-push, max (mm) | infeasible steps "
             "| face switches | re-contact motion, mean / max (mm) | wall time (s) | faulted |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    table = []
    for (demo, method, samples), ms in rows.items():
        faulted = faults.get((demo, method, samples), 0)
        if not ms:
            lines.append(f"| {demo} | {method} | {samples or 'default'} | | 0 | | | | | | | | | | | {faulted} |")
            table.append({"demo": demo, "method": method, "samples": samples, "seeds": 0, "faulted": faulted})
            continue
        pos = np.array([m["mean_position_error_cm"] for m in ms])
        track = _track_split(ms)
        yaw = np.array([m["mean_yaw_error_deg"] for m in ms])
        quat = np.array([m["mean_quaternion_difference"] for m in ms])
        final = np.array([m["final_position_error_cm"] for m in ms])
        wall = np.array([m["wall_time_s"] for m in ms])
        horizon = ms[0].get("settings", {}).get("horizon", 1)
        pre_push = max(m.get("pre_push_displacement_mm", np.nan) for m in ms)
        infeasible = np.mean([m.get("infeasible_steps", np.nan) for m in ms])
        switches = np.mean([m.get("face_switches", np.nan) for m in ms])  # re-contacts on another face
        stalls = sum(m.get("approach_stalls", 0) for m in ms)
        recontact = _recontact_motion(ms)
        ran = sorted({m["method"] for m in ms})  # what "auto" chose
        shown = method if ran == [method] else f"{method} → {'/'.join(ran)}"
        evals = "—" if method == "baseline" else "/".join(str(n) for n in sorted({m["samples"] for m in ms}))
        split = "—" if track is None else "{:.3f} / {:.3f}".format(*track)
        lines.append(f"| {demo} | {shown} | {evals} | {horizon} | {len(ms)} | {pos.mean():.3f} ± {pos.std():.3f} "
                     f"| {split} | {yaw.mean():.3f} | {quat.mean():.1e} | {final.mean():.3f} | {pre_push:.3f} "
                     f"| {infeasible:.1f} | {switches:.1f} | {'—' if recontact is None else '{:.2f} / {:.2f}'.format(*recontact)} "
                     f"| {wall.mean():.1f} | {faulted} |")
        table.append({"demo": demo, "method": method, "samples": samples, "horizon": horizon, "seeds": len(ms),
                      "mean_position_error_cm": pos.mean(), "std_position_error_cm": pos.std(),
                      "mean_yaw_error_deg": yaw.mean(), "mean_quaternion_difference": quat.mean(),
                      "final_position_error_cm": final.mean(), "wall_time_s": wall.mean(),
                      "per_seed_position_error_cm": pos.tolist(), "faulted": faulted,
                      "methods_run": ran, "pre_push_displacement_mm_max": pre_push,
                      "infeasible_steps_mean": infeasible, "face_switches_mean": switches, "approach_stalls": stalls,
                      "recontact_motion_mm_mean": None if recontact is None else recontact[0],
                      "recontact_motion_mm_max": None if recontact is None else recontact[1],
                      "mean_along_track_error_cm": None if track is None else track[0],
                      "mean_cross_track_error_cm": None if track is None else track[1]})
    command = "python scripts/study.py " + " ".join(sys.argv[1:])
    text = "\n".join(lines) + f"\n\n(`{command}`)\n"
    (out / f"{args.name}.md").write_text(text)
    (out / f"{args.name}.json").write_text(json.dumps(table, indent=2) + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    run(main)
