#!/usr/bin/env python
"""Measure the project's inner loops side by side, in one run, and write BENCHMARKS.md.

    python scripts/benchmark.py [--json OUT.json] [--markdown BENCHMARKS.md] [--quick]

Figures (medians over repeats; paths interleaved so a busy machine slows all alike):
- candidate evaluations/s: the physics limit (restore + 25 mj_step, no controller), robosuite's
  env.step, the compiled fast path, and the fast path with 1 and 2 workers on batches;
- tag detection frames/s on the real video's frames against pupil-apriltags (the AprilTag 3 C
  library) on the same decoded frames — decoding is timed separately;
- wall time of imitate.py on the default demo at its default settings, and the demo's length,
  with ``--identify`` beside it (interleaved repeats), and each run's wall time per phase
  (metrics.json's ``phase_times_s``);
- peak memory (RSS) of the process running the search workers.
"""

from __future__ import annotations

import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from robosuite_push.cli import ArgumentParser, run  # noqa: E402
from robosuite_push.search.methods import DEFAULT_SAMPLES  # noqa: E402
from robosuite_push.search.mpc import RideMPC  # noqa: E402

PAPER_SAMPLES = DEFAULT_SAMPLES["paper"]
MPC_SAMPLES, MPC_HORIZON = RideMPC().samples, RideMPC().horizon

REAL = ROOT.parent / "shared" / "data" / "real_straight"


def evaluation_throughput(repeats: int) -> dict:
    """Physics limit, robosuite and fast-path evaluations/s (FastStepper's own measurement)."""
    from robosuite_push.search.fast_step import measure

    return measure(repeats=repeats)


def worker_throughput(repeats: int, batch: int = 32) -> dict:
    """Candidate evaluations/s of the evaluator with 1 and 2 workers on batches of ``batch``."""
    import numpy as np

    from robosuite_push.control.ik import face_frame
    from robosuite_push.env.cloning import StateCloningWrapper
    from robosuite_push.env.factory import make_env
    from robosuite_push.search.evaluate import make_evaluator
    from robosuite_push.search.fast_step import pushing_state
    from robosuite_push.search.methods import PushParameterization, StepContext

    env, snapshot, geometry = pushing_state(None)
    info = env.env_info if hasattr(env, "env_info") else None
    from robosuite_push.env.factory import env_info as make_info

    info = info or make_info(env.scene, env.box_init_pose)
    rng = np.random.default_rng(0)
    centre, normal, tangent = face_frame(env.box_pose, 2, env.scene.box_size)
    ctx = StepContext(0, env.box_pose, env.box_pose, env.box_pose, 0.0, centre, normal, tangent,
                      0.5 * env.scene.box_size[0])
    params = PushParameterization()
    pushes = [params.to_push(rng.uniform(-1, 1, 3), ctx) for _ in range(batch)]
    targets = np.tile(env.box_pose, (1, 1))
    out = {}
    evaluators = {}
    rss_before = _rss_mb()
    # as the search builds them: only what a push touches collides (PushBox)
    evaluators[1] = make_evaluator(lambda: StateCloningWrapper(make_env(info, push_contacts_only=True)), 1, geometry, 20.0)
    rss_one = _rss_mb()
    evaluators[2] = make_evaluator(lambda: StateCloningWrapper(make_env(info, push_contacts_only=True)), 2, geometry, 20.0)
    rss_two = _rss_mb()
    # Memory one worker adds: its search env, compiled stepper and buffers (the 2-worker pool
    # builds two of them). The first env of a process also pays for robosuite's imports.
    out["rss_per_worker_mb"] = (rss_two - rss_one) / 2
    out["rss_first_worker_mb"] = rss_one - rss_before
    times = {w: [] for w in evaluators}
    for _ in range(repeats):
        for w, ev in evaluators.items():
            start = time.perf_counter()
            ev.evaluate(snapshot, pushes, targets)
            times[w].append(time.perf_counter() - start)
    for w, ev in evaluators.items():
        out[w] = batch / float(np.median(times[w]))
        ev.close()
    return out


def _rss_mb() -> float:
    """This process's resident memory now, MB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def detector_throughput(repeats: int) -> dict:
    """Our detector and pupil-apriltags on the same decoded grayscale frames of the real video.

    Ours: :class:`~robosuite_push.vision.detect.MultiTagTracker` with the real box's layout (tags 0
    and 2; every tag found is refined from its edges and its code checked), then each tag's pose
    (IPPE); pupil-apriltags: ``detect`` with its defaults (1 thread, ``quad_decimate=2``) and
    ``estimate_tag_pose``. Decoding (and the grayscale conversion) is timed separately, once.
    Repeats alternate between the two so that a busy machine slows both alike; medians.
    Accuracy of both on the same frames: tag 0's pose against the reference poses of the AprilTag C
    library (the folder's convention: ``R_ref = R_opencv · diag(-1, 1, -1)``).
    """
    import json as _json

    import cv2
    import numpy as np

    from robosuite_push.vision import MultiTagTracker, load_camera, load_layout, tag_pose_candidates

    video = REAL / "pushing_straight.mp4"
    camera = load_camera(REAL / "camera.json")
    layout = load_layout(ROOT / "demos" / "scenes" / "real_straight_layout.json")
    start = time.perf_counter()
    cap = cv2.VideoCapture(str(video))
    frames = []
    ok, frame = cap.read()
    while ok:
        frames.append(cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY))
        ok, frame = cap.read()
    cap.release()
    decode_fps = len(frames) / (time.perf_counter() - start)
    out = {"frames": len(frames), "decode_fps": decode_fps}
    try:
        from pupil_apriltags import Detector
    except ImportError:
        Detector = None
    peer_detector = Detector(families="tag36h11", nthreads=1) if Detector else None
    params = (camera.fx, camera.fy, camera.cx, camera.cy)
    K = camera.matrix
    sizes = {t.tag_id: t.size for t in layout.tags}

    def ours_run():
        tracker = MultiTagTracker(layout.tag_ids, camera, layout)
        rows = []
        for g in frames:
            hits = tracker.find_all(g)
            rows.append({t: tag_pose_candidates(h.corners, sizes[t], K)[0][0] for t, h in hits.items()})
        return rows

    def peer_run():
        rows = []
        for g in frames:
            dets = peer_detector.detect(g, estimate_tag_pose=True, camera_params=params, tag_size=camera.tag_size_m)
            rows.append({d.tag_id: d for d in dets})
        return rows

    ours_run()  # warm-up: numba's compiled kernels load on first use
    ours, peer = [], []
    rows = peer_rows = None
    for _ in range(repeats):
        t = time.perf_counter()
        rows = ours_run()
        ours.append(time.perf_counter() - t)
        if peer_detector is not None:
            t = time.perf_counter()
            peer_rows = peer_run()
            peer.append(time.perf_counter() - t)
    out["detector_fps"] = len(frames) / float(np.median(ours))
    out["detected_frames"] = int(sum(camera.tag_id in r for r in rows))
    out["detected_frames_per_tag"] = {str(t): int(sum(t in r for r in rows)) for t in layout.tag_ids}
    out["peer_detector_fps"] = len(frames) / float(np.median(peer)) if peer else None

    ref_path = REAL / "reference_tag_poses.json"
    if ref_path.exists():
        ref = np.array(_json.loads(ref_path.read_text()))[: len(frames)]

        def agreement(poses):
            ok = [i for i, p in enumerate(poses) if p is not None]
            if not ok:
                return None, None, 0
            p = np.stack([poses[i] for i in ok])
            r = ref[ok]
            mm = 1000 * np.linalg.norm(p[:, :3, 3] - r[:, :3, 3], axis=1)
            rel = np.swapaxes(p[:, :3, :3], 1, 2) @ r[:, :3, :3]
            deg = np.degrees(np.arccos(np.clip(0.5 * (np.trace(rel, axis1=1, axis2=2) - 1), -1, 1)))
            return float(mm.mean()), float(deg.mean()), len(ok)

        flip = np.diag([-1.0, 1.0, -1.0])
        ours_poses = []
        for r in rows:
            if camera.tag_id in r:
                p = r[camera.tag_id].copy()
                p[:3, :3] = p[:3, :3] @ flip
                ours_poses.append(p)
            else:
                ours_poses.append(None)
        mm, deg, n = agreement(ours_poses)
        out.update(detector_ref_mean_mm=mm, detector_ref_mean_deg=deg)
        if peer_rows is not None:
            peer_poses = []
            for r in peer_rows:
                d = r.get(camera.tag_id)
                if d is None:
                    peer_poses.append(None)
                    continue
                p = np.eye(4)
                p[:3, :3], p[:3, 3] = d.pose_R, d.pose_t.ravel()
                peer_poses.append(p)
            # pupil's tag frame is the AprilTag library's turned about z; compare positions only
            mm_p, _, n_p = agreement(peer_poses)
            out.update(peer_ref_mean_mm=mm_p, peer_detected_frames=n_p)
    return out


#: The runs :func:`imitate_wall_time` times: ``scripts/imitate.py`` and these options.
IMITATE_RUNS = {"default": [], "identify": ["--identify"],
                "curve": ["--demo", "demos/human/like_real_curve.hdf5"]}
CURVE_DEMO = ROOT / "demos" / "human" / "like_real_curve.hdf5"


def imitate_command(extra: list[str]) -> str:
    """The command line of one timed run, as BENCHMARKS.md shows it."""
    return " ".join(["python scripts/imitate.py --out DIR --force --no-progress", *extra])


def imitate_wall_time(repeats: int = 3) -> dict:
    """Wall time of ``scripts/imitate.py`` (the whole command) on the default demo at its default
    settings and of the same with ``--identify``, interleaved ``repeats`` times (medians; the
    ratio is the median of each pair's), and the phases of each run's wall time (metrics.json's
    ``phase_times_s``, the median run's) with what the process spent outside them (start-up,
    imports)."""
    import statistics

    from robosuite_push.demo.io import read_demo

    demo = read_demo(ROOT / "demos" / "default.hdf5")
    walls: dict[str, list[float]] = {name: [] for name in IMITATE_RUNS}
    metrics: dict[str, list[dict]] = {name: [] for name in IMITATE_RUNS}
    for _ in range(repeats):
        for name, extra in IMITATE_RUNS.items():
            out_dir = Path("/tmp") / f"robosuite_push_bench_{os.getpid()}_{name}"
            start = time.perf_counter()
            proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "imitate.py"), "--out", str(out_dir),
                                   "--force", "--no-progress", *extra], capture_output=True, text=True)
            walls[name].append(time.perf_counter() - start)
            if proc.returncode != 0:
                raise RuntimeError(f"imitate.py {' '.join(extra)} failed: {proc.stderr.strip()[-500:]}")
            metrics[name].append(json.loads((out_dir / "metrics.json").read_text()))
    child_rss_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    median = {name: statistics.median(w) for name, w in walls.items()}
    phases = {}
    for name, ws in walls.items():
        k = sorted(range(len(ws)), key=ws.__getitem__)[len(ws) // 2]  # the median run
        times = dict(metrics[name][k]["phase_times_s"])
        times["process"] = ws[k] - sum(times.values())  # start-up, imports, reading the options
        phases[name] = {"wall_s": ws[k], **times}
    m = metrics["default"][0]
    return {"imitate_default_wall_s": median["default"], "imitate_identify_wall_s": median["identify"],
            "identify_to_default_ratio": statistics.median(i / d for i, d in zip(walls["identify"], walls["default"])),
            "imitate_walls_s": walls, "repeats": repeats, "phases": phases,
            "identify_simulated_steps": metrics["identify"][0]["candidate_evaluations"],
            "default_demo_duration_s": demo.duration,
            "imitate_curve_wall_s": median["curve"], "curve_demo_duration_s": read_demo(CURVE_DEMO).duration,
            "curve_method": metrics["curve"][0]["method"],
            "imitate_metrics": {**{k: m[k] for k in ("mean_position_error_cm", "mean_yaw_error_deg",
                                                      "candidate_evaluations") if k in m},
                                **m.get("settings", {})},
            "imitate_peak_rss_mb": child_rss_mb}


def batch_throughput(jobs: int = 8, repeats: int = 1) -> dict:
    """Jobs per minute of ``scripts/batch_imitate.py`` with 1 and 2 Ray workers: the default demo
    at its default settings, seeds 0 … ``jobs``−1, 1- and 2-worker batches interleaved.

    "batch" counts from handing out the first job to the last result (batch.json's figure);
    "command" is the whole command, Ray's start and stop included."""
    import statistics

    seeds = [str(s) for s in range(jobs)]
    out: dict = {"jobs": jobs, "repeats": repeats}
    runs: dict[int, dict[str, list[float]]] = {1: {"batch": [], "command": []}, 2: {"batch": [], "command": []}}
    for _ in range(repeats):
        for workers in (1, 2):
            out_dir = Path("/tmp") / f"robosuite_push_batch_{os.getpid()}_{workers}"
            start = time.perf_counter()
            proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "batch_imitate.py"), "--seed", *seeds,
                                   "--ray-workers", str(workers), "--out", str(out_dir), "--force", "--no-progress"],
                                  capture_output=True, text=True)
            wall = time.perf_counter() - start
            if proc.returncode != 0:
                raise RuntimeError(f"batch_imitate.py failed: {proc.stderr.strip()[-500:]}")
            summary = json.loads((out_dir / "batch.json").read_text())
            runs[workers]["batch"].append(summary["jobs_per_minute"])
            runs[workers]["command"].append(60.0 * jobs / wall)
    for workers, figures in runs.items():
        out[workers] = {k: statistics.median(v) for k, v in figures.items()}
    return out


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import mujoco
    import robosuite

    return (f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
            f"MuJoCo {mujoco.__version__}, robosuite {robosuite.__version__}")


def main() -> int:
    parser = ArgumentParser(prog="benchmark.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", help="also write the figures as JSON here")
    parser.add_argument("--markdown", default=str(ROOT / "BENCHMARKS.md"), help="BENCHMARKS.md to write")
    parser.add_argument("--quick", action="store_true", help="fewer repeats, no imitate.py run")
    parser.add_argument("--imitate-repeats", type=int, default=3, metavar="N",
                        help="interleaved runs of imitate.py and imitate.py --identify (3)")
    parser.add_argument("--batch", type=int, default=0, metavar="JOBS",
                        help="also time batches of JOBS default jobs on 1 and 2 Ray workers (needs the ray extra; "
                             "≈ JOBS × 15 s)")
    args = parser.parse_args()
    repeats = 3 if args.quick else 9

    evals = evaluation_throughput(repeats)
    workers = worker_throughput(repeats)
    detect = detector_throughput(repeats)
    imitate = {} if args.quick else imitate_wall_time(args.imitate_repeats)
    batch = batch_throughput(args.batch) if args.batch else None
    peak_rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    eps = evals["evals_per_s"]
    figures = {
        "physics_limit_evals_per_s": eps["limit"],
        "robosuite_evals_per_s": eps["robosuite"],
        "fast_evals_per_s": eps["fast"],
        "fast_to_limit_ratio": eps["fast"] / eps["limit"],
        "robosuite_to_limit_ratio": eps["robosuite"] / eps["limit"],
        "lean_evals_per_s": eps["lean"],
        "lean_to_robosuite_ratio": eps["lean"] / eps["robosuite"],
        "search_limit_evals_per_s": eps["limit_search"],
        "search_fast_evals_per_s": eps["fast_search"],
        "search_limit_to_limit_ratio": eps["limit_search"] / eps["limit"],
        "search_fast_to_limit_ratio": eps["fast_search"] / eps["limit"],
        "one_worker_evals_per_s": workers[1],
        "two_worker_evals_per_s": workers[2],
        "two_worker_speedup": workers[2] / workers[1],
        "detector_fps": detect["detector_fps"],
        "peer_detector_fps": detect["peer_detector_fps"],
        "detector_to_peer_ratio": (detect["detector_fps"] / detect["peer_detector_fps"]
                                   if detect["peer_detector_fps"] else None),
        "decode_fps": detect["decode_fps"],
        "imitate_default_wall_s": imitate.get("imitate_default_wall_s"),
        "imitate_identify_wall_s": imitate.get("imitate_identify_wall_s"),
        "identify_to_default_ratio": imitate.get("identify_to_default_ratio"),
        "identify_simulated_steps": imitate.get("identify_simulated_steps"),
        "default_demo_duration_s": imitate.get("default_demo_duration_s"),
        "imitate_default_wall_s / default_demo_duration_s": (
            imitate["imitate_default_wall_s"] / imitate["default_demo_duration_s"] if imitate else None),
        "imitate_repeats": imitate.get("repeats"),
        "peak_rss_mb_per_worker": workers["rss_per_worker_mb"],
        "first_worker_rss_mb": workers["rss_first_worker_mb"],
        "process_peak_rss_mb": peak_rss_mb,
        "imitate_peak_rss_mb": imitate.get("imitate_peak_rss_mb"),
        "batch_jobs": batch["jobs"] if batch else None,
        "batch_jobs_per_min_1_worker": batch[1]["batch"] if batch else None,
        "batch_jobs_per_min_2_workers": batch[2]["batch"] if batch else None,
        "batch_speedup": batch[2]["batch"] / batch[1]["batch"] if batch else None,
        "batch_command_jobs_per_min_1_worker": batch[1]["command"] if batch else None,
        "batch_command_jobs_per_min_2_workers": batch[2]["command"] if batch else None,
        "machine": machine(),
        "repeats": repeats,
    }
    if args.json:
        Path(args.json).write_text(json.dumps({**figures, "details": {"evaluation": evals, "detection": detect,
                                                                      "imitate": imitate}}, indent=2) + "\n")
    write_markdown(Path(args.markdown), figures, imitate)
    for key, value in figures.items():
        print(f"{key:28s} {value:.3f}" if isinstance(value, float) else f"{key:28s} {value}")
    for name, times in imitate.get("phases", {}).items():
        print(f"phases of {name:19s} " + " ".join(f"{k} {v:.2f}" for k, v in times.items()))
    return 0


#: Rows of BENCHMARKS.md's phase table: (key in phase_times_s, what it is).
PHASE_ROWS = (
    ("process", "process start: imports, options (the command's wall time less the rest)"),
    ("setup", "setup: reading and checking the demo, building the execution and search envs"),
    ("approach", "approach: the rod's way to the box (choosing and executing those actions)"),
    ("search", "search: choosing each push (candidates simulated in the search envs)"),
    ("execution", "execution: the pushes executed in the execution env"),
    ("identification", "identification: the fit, and the one-step predictions it reports"),
    ("checkpoints", "checkpoints: the run's progress, taken after every push, written every 5 s"),
    ("writing_outputs", "writing outputs: result.hdf5, trajectory.png, metrics.json"),
    ("other", "other: bookkeeping, metrics"),
)


def phase_section(imitate: dict) -> str:
    """BENCHMARKS.md's table of the phases of the two timed runs (the median run of each)."""
    phases = imitate.get("phases")
    if not phases:
        return "Not measured in this run (`--quick`)."
    d, i = phases["default"], phases["identify"]
    rows = [f"| {label} | {d.get(key, 0.0):.2f} s | {100 * d.get(key, 0.0) / d['wall_s']:.0f} % "
            f"| {i.get(key, 0.0):.2f} s | {100 * i.get(key, 0.0) / i['wall_s']:.0f} % |" for key, label in PHASE_ROWS]
    return "\n".join([
        "| phase | default | share | `--identify` | share |", "|---|---:|---:|---:|---:|", *rows,
        f"| **the command, wall time** | **{d['wall_s']:.2f} s** | 100 % | **{i['wall_s']:.2f} s** | 100 % |"])


def batch_section(f: dict) -> str:
    """BENCHMARKS.md's batch table, or how to get it."""
    if not f.get("batch_jobs"):
        return ("Not measured in this run (`--batch JOBS` adds it; it needs `pip install -e \".[ray]\"`). "
                "How batches run: [docs/batch.md](docs/batch.md).")
    return f"""`scripts/batch_imitate.py --seed 0 … {f['batch_jobs'] - 1} --ray-workers N`: {f['batch_jobs']} jobs, each the
default demo at the default settings of a job (`paper`, {PAPER_SAMPLES} candidates per step, one search env).
"Batch" counts from handing out the first job to the last result (the workers' start-up
included); "command" adds Ray's own start and stop. How batches run: [docs/batch.md](docs/batch.md).

| Ray workers | jobs/min (batch) | jobs/min (command) |
|---|---:|---:|
| 1 | {f['batch_jobs_per_min_1_worker']:.2f} | {f['batch_command_jobs_per_min_1_worker']:.2f} |
| 2 | {f['batch_jobs_per_min_2_workers']:.2f} | {f['batch_command_jobs_per_min_2_workers']:.2f} |
| **2 / 1** | **{f['batch_speedup']:.2f}×** | {f['batch_command_jobs_per_min_2_workers'] / f['batch_command_jobs_per_min_1_worker']:.2f}× |"""


def write_markdown(path: Path, f: dict, imitate: dict) -> None:
    def fmt(v, spec=".0f"):
        return "n/a" if v is None else format(v, spec)

    ratio = f["imitate_default_wall_s / default_demo_duration_s"]
    on = f"Machine: {f['machine']}."
    text = f"""# Benchmarks

Every figure here comes from one run of `python scripts/benchmark.py --json bench.json --batch 8`
(after `make venv` and `.venv/bin/pip install -e ".[benchmark]"`; or `make benchmark`), which writes
this file; each section names the command or function it times. {on}
The figures that a section says are medians come from repeats taken side by side (interleaved),
so a busy machine slows all alike.

## Candidate evaluation

Timed by `robosuite_push.search.fast_step.measure` (and the evaluator's `evaluate` for the worker
rows), medians over {f['repeats']} interleaved repeats. {on}
One evaluation: restore the execution env's snapshot, simulate one control step (25 physics
substeps) of one candidate, read the box pose. The physics limit is the same restore plus 25
`mj_step` calls with no controller.

| path | evaluations/s | of the physics limit |
|---|---:|---:|
| physics limit | {fmt(f['physics_limit_evals_per_s'])} | 1.00 |
| robosuite `env.step` | {fmt(f['robosuite_evals_per_s'])} | {fmt(f['robosuite_to_limit_ratio'], '.2f')} |
| the execution env's lean step (`env.step`'s numbers exactly), {fmt(f['lean_to_robosuite_ratio'], '.2f')}× `env.step` | {fmt(f['lean_evals_per_s'])} | {fmt(f['lean_evals_per_s'] / f['physics_limit_evals_per_s'], '.2f')} |
| fast path (robosuite's OSC, compiled) | {fmt(f['fast_evals_per_s'])} | {fmt(f['fast_to_limit_ratio'], '.2f')} |
| physics limit in a search env's world (only the rod, the box and the table collide) | {fmt(f['search_limit_evals_per_s'])} | {fmt(f['search_limit_to_limit_ratio'], '.2f')} |
| fast path in a search env's world (what the search runs) | {fmt(f['search_fast_evals_per_s'])} | {fmt(f['search_fast_to_limit_ratio'], '.2f')} |
| evaluator in search envs' worlds, 1 worker (batches of 32, with IK) | {fmt(f['one_worker_evals_per_s'])} | |
| evaluator in search envs' worlds, 2 workers | {fmt(f['two_worker_evals_per_s'])} | speed-up {fmt(f['two_worker_speedup'], '.2f')}× |

## Tag detection (real video, 640×480, {f['detector_fps'] and 200} frames)

Timed by `detector_throughput` in `scripts/benchmark.py` on the decoded frames of
`../shared/data/real_straight/pushing_straight.mp4`, medians over {f['repeats']} interleaved repeats. {on}

| detector | frames/s |
|---|---:|
| ours (tags tracked where predicted, edge-fitted corners, every tag of the box, with pose) | {fmt(f['detector_fps'])} |
| `pupil-apriltags` (AprilTag 3 C library, 1 thread, with pose) | {fmt(f['peer_detector_fps'])} |
| ratio | {fmt(f['detector_to_peer_ratio'], '.2f')} |
| video decoding alone (OpenCV) | {fmt(f['decode_fps'])} |

## End to end

`{imitate_command([])}` (the default demo, default settings: `auto`, the ride-sequence planner `mpc`, {MPC_SAMPLES} sequences of {MPC_HORIZON} steps per step)
and `{imitate_command(['--identify'])}`, each timed as a whole command, the two interleaved
{imitate.get('repeats', '?')} times: medians (the ratio is the median of the pairs' ratios). {on}

| figure | value |
|---|---:|
| `imitate.py` on the default demo, default settings, wall time | {fmt(f['imitate_default_wall_s'], '.1f')} s |
| the default demo's duration | {fmt(f['default_demo_duration_s'], '.2f')} s |
| wall time / demo duration (`imitate_default_wall_s / default_demo_duration_s`) | {fmt(ratio, '.2f')} |
| `imitate.py --demo demos/human/like_real_curve.hdf5` (a curved push: auto → {imitate.get('curve_method', '?')}), wall time / demo duration | {fmt(imitate.get('imitate_curve_wall_s'), '.1f')} s / {fmt(imitate.get('curve_demo_duration_s'), '.2f')} s = {fmt(imitate['imitate_curve_wall_s'] / imitate['curve_demo_duration_s'] if imitate else None, '.2f')} |
| the same with `--identify`, wall time | {fmt(f['imitate_identify_wall_s'], '.1f')} s |
| `--identify` / default | {fmt(f['identify_to_default_ratio'], '.2f')}× |
| control steps simulated in the search envs, default / `--identify` | {fmt(imitate.get('imitate_metrics', {}).get('candidate_evaluations'))} / {fmt(f['identify_simulated_steps'])} |
| memory one search worker adds (its env, stepper, buffers) | {fmt(f['peak_rss_mb_per_worker'])} MB |
| memory the evaluator's first worker adds (robosuite already imported) | {fmt(f['first_worker_rss_mb'])} MB |
| peak RSS of `imitate.py` on the default demo ({imitate.get('imitate_metrics', {}).get('workers', '?')} workers) | {fmt(f['imitate_peak_rss_mb'])} MB |

Workers are threads in one process: the compiled control step releases the GIL, so two search
envs step at once on two cores without copying snapshots between processes, and a worker costs
only its env. (A process per worker would carry robosuite's whole import and a first env, ~0.27 GB, each.)

Settings of that run: `{json.dumps(imitate.get('imitate_metrics', {}))}`.

### Where a run's time goes

The same two commands, the median run of each: its wall time by phase, from `phase_times_s` in
its metrics.json (`robosuite_push/phases.py`: wall time per phase, taken once per action or
file). "Process start" is the command's wall time less everything the run itself timed. {on}

{phase_section(imitate)}

## Batch throughput

{on}

{batch_section(f)}
"""
    path.write_text(text)


if __name__ == "__main__":
    run(main)
