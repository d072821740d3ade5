"""Many imitation jobs at once, on a local Ray or on a Ray cluster (``docs/batch.md``).

A batch is a list of :class:`Job` — a demo, :class:`~robosuite_push.run.JobSettings` and a
folder under the batch's output folder (by default ``<demo-stem>/<method>_s<seed>``). Each job
runs exactly as ``scripts/imitate.py`` would (:func:`robosuite_push.run.run_job`), so its folder
gets ``result.hdf5``, ``metrics.json`` and ``trajectory.png``, each written whole or not at all.

- A job is finished iff its folder holds all three files; :func:`run_batch` skips finished jobs,
  so a batch that was stopped (or had failures) is resumed by running it again. A job that was
  stopped part-way continues from the ``checkpoint.h5`` that ``run_job`` left in its folder.
- One job's failure (an exception, or its worker process dying) is reported with its error and
  neither stops nor loses the others.
- Jobs run in Ray actors (:class:`JobRunner`), a few per node: each actor is one long-lived
  process that runs many jobs one after another, so imports, numba's compiled code and
  robosuite's first-env warm-up are paid once per worker, not per job.

Ray is an optional extra (``pip install .[ray]``): it is imported only when a batch runs on it.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import sys
import time
import traceback
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from robosuite_push.errors import InputError
from robosuite_push.run import OUTPUT_FILES, JobSettings, first_difference, stale_result

ROOT = Path(__file__).resolve().parents[1]

#: The settings a job file may give (besides ``demo`` and ``out``), with their types.
SETTING_FIELDS = {f.name: f for f in dataclasses.fields(JobSettings)}

#: Environment of every worker process: single-threaded BLAS (7×7 matrices), headless MuJoCo,
#: and this checkout importable (workers of a local Ray do not inherit the driver's sys.path).
WORKER_ENV = {"OPENBLAS_NUM_THREADS": "1", "MUJOCO_GL": "egl"}

#: Name of the batch's summary file, written in the output folder after each run.
SUMMARY_FILE = "batch.json"


@dataclass(frozen=True)
class Job:
    """One imitation job of a batch.

    Attributes:
        demo: the demo file (absolute: workers on other nodes read it at the same path).
        settings: everything else that decides the result.
        folder: where its outputs go, relative to the batch's output folder.
    """

    demo: Path
    settings: JobSettings
    folder: str

    @property
    def name(self) -> str:
        return self.folder


def default_folder(demo: str | Path, settings: JobSettings) -> str:
    """``<demo-stem>/<method>_s<seed>``."""
    return f"{Path(demo).stem}/{settings.method}_s{settings.seed}"


def make_job(demo: str | Path, settings: JobSettings, folder: str | None = None) -> Job:
    """A :class:`Job`, its demo path made absolute and its folder defaulted and checked."""
    folder = folder if folder is not None else default_folder(demo, settings)
    parts = Path(folder).parts
    if not parts or Path(folder).is_absolute() or ".." in parts:
        raise InputError(f"out: {folder!r} must be a relative folder inside the batch's output folder")
    return Job(Path(demo).expanduser().resolve(), settings, Path(folder).as_posix())


def cross_product(demos: Sequence[str | Path], methods: Sequence[str], seeds: Sequence[int],
                  **settings: Any) -> list[Job]:
    """Every (demo, method, seed) with the same other ``settings`` (fields of JobSettings)."""
    jobs = [make_job(demo, JobSettings(method=method, seed=seed, **settings))
            for demo in demos for method in methods for seed in seeds]
    check_jobs(jobs)
    return jobs


#: The type of each JobSettings field whose default is ``None``.
_NULLABLE = {"samples": int, "switch_lookahead": int, "switch_keep_angle": float, "switch_place_gain": float,
             "switch_round": bool, "switch_at_end": bool, "switch_end_radius": float,
             "mpc_horizon": int, "mpc_decay": float, "mpc_backoff": bool, "mpc_contact": float,
             "pusher_friction": float}


def _setting(name: str, value: Any, where: str) -> Any:
    """``value`` checked against the type of JobSettings' field ``name``."""
    if name not in SETTING_FIELDS:
        known = ", ".join(["demo", "out", *SETTING_FIELDS])
        raise InputError(f"{where}: unknown key {name!r} (one of {known})")
    default = SETTING_FIELDS[name].default
    ok = {
        bool: isinstance(value, bool),
        int: isinstance(value, int) and not isinstance(value, bool),
        float: isinstance(value, (int, float)) and not isinstance(value, bool),
        str: isinstance(value, str),
    }
    kind = type(default) if default is not None else _NULLABLE[name]
    if not (ok[kind] or (default is None and value is None)):
        raise InputError(f"{where}: {name} must be {kind.__name__}, got {value!r}")
    return float(value) if kind is float else value


def read_jobs(path: str | Path, overrides: dict[str, Any] | None = None) -> list[Job]:
    """Jobs from a JSON or YAML file (YAML needs PyYAML, which the ``ray`` extra brings)::

        defaults: {samples: 4, gap: strong}       # optional: any JobSettings field
        jobs:
          - {demo: demos/default.hdf5, method: paper, seed: 0}
          - {demo: demos/s_curve.hdf5, method: [paper, cma], seed: [0, 1, 2]}   # lists: all combinations
          - {demo: demos/arc90.hdf5, samples: 60, out: arc90/paper_60}         # folder under the batch's --out

    ``demo``, ``method`` and ``seed`` may be lists (the entry stands for their cross product);
    a relative ``demo`` is relative to the job file's folder. The file may also be just the list.
    Settings are, in order of precedence: the entry's own, ``overrides`` (e.g. from the command
    line), the file's ``defaults``, JobSettings' own.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: job file not found")
    text = path.read_text()
    try:
        if path.suffix.lower() in (".yaml", ".yml"):
            try:
                import yaml
            except ImportError:
                raise InputError(f"{path}: reading YAML needs PyYAML (pip install pyyaml), or write the jobs as JSON")
            data = yaml.safe_load(text)
        else:
            data = json.loads(text)
    except (ValueError, ImportError) as err:
        if isinstance(err, InputError):
            raise
        raise InputError(f"{path}: not valid {path.suffix.lstrip('.').upper() or 'JSON'} "
                         f"({' '.join(str(err).split())})") from None
    except Exception as err:  # yaml.YAMLError
        raise InputError(f"{path}: not valid YAML ({' '.join(str(err).split())})") from None
    if isinstance(data, list):
        data = {"jobs": data}
    if not isinstance(data, dict) or not isinstance(data.get("jobs"), list) or not data["jobs"]:
        raise InputError(f"{path}: expected a non-empty list 'jobs' (or a list of jobs)")
    unknown = set(data) - {"jobs", "defaults"}
    if unknown:
        raise InputError(f"{path}: unknown top-level key {sorted(unknown)[0]!r} (jobs, defaults)")
    file_defaults = data.get("defaults") or {}
    if not isinstance(file_defaults, dict):
        raise InputError(f"{path}: 'defaults' must be a mapping")
    base = {k: _setting(k, v, f"{path}: defaults") for k, v in {**file_defaults, **(overrides or {})}.items()}

    jobs: list[Job] = []
    for n, entry in enumerate(data["jobs"], 1):
        where = f"{path}: job {n}"
        if not isinstance(entry, dict) or "demo" not in entry:
            raise InputError(f"{where}: expected a mapping with at least 'demo'")
        lists = {k: entry[k] if isinstance(entry[k], list) else [entry[k]]
                 for k in ("demo", "method", "seed") if k in entry}
        if any(not v for v in lists.values()):
            raise InputError(f"{where}: empty list")
        rest = {k: _setting(k, v, where) for k, v in entry.items() if k not in (*lists, "out")}
        out = entry.get("out")
        combos = [dict(zip(lists, c)) for c in _product(list(lists.values()))]
        if out is not None and (not isinstance(out, str) or len(combos) > 1):
            raise InputError(f"{where}: 'out' must be one folder name, for an entry that is one job")
        for combo in combos:
            demo = combo.pop("demo")
            if not isinstance(demo, str):
                raise InputError(f"{where}: demo must be a file name, got {demo!r}")
            combo = {k: _setting(k, v, where) for k, v in combo.items()}
            try:
                settings = JobSettings(**{**base, **rest, **combo})
            except InputError as err:
                raise InputError(f"{where}: {err}") from None
            jobs.append(make_job(path.parent / demo, settings, out))
    check_jobs(jobs)
    return jobs


def _product(lists: list[list[Any]]) -> Iterable[tuple[Any, ...]]:
    import itertools

    return itertools.product(*lists)


def check_jobs(jobs: Sequence[Job]) -> None:
    """Raise :class:`InputError` if two jobs would write the same folder, or a demo is missing."""
    seen: dict[str, int] = {}
    for n, job in enumerate(jobs, 1):
        if job.folder in seen:
            raise InputError(f"jobs {seen[job.folder]} and {n} both write {job.folder}/ "
                             f"(a job file can give each its own 'out')")
        seen[job.folder] = n
    for demo in dict.fromkeys(job.demo for job in jobs):
        if not demo.is_file():
            raise InputError(f"{demo}: demo file not found")


def check_out(out: Path) -> None:
    """Raise :class:`InputError` unless ``out`` is a folder or can be made one."""
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: not a folder")
    if not out.parent.is_dir():
        raise InputError(f"{out}: folder {out.parent} does not exist")


def check_demos(jobs: Sequence[Job]) -> None:
    """Read each distinct demo of ``jobs`` and check that the Panda can follow it, so that a bad
    demo is an :class:`InputError` before any job starts rather than a failed job."""
    from robosuite_push.demo.io import read_demo
    from robosuite_push.run import check_demo_reachable

    for path in dict.fromkeys(job.demo for job in jobs):
        check_demo_reachable(read_demo(path), str(path))


def is_finished(folder: Path) -> bool:
    """A job is finished iff its folder holds all three outputs."""
    return all((folder / name).is_file() for name in OUTPUT_FILES)


def _settings_mismatch(folder: Path, settings: JobSettings) -> str | None:
    """Why the finished result in ``folder`` is not one of ``settings`` (``None``: it is): the
    first setting its ``metrics.json`` records otherwise (:func:`~robosuite_push.run.first_difference`;
    ``workers`` does not count, results do not depend on it)."""
    try:
        stored = json.loads((folder / "metrics.json").read_text()).get("settings")
    except (OSError, ValueError, AttributeError):
        return None  # not ours to judge; it is skipped like any finished result
    if not isinstance(stored, dict):
        return None
    return first_difference(stored, json.loads(json.dumps(dataclasses.asdict(settings))))


def _clean_partial(folder: Path) -> None:
    """Remove temporary files a killed job left behind (``.result.XXXX.hdf5`` …)."""
    if not folder.is_dir():
        return
    for name in OUTPUT_FILES:
        stem, suffix = os.path.splitext(name)
        for tmp in folder.glob(f".{stem}.*{suffix}"):
            tmp.unlink(missing_ok=True)


@dataclass
class JobOutcome:
    """What became of one job in one run of a batch.

    Attributes:
        job: the job.
        status: ``done`` (run now), ``skipped`` (already finished), ``failed``, or ``pending``
            (not run: the batch was stopped first).
        error: one line, for a failed job.
        traceback: the worker's traceback for an unexpected exception (not an InputError).
        wall_s: the job's wall time in its worker, seconds.
        worker: ``node-ip:pid`` of the worker process that ran it.
        metrics: a few of its metrics (position error, evaluations, wall time).
    """

    job: Job
    status: str
    error: str | None = None
    traceback: str | None = None
    wall_s: float | None = None
    worker: str | None = None
    node_id: str | None = None
    metrics: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"folder": self.job.folder, "demo": str(self.job.demo),
                "settings": dataclasses.asdict(self.job.settings), "status": self.status, "error": self.error,
                "traceback": self.traceback, "wall_s": self.wall_s, "worker": self.worker, "node_id": self.node_id,
                "metrics": self.metrics}


@dataclass
class BatchReport:
    """One run of a batch: each job's outcome, in job order, and the run's timing.

    Attributes:
        outcomes: one per job.
        wall_s: from the first job's start to the last one's end (Ray's start-up excluded).
        total_s: the whole call, Ray's start-up and shut-down included.
        workers: job runners used.
    """

    outcomes: list[JobOutcome]
    wall_s: float = 0.0
    total_s: float = 0.0
    workers: int = 0
    nodes: list[str] = field(default_factory=list)

    def by_status(self, status: str) -> list[JobOutcome]:
        return [o for o in self.outcomes if o.status == status]

    @property
    def done(self) -> list[JobOutcome]:
        return self.by_status("done")

    @property
    def skipped(self) -> list[JobOutcome]:
        return self.by_status("skipped")

    @property
    def failed(self) -> list[JobOutcome]:
        return self.by_status("failed")

    @property
    def jobs_per_minute(self) -> float:
        """Jobs run now (done or failed) per minute of :attr:`wall_s`."""
        ran = len(self.done) + len(self.failed)
        return 60.0 * ran / self.wall_s if self.wall_s > 0 else 0.0


_KEPT_METRICS = ("mean_position_error_cm", "final_position_error_cm", "mean_yaw_error_deg", "candidate_evaluations",
                 "wall_time_s")


class JobRunner:
    """Runs jobs one after another in one process (a Ray actor's body, or in-process serially).

    ``run_job`` builds the job's envs itself (≈0.2 s each once warm, three per job), so a
    runner keeps no envs between jobs; it keeps the process warm: imports, numba's compiled
    control step and robosuite's first-env set-up (≈3 s) are paid once per runner.
    """

    def __init__(self, env: dict[str, str] | None = None) -> None:
        for key, value in (env or {}).items():
            os.environ.setdefault(key, value)
        import robosuite_push.run  # noqa: F401  (warm up: robosuite, numba)

        self.jobs_run = 0

    def info(self) -> dict[str, Any]:
        """Where this runner is: node IP, pid and (on Ray) node id."""
        ip, node_id = "127.0.0.1", None
        try:
            import ray

            if ray.is_initialized():
                ip = ray.util.get_node_ip_address()
                node_id = ray.get_runtime_context().get_node_id()
        except ImportError:
            pass
        return {"worker": f"{ip}:{os.getpid()}", "pid": os.getpid(), "node_id": node_id}

    def run(self, demo: str, settings: JobSettings, out: str, resume: bool = True) -> dict[str, Any]:
        """Run one job into ``out`` (overwriting a partial result); never raises.

        With ``resume``, a job that was stopped part-way (its ``checkpoint.h5`` left in ``out``)
        continues from where it was, with the result an uninterrupted run gives.
        """
        from robosuite_push.run import run_job

        start = time.perf_counter()
        self.jobs_run += 1
        result: dict[str, Any] = {"ok": False, **self.info()}
        try:
            Path(out).parent.mkdir(parents=True, exist_ok=True)
            _clean_partial(Path(out))
            metrics, _ = run_job(demo, settings, out, force=True, progress=False, resume=resume)
            result.update(ok=True, metrics={k: metrics[k] for k in _KEPT_METRICS if k in metrics})
        except InputError as err:
            result["error"] = str(err)
        except Exception as err:  # a bug in a job must not stop the batch: report it with its traceback
            result["error"] = f"{type(err).__name__}: {err}".splitlines()[0]
            result["traceback"] = traceback.format_exc()
        result["wall_s"] = time.perf_counter() - start
        return result


def import_ray():
    """``ray``, or a one-line :class:`InputError` saying how to install it."""
    try:
        import ray
    except ImportError:
        raise InputError("Ray is not installed: pip install '.[ray]' (or \"ray[default]\"), "
                         "or run without Ray (--serial)") from None
    return ray


def plan(jobs: Sequence[Job], out: str | Path, force: bool = False) -> tuple[list[Job], list[Job]]:
    """Split ``jobs`` into (to run, finished); with ``force`` every job is to run.

    Raises:
        InputError: a finished folder holds a result of other settings, or one this code would
            search differently for the same settings (:func:`~robosuite_push.run.stale_result`;
            without ``force``).
    """
    out = Path(out)
    if force:
        return list(jobs), []
    todo, finished = [], []
    for job in jobs:
        folder = out / job.folder
        if is_finished(folder):
            what, why = "other settings", _settings_mismatch(folder, job.settings)
            if why is None:  # the same settings, but a default changed since
                what, why = "another search configuration", stale_result(folder, job.settings)
            if why is not None:
                raise InputError(f"{folder}: holds a finished result of {what} ({why}); "
                                 f"use --force to redo it, or another --out")
            finished.append(job)
        else:
            todo.append(job)
    return todo, finished


def run_batch(
    jobs: Sequence[Job],
    out: str | Path,
    *,
    address: str | None = None,
    workers: int | None = None,
    force: bool = False,
    progress: bool = True,
    serial: bool = False,
    on_start: Callable[[Job, dict[str, Any]], None] | None = None,
    summary: bool = True,
) -> BatchReport:
    """Run ``jobs`` into ``out/<job.folder>/``, skipping finished ones (see the module docstring).

    Args:
        jobs: the batch (:func:`cross_product`, :func:`read_jobs`, :func:`make_job`).
        out: the batch's output folder (created; on a cluster, a path every node sees).
        address: a running Ray cluster to join (``"auto"``, ``"127.0.0.1:6379"``); ``None``:
            start a local Ray for this batch and stop it after.
        workers: job runners at once (default: the CPUs Ray has, over the CPUs a job needs —
            its ``settings.workers``); never more than the jobs to run.
        force: rerun finished jobs too.
        progress: a progress bar over jobs (tqdm, stderr), failures printed as they happen.
        serial: run in this process, one job after another, without Ray.
        on_start: called with a job and its runner's :meth:`JobRunner.info` as it is handed out.
        summary: write ``out/batch.json`` (every job's outcome) at the end.

    Returns:
        a :class:`BatchReport`. Failed jobs are in it; nothing is raised for them.

    Raises:
        InputError: bad jobs or output folder, Ray missing, a cluster too small for a job.
    """
    begin = time.perf_counter()
    out = Path(out).expanduser().resolve()
    check_jobs(jobs)
    check_out(out)
    todo, finished = plan(jobs, out, force)
    check_demos(todo)
    if todo and not serial:
        if _is_loopback(address) and "ray" not in sys.modules:
            for key, value in LOOPBACK_ENV.items():
                os.environ.setdefault(key, value)
        import_ray()  # before anything is written or shown
    out.mkdir(exist_ok=True)
    outcomes = {job.folder: JobOutcome(job, "skipped") for job in finished}

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), initial=len(finished), desc="batch", unit="job", file=sys.stderr,
                   dynamic_ncols=True)

    def record(job: Job, result: dict[str, Any]) -> None:
        outcome = JobOutcome(job, "done" if result.get("ok") else "failed", error=result.get("error"),
                             traceback=result.get("traceback"), wall_s=result.get("wall_s"),
                             worker=result.get("worker"), node_id=result.get("node_id"),
                             metrics=result.get("metrics"))
        outcomes[job.folder] = outcome
        if bar is not None:
            if outcome.status == "failed":
                bar.write(f"FAILED {job.folder}: {outcome.error}", file=sys.stderr)
            bar.update(1)
            bar.set_postfix(failed=sum(o.status == "failed" for o in outcomes.values()), refresh=False)

    report = BatchReport([])
    try:
        if todo:
            runner = _run_serial if serial else _run_ray
            report.wall_s, report.workers, report.nodes = runner(todo, out, address, workers, not force, record,
                                                               on_start)
    finally:
        if bar is not None:
            bar.close()
        report.outcomes = [outcomes.get(job.folder) or JobOutcome(job, "pending") for job in jobs]
        report.total_s = time.perf_counter() - begin
        if summary:
            write_summary(out / SUMMARY_FILE, report)
    return report


def write_summary(path: Path, report: BatchReport) -> None:
    """``batch.json``: counts, timing and every job's outcome (atomically)."""
    from robosuite_push.outputs.files import write_json

    write_json(path, {
        "done": len(report.done), "skipped": len(report.skipped), "failed": len(report.failed),
        "pending": len(report.by_status("pending")),
        "workers": report.workers, "nodes": report.nodes, "wall_s": report.wall_s, "total_s": report.total_s,
        "jobs_per_minute": report.jobs_per_minute, "jobs": [o.to_dict() for o in report.outcomes],
    })


def _run_serial(todo, out, address, workers, resume, record, on_start):
    runner = JobRunner(WORKER_ENV)
    start = time.perf_counter()
    for job in todo:
        if on_start is not None:
            on_start(job, runner.info())
        record(job, runner.run(str(job.demo), job.settings, str(out / job.folder), resume))
    return time.perf_counter() - start, 1, []


#: A local Ray keeps to the loopback interface: with this set when ``ray`` is first imported,
#: its node address is 127.0.0.1 rather than the machine's routable address (Ray otherwise
#: turns 127.0.0.1 into that address). Set for a local Ray and for a loopback ``--address``;
#: a head started with ``ray start`` on this machine needs it too (docs/batch.md).
LOOPBACK_ENV = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}


def _run_ray(todo, out, address, workers, resume, record, on_start):
    ray = import_ray()
    cpus_per_job = max(job.settings.workers for job in todo)
    env = {**WORKER_ENV, "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)}
    started_here = not ray.is_initialized()
    if started_here:
        kwargs = dict(runtime_env={"env_vars": env}, log_to_driver=False, logging_level=logging.WARNING,
                      include_dashboard=False)
        if address is None:
            num_cpus = max(os.cpu_count() or 1, cpus_per_job * (workers or 1))
            ray.init(address="local", num_cpus=num_cpus, **kwargs)
        else:
            try:
                ray.init(address=address, **kwargs)
            except (ConnectionError, ValueError, RuntimeError) as err:
                raise InputError(f"--address {address}: cannot join the Ray cluster "
                                 f"({' '.join(str(err).split())[:200]})") from None
    try:
        nodes = [n for n in ray.nodes() if n.get("Alive")]
        node_cpus = [n.get("Resources", {}).get("CPU", 0) for n in nodes]
        if not node_cpus or max(node_cpus) < cpus_per_job:
            raise InputError(f"--workers {cpus_per_job}: no Ray node has that many CPUs "
                             f"(largest: {max(node_cpus, default=0):g})")
        slots = sum(int(c // cpus_per_job) for c in node_cpus)
        n = max(1, min(workers or slots, len(todo)))
        actor_class = ray.remote(num_cpus=cpus_per_job, max_restarts=0)(JobRunner)

        def new_runner():
            handle = actor_class.remote(env)
            return handle, handle.info.remote()

        runners = [new_runner() for _ in range(n)]
        infos: dict[Any, dict[str, Any]] = {}
        start = time.perf_counter()
        queue: deque[Job] = deque(todo)
        idle: deque[tuple[Any, Any]] = deque(runners)
        in_flight: dict[Any, tuple[Any, Any, Job]] = {}
        used_nodes: dict[str, None] = {}

        def info_of(handle, info_ref) -> dict[str, Any]:
            if handle not in infos:
                try:
                    infos[handle] = ray.get(info_ref, timeout=0) if _ready(ray, info_ref) else {}
                except Exception:
                    infos[handle] = {}
            return infos[handle]

        while queue or in_flight:
            while idle and queue:
                handle, info_ref = idle.popleft()
                job = queue.popleft()
                if on_start is not None:
                    if handle not in infos:
                        try:
                            infos[handle] = ray.get(info_ref)
                        except ray.exceptions.RayError:  # died starting: the job's call reports it
                            infos[handle] = {}
                    on_start(job, infos[handle])
                ref = handle.run.remote(str(job.demo), job.settings, str(out / job.folder), resume)
                in_flight[ref] = (handle, info_ref, job)
            ready, _ = ray.wait(list(in_flight), num_returns=1)
            for ref in ready:
                handle, info_ref, job = in_flight.pop(ref)
                try:
                    result = ray.get(ref)
                except ray.exceptions.RayActorError as err:
                    info = info_of(handle, info_ref)
                    record(job, {"ok": False, "error": f"its worker died ({_first_line(err)})", **info})
                    ray.kill(handle, no_restart=True)
                    if queue:
                        idle.append(new_runner())
                    continue
                except ray.exceptions.RayError as err:
                    record(job, {"ok": False, "error": f"Ray: {_first_line(err)}"})
                else:
                    if result.get("node_id"):
                        used_nodes[result["node_id"]] = None
                    record(job, result)
                idle.append((handle, info_ref))
        wall = time.perf_counter() - start
        for handle, _ in idle:
            ray.kill(handle)
        return wall, n, list(used_nodes)
    finally:
        if started_here:
            ray.shutdown()


def _is_loopback(address: str | None) -> bool:
    """``None`` (a local Ray) or an address on this machine's loopback interface."""
    if address is None:
        return True
    host = address.split("://")[-1].rsplit(":", 1)[0].strip("[]")
    return host == "localhost" or host.startswith("127.") or host == "::1"


def _ready(ray, ref) -> bool:
    done, _ = ray.wait([ref], timeout=0)
    return bool(done)


def _first_line(err: BaseException) -> str:
    text = " ".join(str(err).split())
    return (text[:300] + "…") if len(text) > 300 else text or type(err).__name__


__all__ = ["Job", "JobOutcome", "BatchReport", "JobRunner", "make_job", "cross_product", "read_jobs", "check_jobs",
           "is_finished", "plan", "run_batch", "import_ray"]
